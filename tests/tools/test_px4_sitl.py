"""tools/px4_sitl.py without PX4: the external-modules folder and the SIH airframe of the design."""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

import pytest

from arva_es.codegen import px4

TOOL = Path(__file__).resolve().parents[2] / "tools" / "px4_sitl.py"


@pytest.fixture(scope="module")
def tool():
    spec = importlib.util.spec_from_file_location("px4_sitl", TOOL)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_external_modules_written_once(tool, tmp_path, capsys):
    out = tmp_path / "ext"
    args = argparse.Namespace(config=None, out=str(out))
    assert tool.cmd_modules(args) == 0
    written = [p for p in out.rglob("*") if p.is_file()]
    assert f"{len(written)} file(s) changed" in capsys.readouterr().err
    for msg in px4.MESSAGES:
        assert (out / "msg" / msg).is_file()
        assert f"\t{msg}\n" in (out / "msg" / "CMakeLists.txt").read_text()
    assert not (out / "src" / "arva_search" / "msg").exists()   # PX4 takes it from msg/
    assert "arva_search\n\tarva_search_sim\n" in (out / "src" / "CMakeLists.txt").read_text()
    assert (out / "src" / "arva_search_sim" / "arva_search_sim.cpp").is_file()
    stale = out / "src" / "arva_search" / "old.c"
    stale.write_text("int x;\n")
    mtime = (out / "msg" / "ArvaMeasurement.msg").stat().st_mtime_ns
    assert tool.cmd_modules(args) == 0
    assert "1 file(s) changed" in capsys.readouterr().err       # only the stale file removed
    assert not stale.exists()
    assert (out / "msg" / "ArvaMeasurement.msg").stat().st_mtime_ns == mtime


def test_sih_airframe_is_the_design_vehicle(tool, paper_design):
    p = tool.design_airframe(paper_design)
    v = paper_design.config.vehicle
    assert p["SIH_MASS"] == v.mass_kg and p["SIH_IZZ"] == v.inertia_kgm2[2]
    assert p["SIH_T_MAX"] == pytest.approx(paper_design.limits.rotor_max_n)
    assert p["SIH_Q_MAX"] == pytest.approx(v.moment_constant * paper_design.limits.rotor_max_n)
    assert p["MPC_THR_HOVER"] == pytest.approx(v.mass_kg * v.gravity_mps2 / (4 * p["SIH_T_MAX"]))
    # the allocator geometry is the one the module's torque normalisation assumes
    for i, ((x, y), s) in enumerate(zip(v.rotor_xy_m, v.rotor_spin)):
        assert (p[f"CA_ROTOR{i}_PX"], p[f"CA_ROTOR{i}_PY"]) == (x, y)
        assert p[f"CA_ROTOR{i}_KM"] == pytest.approx(v.moment_constant * s)
    assert px4.px4_torque_per_unit(paper_design)[2] > 0


def test_dig_point_figures_from_the_logged_topic(tool, paper_design):
    """The ULog's arva_dig_point read as the host's track: one estimate per fit cycle, error
    to the victim's projection on the plane, t_dig from the entry, the module's counters."""
    import numpy as np
    geo = paper_design.geometry
    truth = np.asarray(geo.victim_projection_plane, float)
    n = 8                                             # 1 Hz messages, fits at cycles 1, 1, 2, 2, 3, ...
    off = np.array([[3.0, 0.0], [3.0, 0.0], [0.8, 0.0], [0.8, 0.0], [0.3, 0.1], [0.3, 0.1],
                    [0.2, -0.1], [0.2, -0.1]])
    dig_ned = geo.plane_to_ned(truth + off)
    t_entry = 100.0
    data = {"arva_dig_point": {
        "timestamp": (t_entry + 10.0 + np.arange(n)) * 1e6,
        "timestamp_fit": (t_entry + 9.5 + 2.0 * (np.arange(n) // 2)) * 1e6,
        "valid": np.array([0, 1, 1, 1, 1, 1, 1, 1], np.uint8),
        "cycle": np.array([0, 1, 2, 2, 3, 3, 4, 4]),
        "samples": np.full(n, 30), "samples_received": np.arange(n) + 20,
        "samples_missed": np.zeros(n, int), "phase": np.array([1, 2, 2, 2, 2, 2, 2, 2]),
        "depth": np.full(n, float(geo.victim_plane[2]) + 0.1), "confidence_radius": np.full(n, 0.4),
        **{f"dig_point[{j}]": dig_ned[:, j] for j in range(3)},
        **{f"transmitter[{j}]": dig_ned[:, j] for j in range(3)}},
        "arva_locate_sample": {"timestamp": np.array([t_entry - 5.0]) * 1e6}}
    r = tool.dig_point_figures(paper_design, data, t_entry)
    assert r["dig_fits"] == 4                         # cycles 1-4 (the first message has no fit)
    assert r["dig_point_error_m"] == pytest.approx(np.hypot(0.2, 0.1), abs=1e-5)
    assert r["t_dig_s"] == pytest.approx(13.5)        # first fit of the run of fits within 0.5 m
    assert r["depth_error_m"] == pytest.approx(0.1, abs=1e-5)
    assert r["dig_samples_received"] == n + 19 and r["dig_samples_missed"] == 0
    assert r["dig_phases"] == [1, 2]
    with pytest.raises(RuntimeError, match="arva_dig_point"):
        tool.dig_point_figures(paper_design, {}, t_entry)
