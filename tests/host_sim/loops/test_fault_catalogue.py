"""The fault catalogue, flown with the generated C (SIL): no case loses the vehicle.

Each case is short (the fault, then the 10 s recovery window of host_sim/plant/faults.py); the
verdict is :func:`arva_es.host_sim.judging.metrics.vehicle_lost` (tilt > 90 deg, or not back within
2 m of the reference 10 s after the fault ends).  The Monte Carlo over random scenarios, onsets
and seeds is ``arva-es campaign`` (configs/campaign-default.toml, tests/host_sim/campaigns/test_campaign.py).
"""

import math

import numpy as np
import pytest

from arva_es.host_sim.plant.faults import Fault, FaultScenario
from tests.conftest import require_module, require_tool

S = FaultScenario
CATALOGUE = {
    "start_5m_off_2mps": (S(start_offset_ned_m=(3.0, 3.0, 2.6), start_velocity_ned_mps=(2.0, 0.0, 0.0)), 15.0),
    "start_5m_below_plane": (S(start_offset_ned_m=(0.0, 0.0, 5.0), start_velocity_ned_mps=(0.0, -2.0, 0.0)), 15.0),
    "position_step_5m": (S(faults=(Fault("position_step", 8.0, magnitude=5.0, vector=(1.0, 1.0, 0.0)),)), 20.0),
    "position_step_5m_vertical": (S(faults=(Fault("position_step", 8.0, magnitude=5.0, vector=(0.0, 0.0, 1.0)),)), 20.0),
    "position_glitch_5m_0.1s": (S(faults=(Fault("position_glitch", 8.0, 0.1, magnitude=5.0, vector=(0.0, 1.0, 0.0)),)), 20.0),
    "position_glitch_0.5m_0.1s": (S(faults=(Fault("position_glitch", 8.0, 0.1, magnitude=0.5),)), 20.0),
    "nav_invalid_all_0.2s": (S(faults=(Fault("nav_invalid_all", 8.0, 0.2),)), 20.0),
    "nav_invalid_all_0.5s": (S(faults=(Fault("nav_invalid_all", 11.3, 0.5),)), 25.0),
    "posvel_invalid_1s": (S(faults=(Fault("posvel_invalid", 8.0, 1.0),)), 20.0),
    "posvel_invalid_20s": (S(faults=(Fault("posvel_invalid", 8.0, 20.0),)), 41.0),
    "attitude_invalid_0.2s": (S(faults=(Fault("attitude_invalid", 8.0, 0.2),)), 20.0),
    "frozen_0.1s": (S(faults=(Fault("frozen_measurements", 8.0, 0.1),)), 20.0),
    "frozen_0.5s": (S(faults=(Fault("frozen_measurements", 8.0, 0.5),)), 20.0),
    "frozen_1s": (S(faults=(Fault("frozen_measurements", 8.3, 1.0),)), 20.0),
    "frozen_1s_noise_2x": (S(faults=(Fault("frozen_measurements", 9.1, 1.0),), noise_scale=2.0), 21.0),
    "arva_silence_8s": (S(faults=(Fault("arva_silence", 8.0, 8.0),)), 29.0),
    "arva_silence_forever": (S(faults=(Fault("arva_silence", 8.0, math.inf),)), 30.0),
    "arva_outlier_x0.1": (S(faults=(Fault("arva_outlier", 10.0, 1.0, magnitude=0.1),)), 24.0),
    "arva_outlier_x10": (S(faults=(Fault("arva_outlier", 10.0, 1.0, magnitude=10.0),)), 24.0),
    "arva_outlier_min_field": (S(faults=(Fault("arva_outlier", 10.0, 1.0, variant="min_field"),)), 24.0),
    "arva_outlier_max_field": (S(faults=(Fault("arva_outlier", 10.0, 1.0, variant="max_field"),)), 24.0),
    "arva_outlier_nan": (S(faults=(Fault("arva_outlier", 10.0, 1.0, variant="nan"),)), 24.0),
    "emi_10x": (S(emi_scale=10.0), 40.0),
    "estimator_noise_3x": (S(noise_scale=3.0), 40.0),
    "wind_10mps": (S(wind_ned_mps=(7.07, -7.07, 0.0)), 40.0),
}


