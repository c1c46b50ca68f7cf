"""Closed loop: bookkeeping with the numpy reference, convergence with the generated C (SIL)."""

import numpy as np
import pytest

from tests.conftest import require_module, require_tool


def _sil(design):
    require_tool("gcc", "SIL compiles the generated C")
    require_module("host_sim.sil")
    from host_sim.sil import SILController
    return SILController(design)


def test_records_and_on_tick(paper_design):
    require_tool("gcc", "the plant step is compiled C")
    from host_sim.closed_loop import simulate
    from host_sim.mil import MILController
    seen = []
    res = simulate(paper_design, MILController(paper_design), 2.0, seed=4,
                   on_tick=lambda k, inp, out: seen.append((k, int(inp["arva_new"]), float(out["thrust_n"]))))
    n = 2 * paper_design.rates.llc_hz
    assert res.steps == n and [s[0] for s in seen] == list(range(n))
    assert [s[2] for s in seen] == list(res.outputs["thrust_n"].astype(float))
    np.testing.assert_array_equal(np.nonzero(res.inputs["arva_new"])[0], [0, paper_design.rates.ticks_per_arva])
    np.testing.assert_allclose(res.true_state[0, :3], paper_design.config.scenario.start_ned_m)
    # the controller saw the true state rounded to float32 (no noise configured)
    np.testing.assert_array_equal(res.inputs["pos_ned_m"], res.true_state[:, :3].astype(np.float32))


def test_same_seed_same_run_other_seed_other_noise(paper_design):
    require_tool("gcc", "the plant step is compiled C")
    from host_sim.closed_loop import simulate
    from host_sim.mil import MILController
    ctrl = MILController(paper_design)
    a = simulate(paper_design, ctrl, 3.0, seed=7)
    b = simulate(paper_design, ctrl, 3.0, seed=7)
    c = simulate(paper_design, ctrl, 3.0, seed=8)
    np.testing.assert_array_equal(a.true_state, b.true_state)
    assert not np.array_equal(a.arva_field, c.arva_field)


def test_sil_converges_towards_p_star(paper_design):
    """90 s of the paper scenario: the loiter centre closes most of the ~40 m to p*."""
    from host_sim.closed_loop import simulate
    from host_sim.metrics import loiter_centre
    res = simulate(paper_design, _sil(paper_design), 90.0, seed=1)
    geo = paper_design.geometry
    tc, centre = loiter_centre(res.time_s, res.pos_plane[:, :2], paper_design.es.period_s)
    err = np.linalg.norm(centre - geo.p_star_plane, axis=1)
    start = np.linalg.norm(geo.start_plane[:2] - geo.p_star_plane)
    assert start > 30.0
    assert err[-1] < 0.25 * start, f"centre still {err[-1]:.1f} m from p* (started {start:.1f} m)"
    assert err[-1] < err[len(err) // 2]
    assert np.abs(res.vel_ned).max() < 2 * paper_design.config.vehicle.v_max_mps
