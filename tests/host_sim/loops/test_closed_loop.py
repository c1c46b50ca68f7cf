"""Closed loop: bookkeeping with the numpy reference, convergence with the generated C (SIL)."""

import pytest

import numpy as np

from tests.conftest import require_module, require_tool


def _sil(design):
    require_tool("gcc", "SIL compiles the generated C")
    require_module("arva_es.host_sim.controllers.sil")
    from arva_es.host_sim.controllers.sil import SILController
    return SILController(design)


def test_records_and_on_tick(paper_design):
    require_tool("gcc", "the plant step is compiled C")
    from arva_es.host_sim.loops.closed_loop import simulate
    from arva_es.host_sim.controllers.mil import MILController
    from arva_es.host_sim.plant.faults import FaultScenario
    seen = []
    res = simulate(paper_design, MILController(paper_design), 2.0, seed=4,
                   on_tick=lambda k, inp, out: seen.append((k, int(inp["arva_new"]), float(out["thrust_n"]))),
                   faults=FaultScenario(noise_scale=0.0))
    n = 2 * paper_design.rates.llc_hz
    assert res.steps == n and [s[0] for s in seen] == list(range(n))
    assert [s[2] for s in seen] == list(res.outputs["thrust_n"].astype(float))
    np.testing.assert_array_equal(np.nonzero(res.inputs["arva_new"])[0], [0, paper_design.rates.ticks_per_arva])
    np.testing.assert_allclose(res.true_state[0, :3], paper_design.config.scenario.start_ned_m)
    # the controller saw the true state rounded to float32 (estimator noise scaled to zero)
    np.testing.assert_array_equal(res.inputs["pos_ned_m"], res.true_state[:, :3].astype(np.float32))


def test_same_seed_same_run_other_seed_other_noise(paper_design):
    require_tool("gcc", "the plant step is compiled C")
    from arva_es.host_sim.loops.closed_loop import simulate
    from arva_es.host_sim.controllers.mil import MILController
    ctrl = MILController(paper_design)
    a = simulate(paper_design, ctrl, 3.0, seed=7)
    b = simulate(paper_design, ctrl, 3.0, seed=7)
    c = simulate(paper_design, ctrl, 3.0, seed=8)
    np.testing.assert_array_equal(a.true_state, b.true_state)
    assert not np.array_equal(a.arva_field, c.arva_field)


@pytest.mark.slow
def test_sil_converges_towards_p_star(paper_design):
    """90 s of the paper scenario: the loiter centre closes most of the ~40 m to p*."""
    from arva_es.host_sim.loops.closed_loop import simulate
    from arva_es.host_sim.judging.metrics import loiter_centre
    res = simulate(paper_design, _sil(paper_design), 90.0, seed=1)
    geo = paper_design.geometry
    tc, centre = loiter_centre(res.time_s, res.pos_plane[:, :2], paper_design.es.period_s)
    err = np.linalg.norm(centre - geo.p_star_plane, axis=1)
    start = np.linalg.norm(geo.start_plane[:2] - geo.p_star_plane)
    assert start > 30.0
    assert err[-1] < 0.25 * start, f"centre still {err[-1]:.1f} m from p* (started {start:.1f} m)"
    assert err[-1] < err[len(err) // 2]
    assert np.abs(res.vel_ned).max() < 2 * paper_design.config.vehicle.v_max_mps


@pytest.mark.slow
def test_search_survives_estimator_noise_and_wind():
    """Realistic estimator noise and a 5 m/s wind: the search still reaches the 1x1 m box.

    This failed (the vehicle flipped) with the first, 13 x omega tuning: it guards the
    choice of LQR weights in configs/paper.toml against being made aggressive again.
    """
    import re

    from arva_es.design import compute_design, parse_config
    from arva_es.design.config import PAPER_CONFIG_PATH
    from arva_es.host_sim.loops.closed_loop import simulate
    from arva_es.host_sim.judging.metrics import compute_metrics
    text = PAPER_CONFIG_PATH.read_text()
    for key, value in {"noise_position_m": "0.02", "noise_velocity_mps": "0.05",
                       "noise_angle_rad": "0.005", "noise_rate_rps": "0.01",
                       "wind_ned_mps": "[4.0, -3.0, 0.5]"}.items():
        text, n = re.subn(rf"^{key} = .*$", f"{key} = {value}", text, flags=re.M)
        assert n == 1, key
    design = compute_design(parse_config(text))
    res = simulate(design, _sil(design), 200.0, seed=5)
    m = compute_metrics(res)
    assert m["t_box1_s"] is not None and m["t_box1_s"] < 200.0, m
    assert m["final_centre_error_m"] < 0.5, m
    assert np.abs(res.true_state[:, 6:8]).max() < 1.0, "tilt beyond 57 deg"