@pytest.fixture(scope="module")
def sil(paper_design):
    require_tool("gcc", "SIL compiles the generated C")
    require_module("arva_es.host_sim.controllers.sil")
    from arva_es.host_sim.controllers.sil import SILController
    return SILController(paper_design)


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(CATALOGUE))
def test_fault_does_not_lose_the_vehicle(paper_design, sil, case):
    """One seed per case here (CI time); ``arva-es campaign`` draws onsets and seeds."""
    seed = 1 + sorted(CATALOGUE).index(case) % 3
    from arva_es.host_sim.loops.closed_loop import simulate
    from arva_es.host_sim.judging.metrics import vehicle_lost
    scenario, duration = CATALOGUE[case]
    res = simulate(paper_design, sil, duration, seed=seed, faults=scenario, stop_when_flipped=True)
    lost, why = vehicle_lost(res)
    assert not lost, f"{case}, seed {seed}: {why}"


@pytest.mark.parametrize("case", sorted(CATALOGUE))
def test_fault_does_not_lose_the_vehicle_with_the_tuned_configuration(tuned_design, case):
    """The same catalogue with configs/tuned.toml (faster, larger orbit; the orbit schedule),
    in the compiled loop (the SIL's bits, tests/host_sim/loops/test_compiled_loop.py): no case loses
    the vehicle either."""
    require_tool("gcc", "the compiled closed loop")
    from arva_es.host_sim.loops.compiled_loop import simulate_compiled
    from arva_es.host_sim.judging.metrics import vehicle_lost
    seed = 1 + sorted(CATALOGUE).index(case) % 3
    scenario, duration = CATALOGUE[case]
    res = simulate_compiled(tuned_design, duration, seed=seed, faults=scenario, stop_when_flipped=True)
    lost, why = vehicle_lost(res)
    assert not lost, f"tuned.toml, {case}, seed {seed}: {why}"


@pytest.mark.slow
def test_shaped_reference_in_the_loop_respects_v_max_and_a_max(paper_design, sil):
    """The reference the loops track (the controller's own shaper state) stays within
    v_max and a_max (to binary32 rounding) over a start 5 m off the plane with 2 m/s."""
    from arva_es.host_sim.loops.closed_loop import simulate
    states = []
    scen = CATALOGUE["start_5m_off_2mps"][0]
    res = simulate(paper_design, sil, 30.0, seed=3, faults=scen,
                   on_tick=lambda k, inp, out: states.append(sil.state()["sh_vel"].copy()))
    v = np.array(states, dtype=float)
    sh = paper_design.shaper
    assert np.linalg.norm(v, axis=1).max() <= sh.v_max * (1 + 1e-6)
    rounding = 4 * float(np.spacing(np.float32(sh.v_max))) / sh.ts    # binary32 velocity words
    assert (np.linalg.norm(np.diff(v, axis=0), axis=1) / sh.ts).max() <= sh.a_max + rounding
    assert np.all(np.isfinite(res.vel_ned))


@pytest.mark.slow
@pytest.mark.parametrize("config", ["paper", "tuned"])
@pytest.mark.parametrize("case, speed_bound", [("paper_100s", 1.05), ("position_step_5m", 1.15)])
def test_speed_and_combined_tilt_stay_at_their_limits(request, config, case, speed_bound):
    """The cascade's 3-D velocity command and tilt-vector limits in flight: the paper
    scenario within 1.05 v_max; a 5 m diagonal position step (the loops are asked for v_max
    in a diagonal direction: 6.5 m/s and 48 deg before the limits were vectors) within
    1.15 v_max; the true tilt within 1 deg of max_tilt in both.  With the paper's tuning and
    with configs/tuned.toml."""
    require_tool("gcc", "the compiled closed loop")
    design = request.getfixturevalue(f"{config}_design")
    from arva_es.host_sim.loops.compiled_loop import simulate_compiled
    from arva_es.host_sim.judging.metrics import tilt_rad
    scen, dur = (None, 100.0) if case == "paper_100s" else CATALOGUE[case]
    run = simulate_compiled(design, dur, seed=1, faults=scen)
    v = design.config.vehicle
    assert np.linalg.norm(run.vel_ned, axis=1).max() <= speed_bound * v.v_max_mps
    assert tilt_rad(run.true_state).max() <= v.max_tilt_rad + math.radians(1.0)
