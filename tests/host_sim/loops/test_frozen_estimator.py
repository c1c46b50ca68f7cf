"""A frozen estimator (every navigation word repeating) in flight: the blind ticks of
firmware/CONTROLLER.md (the vehicle levelled on the controller's own attitude prediction)
keep it within the tilt and speed bounds in every phase.

Flown in the compiled loop (the SIL's bits) with the localisation, so that the mission reaches
DIG: freezes of 0.1-1 s in SEEK and in the DIG hover, with the default spec's estimator noise
at its top (2x) and beyond it (3x).  Before the blind ticks, a 0.66 s freeze in the DIG hover
flipped the vehicle and freezes of 0.5-1 s reached 50-90 deg of tilt.
"""

import math

import numpy as np
import pytest

from arva_es.host_sim.plant.faults import Fault, FaultScenario
from tests.conftest import require_tool

TILT_MAX_RAD = math.radians(45.0)
SPEED_MAX_VMAX = 1.25


@pytest.fixture(scope="module", params=["paper", pytest.param("default", marks=pytest.mark.slow)])
def flown(request):
    """The design and when its mission (seed 1, localisation on) enters DIG."""
    require_tool("gcc", "the compiled closed loop")
    from arva_es.codegen.layout import MODE_DIG, status_mode
    from arva_es.host_sim.loops.compiled_loop import simulate_compiled
    design = request.getfixturevalue(f"{request.param}_design")
    run = simulate_compiled(design, 200.0, seed=1, locate=True)
    in_dig = np.flatnonzero(status_mode(run.outputs["status"]) == MODE_DIG)
    assert in_dig.size, "the mission never entered DIG"
    return design, float(run.time_s[in_dig[0]])


def _freeze(design, onset, duration, seed, noise_scale):
    from arva_es.host_sim.loops.compiled_loop import simulate_compiled
    fs = FaultScenario(faults=(Fault("frozen_measurements", onset, duration),), noise_scale=noise_scale)
    return simulate_compiled(design, onset + duration + 8.0, seed=seed, faults=fs, locate=True,
                             stop_when_flipped=True)


@pytest.mark.parametrize("phase", ["seek", "dig"])
@pytest.mark.parametrize("duration", [pytest.param(0.1, marks=pytest.mark.slow),
                                      pytest.param(0.5, marks=pytest.mark.slow), 1.0])
def test_freeze_flown_within_tilt_and_speed(flown, phase, duration):
    """From the freeze to 8 s after it (the rejoin included): tilt <= 45 deg, speed <= 1.25
    v_max, never aborted, for three onsets and seeds at 2x and 3x estimator noise."""
    from arva_es.codegen.layout import MODE_DIG, status_mode
    from arva_es.host_sim.judging.metrics import tilt_rad
    design, t_dig = flown
    v_max = design.config.vehicle.v_max_mps
    onsets = (30.0, 45.5, 61.3) if phase == "seek" else (t_dig + 15.0, t_dig + 22.7, t_dig + 31.1)
    for i, onset in enumerate(onsets):
        for noise_scale in (2.0, 3.0):
            run = _freeze(design, onset, duration, seed=i + 1, noise_scale=noise_scale)
            assert run.aborted is None, (phase, onset, noise_scale, run.aborted)
            after = run.time_s >= onset
            if phase == "dig":
                k = np.searchsorted(run.time_s, onset)
                assert status_mode(run.outputs["status"][k]) == MODE_DIG, "not hovering in DIG"
            tilt = tilt_rad(run.true_state[after]).max()
            speed = np.linalg.norm(run.vel_ned[after], axis=1).max()
            assert tilt <= TILT_MAX_RAD, (phase, onset, noise_scale, math.degrees(tilt))
            assert speed <= SPEED_MAX_VMAX * v_max, (phase, onset, noise_scale, speed / v_max)


