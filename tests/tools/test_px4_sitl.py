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
        **{f"dig_plane[{j}]": (truth + off)[:, j] for j in range(2)},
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


def _status_log(paper_design, t_entry, target, vehicle_offset, dig_from=50.0, dig_until=None,
                refine_at=None):
    """arva_search_status at 10 Hz over 120 s (SEEK, then DIG from ``dig_from``, the reference
    over the target 5 s later) and a ground truth that hovers ``vehicle_offset`` from it; at
    ``refine_at`` the target moves by 0.3 m and DIG_OVER is off for 1 s."""
    import numpy as np
    from arva_es.codegen.layout import MODE_DIG, MODE_SEEK, STATUS_DIG_OVER, STATUS_ES_RAN
    geo = paper_design.geometry
    t = np.arange(0.0, 120.0, 0.1)
    dig = (t >= dig_from) & (t < (np.inf if dig_until is None else dig_until))
    over = dig & (t >= dig_from + 5.0)
    start = np.asarray(geo.p_star_plane, float)
    ref = np.where(over[:, None], target + [0.03, -0.04], start)
    held = np.tile(target, (len(t), 1))
    if refine_at is not None:
        held[t >= refine_at] += [0.3, 0.0]
        ref[t >= refine_at + 1.0] += [0.3, 0.0]
        over &= (t < refine_at) | (t >= refine_at + 1.0)
    status = STATUS_ES_RAN | np.where(dig, MODE_DIG << 8, MODE_SEEK << 8) | np.where(over, STATUS_DIG_OVER, 0)
    truth_ned = geo.plane_to_ned(ref + np.where(over[:, None], vehicle_offset, 0.0))
    data = {"arva_search_status": {
        "timestamp": (t_entry + t) * 1e6, "phase": np.where(dig, 1 + MODE_DIG, 1 + MODE_SEEK),
        "status": status.astype(np.uint32),
        **{f"reference_plane[{i}]": ref[:, i] for i in range(2)},
        **{f"dig_target_plane[{i}]": np.where(dig, held[:, i], 0.0) for i in range(2)}}}
    return data, t, truth_ned


def test_mission_figures_from_the_logged_status(tool, paper_design):
    """DIG entry, the reference and the vehicle over the dig point held and that point's
    distance to the victim's projection, from arva_search_status and the ground truth."""
    import numpy as np
    proj = np.asarray(paper_design.geometry.victim_projection_plane, float)
    target = proj + [0.12, 0.05]
    data, t, truth = _status_log(paper_design, 100.0, target, [0.2, 0.1])
    r = tool.mission_figures(paper_design, data, 100.0, t, truth)
    assert r["t_dig_entry_s"] == pytest.approx(50.0) and r["t_dig_over_s"] == pytest.approx(55.0)
    assert r["dig_exits"] == 0 and r["hover_in_dig"]
    assert r["hover_reference_error_m"] == pytest.approx(0.05, abs=1e-9)
    assert r["hover_vehicle_error_m"] == pytest.approx(np.hypot(0.23, 0.06), abs=1e-6)
    assert r["dig_target_error_m"] == pytest.approx(0.13, abs=1e-9)
    assert r["dig_hover_error_m"] == pytest.approx(np.hypot(0.35, 0.11), abs=1e-6)
    # DIG left inside the checked window: no hover, counted as an exit
    data, t, truth = _status_log(paper_design, 100.0, target, [0.2, 0.1], dig_until=110.0)
    r = tool.mission_figures(paper_design, data, 100.0, t, truth)
    assert r["dig_exits"] == 1 and not r["hover_in_dig"] and r["dig_hover_error_m"] is None
    # never in DIG
    data, t, truth = _status_log(paper_design, 100.0, target, [0.0, 0.0], dig_from=1e9)
    r = tool.mission_figures(paper_design, data, 100.0, t, truth)
    assert r["t_dig_entry_s"] is None and not r["hover_in_dig"]
    # a refined fit moves the point inside the window: the reference is judged once settled
    data, t, truth = _status_log(paper_design, 100.0, target, [0.0, 0.0], refine_at=105.0)
    r = tool.mission_figures(paper_design, data, 100.0, t, truth)
    assert r["hover_in_dig"] and r["hover_refinements"] == 1
    assert r["hover_reference_error_m"] == pytest.approx(0.05, abs=1e-9)
    # ... but not when DIG_OVER stays off after it
    data["arva_search_status"]["status"][t >= 110.0] &= ~np.uint32(1 << 16)
    assert not tool.mission_figures(paper_design, data, 100.0, t, truth)["hover_in_dig"]
    with pytest.raises(RuntimeError, match="arva_search_status"):
        tool.mission_figures(paper_design, {}, 100.0, t, truth)


def test_locate_fault_figures(tool):
    """The injected stop: the gap in arva_dig_point, then STALE and DIG left 3 s after its last
    message, DIG back after its first; STALE anywhere else is reported."""
    import numpy as np
    from arva_es.codegen.px4 import DIG_POINT_PHASES
    dig = next(v for name, v, _ in DIG_POINT_PHASES if name == "DIG")
    t_entry = 50.0
    t_dp = np.concatenate([np.arange(100.0, 200.5, 1.0), np.arange(206.25, 300.0, 1.0)])
    t = np.arange(100.0, 300.0, 0.1)
    stale = (t > 203.05) & (t < 206.35)
    phase = np.where((t > 203.05) & (t < 208.45), dig - 2, dig)
    radius = np.where(t_dp < 210.0, 0.3, 0.2)       # not confident enough to enter DIG until 210 s
    radius[t_dp < 206.0] = 0.36                       # (held in DIG by the hysteresis before the stop)
    radius[(t_dp > 206.0) & (t_dp < 208.0)] = 0.36
    data = {"arva_dig_point": {"timestamp": (t_entry + t_dp) * 1e6, "confidence_radius": radius},
            "arva_search_status": {"timestamp": (t_entry + t) * 1e6, "dig_input": np.where(stale, 2, 1),
                                   "phase": phase}}
    r = tool.locate_fault_figures(data, t_entry, 0.35)
    assert r["locate_gaps"] == 1 and r["locate_gap_s"] == pytest.approx(6.25)
    assert r["confident_after_s"] == pytest.approx(2.0)              # the message at 208.25 s
    assert r["stale_after_s"] == pytest.approx(3.1) and r["dig_left_after_s"] == pytest.approx(3.1)
    assert r["dig_back_after_s"] == pytest.approx(0.25) and r["stale_elsewhere"] is False
    assert tool.locate_fault_figures(data, t_entry, 0.1)["dig_back_after_s"] is None  # never confident
    data["arva_search_status"]["dig_input"] = np.where(stale | (t > 250.0) & (t < 251.0), 2, 1)
    assert tool.locate_fault_figures(data, t_entry, 0.35)["stale_elsewhere"] is True
    data["arva_dig_point"] = {"timestamp": (t_entry + np.arange(100.0, 300.0, 1.0)) * 1e6,
                              "confidence_radius": np.full(200, 0.2)}
    assert tool.locate_fault_figures(data, t_entry, 0.35)["locate_gaps"] == 0


def test_handover_figures(tool):
    """After the flown duration: the last tick before the commander left Search, the switch and
    PX4's rate control counted from it, ticks after the switch counted; inside the flown
    duration nothing counts."""
    import numpy as np
    t_entry, duration = 10.0, 100.0
    t_tick = np.arange(0.0, 100.5, 0.004)                 # the stall at 100.5 s
    t_st = np.array([0.0, 50.0, 99.0, 100.58, 101.0])
    nav = np.array([tool.NAV_EXTERNAL1, 4, tool.NAV_EXTERNAL1, tool.NAV_AUTO_LOITER, tool.NAV_AUTO_LOITER])
    t_cm = np.array([0.0, 99.0, 100.58, 100.6])
    rates = np.array([False, False, False, True])
    data = {"arva_tick": {"timestamp": (t_entry + t_tick) * 1e6},
            "vehicle_status": {"timestamp": (t_entry + t_st) * 1e6, "nav_state": nav},
            "vehicle_control_mode": {"timestamp": (t_entry + t_cm) * 1e6, "flag_control_rates_enabled": rates}}
    r = tool.handover_figures(data, t_entry, duration)
    last = t_tick[-1]
    assert r["handover_last_tick_s"] == pytest.approx(last) and r["handover_nav_state"] == tool.NAV_AUTO_LOITER
    assert r["handover_mode_left_s"] == pytest.approx(100.58 - last)
    assert r["handover_rates_s"] == pytest.approx(100.6 - last) and r["handover_ticks_after"] == 0
    data["arva_tick"]["timestamp"] = (t_entry + np.append(t_tick, 100.7)) * 1e6   # a tick after it
    assert tool.handover_figures(data, t_entry, duration)["handover_ticks_after"] == 1
    assert tool.handover_figures(data, t_entry, 101.5)["handover_mode_left_s"] is None   # never left
    assert tool.handover_figures(data, t_entry, None)["handover_last_tick_s"] is None


def test_event_ids_are_pxs_own(tool):
    """The ids PX4's events extractor gave the module's events (its JSON's sub-ids of the
    autopilot component) for the two dig-point events."""
    assert tool.event_id("arva_search_dig_point") == (1 << 24) | 11466734
    assert tool.event_id("arva_search_dig_point_home") == (1 << 24) | 4048720