@pytest.mark.parametrize("phase", ["strip", "start", "hold"])
def test_freeze_of_one_second_in_the_other_phases(paper_design, phase):
    """A 1 s freeze at 2x estimator noise in 8 m/s of wind: in the strip search (victim beyond
    the receiver's range), in the transient of an off-nominal start (2 m off, 2 m/s) and in
    HOLD (the receiver silent): tilt <= 45 deg, speed <= 1.25 v_max, never aborted."""
    require_tool("gcc", "the compiled closed loop")
    from arva_es.codegen.layout import MODE_HOLD, MODE_SEEK, MODE_STRIP, status_mode
    from arva_es.host_sim.judging.metrics import tilt_rad
    from arva_es.host_sim.loops.compiled_loop import simulate_compiled
    v_max = paper_design.config.vehicle.v_max_mps
    start = np.asarray(paper_design.config.scenario.start_ned_m, dtype=float)
    victim, off, vel, faults = None, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), []
    if phase == "strip":
        victim, onset, mode = start + np.array([0.0, 200.0, 15.0]), 12.0, MODE_STRIP
    elif phase == "start":
        onset, mode, off, vel = 1.5, MODE_SEEK, (2.0, -2.0, 0.5), (2.0, 1.5, 0.3)
    else:
        onset, mode = 45.0, MODE_HOLD
        faults.append(Fault("arva_silence", onset - 9.0, 20.0))
    for i, wind_dir in enumerate((0.3, 2.2, -1.9)):
        fs = FaultScenario(faults=(*faults, Fault("frozen_measurements", onset, 1.0)), noise_scale=2.0,
                           wind_ned_mps=(8.0 * math.cos(wind_dir), 8.0 * math.sin(wind_dir), 0.2),
                           start_offset_ned_m=off, start_velocity_ned_mps=vel)
        run = simulate_compiled(paper_design, onset + 9.0, seed=i + 1, faults=fs, locate=True,
                                victim_ned=victim, stop_when_flipped=True)
        assert run.aborted is None, (phase, wind_dir, run.aborted)
        k = np.searchsorted(run.time_s, onset)
        assert status_mode(run.outputs["status"][k]) == mode, (phase, status_mode(run.outputs["status"][k]))
        after = run.time_s >= onset
        tilt = tilt_rad(run.true_state[after]).max()
        speed = np.linalg.norm(run.vel_ned[after], axis=1).max()
        assert tilt <= TILT_MAX_RAD, (phase, wind_dir, math.degrees(tilt))
        assert speed <= SPEED_MAX_VMAX * v_max, (phase, wind_dir, speed / v_max)


def test_freeze_is_flown_blind_and_ends_with_a_rejoin(paper_design):
    """The status says BLIND on exactly the repeated ticks (the first one repeats the tick
    before the window), and the reference
    restarts at the vehicle when the estimator returns (no step in the position error)."""
    require_tool("gcc", "the compiled closed loop")
    from arva_es.codegen.layout import STATUS_BLIND, STATUS_INPUT_INVALID
    onset, duration = 40.0, 0.6
    run = _freeze(paper_design, onset, duration, seed=2, noise_scale=1.0)
    blind = (run.outputs["status"] & STATUS_BLIND) != 0
    frozen = (run.time_s >= onset) & (run.time_s < onset + duration)
    assert np.array_equal(blind, frozen)
    assert not np.any(run.outputs["status"][frozen] & STATUS_INPUT_INVALID)   # within 1 s: full law
    end = np.flatnonzero(frozen)[-1] + 1
    err = np.linalg.norm(run.inputs["pos_ned_m"][end] - run.outputs["ref_ned_m"][end + 1])
    assert err < 0.05, err


def test_a_still_hovering_vehicle_is_not_misjudged(paper_design):
    """A noise-free estimator over the DIG hover (the vehicle genuinely still): whatever the
    repeat check decides, the hover is what it is with a perfect estimator, within 1 deg and
    0.1 m of the dig reference and no fallback."""
    require_tool("gcc", "the compiled closed loop")
    from arva_es.codegen.layout import MODE_DIG, STATUS_INPUT_INVALID, status_mode
    from arva_es.host_sim.loops.compiled_loop import simulate_compiled
    from arva_es.host_sim.judging.metrics import tilt_rad
    run = simulate_compiled(paper_design, 200.0, seed=1, locate=True, noise_sigma=(0.0, 0.0, 0.0, 0.0))
    mode = status_mode(run.outputs["status"])
    in_dig = np.flatnonzero(mode == MODE_DIG)
    assert in_dig.size
    hover = np.zeros(run.steps, bool)
    hover[in_dig[0] + int(20.0 / run.dt):] = True
    hover &= mode == MODE_DIG
    assert np.count_nonzero(hover) > 50 * paper_design.rates.llc_hz
    assert not np.any(run.outputs["status"][hover] & STATUS_INPUT_INVALID)
    assert tilt_rad(run.true_state[hover]).max() < math.radians(1.0)
    off = np.linalg.norm(run.true_state[hover, 0:3] - run.outputs["ref_ned_m"][hover], axis=1)
    assert off.max() < 0.1, off.max()