def test_dig_point_event_figures(tool, paper_design):
    """The last dig-point event within the duration, decoded and placed against the victim's
    projection through the ground truth's reference; the last dig-point text."""
    import math
    import struct
    from types import SimpleNamespace

    import numpy as np
    geo = paper_design.geometry
    proj = geo.plane_to_ned(geo.victim_projection_plane)
    lat0, lon0 = 47.3977432, 8.5455942
    metre = 180.0 / (math.pi * tool.EARTH_RADIUS_M)
    # 0.3 m north of the projection (east converted at the reference's latitude)
    lat = lat0 + (proj[0] + 0.3) * metre
    lon = lon0 + proj[1] * metre / math.cos(math.radians(lat0))
    good = struct.pack("<iifff", round(lat * 1e7), round(lon * 1e7), 488.2, 0.24, 1.5) + bytes(5)
    far = struct.pack("<iifff", round((lat + 10 * metre) * 1e7), round(lon * 1e7), 488.2, 0.24, 1.5) + bytes(5)
    t_entry = 10.0
    ids = [tool.event_id("arva_search_params_mismatch"), tool.event_id("arva_search_dig_point"),
           tool.event_id("arva_search_dig_point_home"), tool.event_id("arva_search_dig_point")]
    ev = {"timestamp": np.array([-5.0, 50.0, 50.0, 400.0]) * 1e6 + t_entry * 1e6, "id": np.array(ids)}
    for j in range(25):
        ev[f"arguments[{j}]"] = np.array([0, good[j], 0, far[j]])
    data = {"event": ev, "vehicle_local_position_groundtruth": {"ref_lat": np.array([lat0]), "ref_lon": np.array([lon0])}}
    msgs = [SimpleNamespace(message="[arva_search] Search: dig point 47.1 8.5, 488.2 m AMSL", timestamp=50e6 + t_entry * 1e6),
            SimpleNamespace(message="[arva_search] Search: dig point 1.0 m north, 2.0 m east of Home",
                            timestamp=50e6 + t_entry * 1e6),
            SimpleNamespace(message="Search: dig point later", timestamp=400e6 + t_entry * 1e6)]
    r = tool.dig_point_event_figures(paper_design, data, msgs, t_entry, 300.0)
    assert r["dig_events"] == 1 and r["dig_home_events"] == 1 and r["refusal_events"] == 1
    assert r["dig_event_error_m"] == pytest.approx(0.3, abs=0.02) and r["dig_event_alt_m"] == pytest.approx(488.2)
    assert r["dig_event_text"] == "Search: dig point 47.1 8.5, 488.2 m AMSL"
    r = tool.dig_point_event_figures(paper_design, data, msgs, t_entry, None)     # the later, 10 m off
    assert r["dig_events"] == 2 and r["dig_event_error_m"] == pytest.approx(10.3, abs=0.05)
    assert tool.dig_point_event_figures(paper_design, {}, [], t_entry, None)["dig_event_error_m"] is None


def test_sitl_logs_every_tick_of_the_module(tool, paper_design):
    """The SITL check's logger list: the module's replay profile (every message of each of its
    topics, arva_tick included, so that the flight replays), then the check's own topics;
    every line fits PX4's 80-byte line buffer."""
    text = tool.logger_topics(paper_design)
    lines = [line for line in text.splitlines() if not line.startswith("#")]
    assert all(len(line) < 80 for line in text.splitlines())
    entries = {line.split()[0]: line.split()[1:] for line in lines}
    for topic, _ in px4.LOGGED_TOPICS + ((px4.TICK_TOPIC, 0),):
        assert entries[topic] == ["0"], topic
    for line in tool.LOGGED_TOPICS:
        assert entries[line.split()[0]] == line.split()[1:]
    assert len(entries) == len(lines)                     # no topic listed twice


def test_the_flights_ulog_is_replayed(tool, paper_design, tmp_path):
    """cmd_fly's replay: arva-es replay's library on the kept ULog (here one written around a
    host flight's words, tests/host_sim/flights/ulog_helpers.py)."""
    from arva_es.host_sim.loops.compiled_loop import simulate_compiled
    from tests.host_sim.flights import ulog_helpers as U
    result = simulate_compiled(paper_design, 4.0, locate=True)
    U.write_ulog(tmp_path / "f.ulg", U.module_topics(paper_design), U.flight_topics(paper_design, result))
    r = tool.replay_log(paper_design, tmp_path / "f.ulg")
    assert r.ok and r.compared_ticks == result.steps
