"""The mission frame under estimator resets and steps, flown: a signalled reset and an
unsignalled step (in SEEK and in DIG) are taken into the shift, the dig point is found again
in true coordinates, and a freeze, a navigation outage or 3x the estimator noise never fake a
step.  The generated C flies (host_sim/loops/closed_loop.c); MIL = SIL over a flight with both."""

from __future__ import annotations

import numpy as np
import pytest

from arva_es.codegen.layout import MODE_DIG, STATUS_NAV_RESET, STATUS_NAV_STEP, status_mode
from arva_es.host_sim.plant.faults import Fault, FaultScenario as S
from tests.conftest import require_module, require_tool

#: Onsets in SEEK (40 s) and in DIG (130 s: the paper mission enters DIG at about 100 s).
SEEK_S, DIG_S = 40.0, 130.0
#: Found again within this long of the fault (s), the dig point within this (m, true coordinates).
REFIND_S, FOUND_M = 120.0, 0.5

FRAME_CASES = {
    "reset_4m_in_seek": (S(faults=(Fault("position_reset", SEEK_S, magnitude=4.0, vector=(1.0, -1.0, 0.2)),)),
                         SEEK_S, "reset"),
    "reset_5m_in_dig": (S(faults=(Fault("position_reset", DIG_S, magnitude=5.0, vector=(1.0, 1.0, 0.3)),)),
                        DIG_S, "reset"),
    "step_2m_in_seek": (S(faults=(Fault("position_step", SEEK_S, magnitude=2.0, vector=(0.0, 1.0, 0.0)),)),
                        SEEK_S, "step"),
    "step_5m_in_dig": (S(faults=(Fault("position_step", DIG_S, magnitude=5.0, vector=(1.0, 1.0, 0.0)),)),
                       DIG_S, "step"),
    "step_0.5m_in_dig_3x_noise": (S(noise_scale=3.0, faults=(Fault("position_step", DIG_S, magnitude=0.5,
                                                                    vector=(-1.0, 0.3, 0.0)),)), DIG_S, "step"),
}


@pytest.fixture(scope="module")
def fly(paper_design):
    require_tool("gcc", "the compiled loop is C")
    require_module("cffi")
    from arva_es.host_sim.loops.compiled_loop import simulate_compiled

    def run(faults, duration_s=DIG_S + REFIND_S + 10.0):
        return simulate_compiled(paper_design, duration_s, seed=1, faults=faults, locate=True)
    return run


def _true_dig_error(run, design) -> np.ndarray:
    """Per tick: the held dig point's distance from the victim's projection in true coordinates."""
    from arva_es.host_sim.judging.outcome import frame_offset_plane
    offset = frame_offset_plane(run.faults, design.geometry, run.time_s,
                                run.outputs["nav_shift_ned_m"].astype(float))
    proj = np.asarray(design.geometry.victim_projection_plane, dtype=float)
    return np.linalg.norm(run.outputs["dig_plane_m"].astype(float) - offset - proj, axis=1)


@pytest.mark.parametrize("case", sorted(FRAME_CASES))
def test_reset_or_step_is_found_again_in_true_coordinates(paper_design, fly, case):
    from arva_es.host_sim.judging.outcome import WRONG_M, dig_outcome
    scenario, onset, kind = FRAME_CASES[case]
    run = fly(scenario)
    status = run.outputs["status"]
    k0 = int(round(onset / run.dt))
    offset = np.asarray(scenario.faults[0].offset_ned)
    # taken into the shift on the fault's tick (a 0.5 m step under 3x noise within 10 ticks), as
    # what it is: a signalled reset by its delta, bit for bit; a step as the estimator saw it
    bit, other = (STATUS_NAV_RESET, STATUS_NAV_STEP) if kind == "reset" else (STATUS_NAV_STEP, STATUS_NAV_RESET)
    seen = np.flatnonzero(status & bit)
    assert len(seen) == 1 and k0 <= seen[0] <= k0 + 10, seen / run.dt
    assert not np.any(status & other)
    shift = run.outputs["nav_shift_ned_m"]
    assert not shift[:seen[0]].any()
    if kind == "reset":
        np.testing.assert_array_equal(shift[-1], offset.astype(np.float32))
    else:   # the step as one tick's position saw it: within 4 sigma of its noise
        sigma = paper_design.config.sim.noise_position_m * scenario.noise_scale
        assert np.linalg.norm(shift[-1] - offset) <= 4.0 * sigma
    # found again within REFIND_S of the fault, held to the end, never confidently wrong
    err = _true_dig_error(run, paper_design)
    good = (status_mode(status) == MODE_DIG) & (err <= FOUND_M)
    assert good[-1]
    bad_after = np.flatnonzero(~good[k0:])
    back = 0.0 if len(bad_after) == 0 else (bad_after[-1] + 1) * run.dt
    assert back <= REFIND_S, back
    out = dig_outcome(run, np.asarray(paper_design.geometry.victim_projection_plane))
    assert out["dig_outcome"] == "found" and out["max_held_error_m"] <= WRONG_M, out


QUIET_CASES = {
    "frozen_1s_in_seek": S(faults=(Fault("frozen_measurements", SEEK_S, 1.0),)),
    "frozen_1s_in_dig": S(faults=(Fault("frozen_measurements", DIG_S, 1.0),)),
    "nav_invalid_all_1s": S(faults=(Fault("nav_invalid_all", SEEK_S + 0.3, 1.0),)),
    "posvel_invalid_10s": S(faults=(Fault("posvel_invalid", SEEK_S, 10.0),)),
    "noise_3x": S(noise_scale=3.0),
}


@pytest.mark.parametrize("case", sorted(QUIET_CASES))
def test_freeze_outage_and_noise_fake_no_step(paper_design, fly, case):
    """After a freeze (the whole estimator output repeats) or an invalid window the detector
    starts again without detecting; 3x the estimator noise stays far below the threshold."""
    from arva_es.host_sim.judging.outcome import dig_outcome
    run = fly(QUIET_CASES[case])
    assert not np.any(run.outputs["status"] & (STATUS_NAV_STEP | STATUS_NAV_RESET))
    assert not run.outputs["nav_shift_ned_m"].any()
    assert dig_outcome(run, np.asarray(paper_design.geometry.victim_projection_plane))["found"]


def test_a_step_inside_an_outage_is_not_detected_but_a_reset_is_taken(paper_design, fly):
    """The documented limit: a position that comes back from an outage elsewhere is not judged
    (the vehicle flew blind); a signalled reset during it still moves the shift."""
    scenario = S(faults=(Fault("posvel_invalid", SEEK_S, 2.0), Fault("position_step", SEEK_S + 1.0, magnitude=1.0),
                         Fault("position_reset", SEEK_S + 1.5, magnitude=2.0, vector=(0.0, 1.0, 0.0))))
    run = fly(scenario, 60.0)
    status = run.outputs["status"]
    assert not np.any(status & STATUS_NAV_STEP)
    assert np.count_nonzero(status & STATUS_NAV_RESET) == 1
    np.testing.assert_array_equal(run.outputs["nav_shift_ned_m"][-1], np.float32([0.0, 2.0, 0.0]))


def test_mil_sil_bit_exact_over_a_flight_with_a_reset_and_a_step(paper_design):
    require_tool("gcc", "the host C compiler builds the SIL library")
    require_module("cffi")
    from arva_es.host_sim.controllers.mil import MILController
    from arva_es.host_sim.controllers.sil import SILController
    from arva_es.host_sim.flights.compare import compare_closed_loop
    faults = S(faults=(Fault("position_reset", 3.0, magnitude=2.0, vector=(1.0, -1.0, 0.5)),
                       Fault("position_step", 5.0, magnitude=1.5, vector=(0.0, 1.0, 0.0)),
                       Fault("frozen_measurements", 7.0, 0.2), Fault("posvel_invalid", 8.0, 0.5)),
               noise_scale=2.0)
    driver = SILController(paper_design)
    seen = []

    class Recorded:                      # the driver, its status words kept
        name = "sil"

        def reset(self):
            driver.reset()

        def state(self):
            return driver.state()

        def tick(self, inp):
            out = driver.tick(inp)
            seen.append(int(out["status"]))
            return out

    result = compare_closed_loop(paper_design, [Recorded(), MILController(paper_design)], 10.0, seed=3,
                                 faults=faults)
    assert result.ticks == 10 * paper_design.rates.llc_hz
    assert result.pairs[0].mismatched_words == 0, result.pairs[0].as_dict()
    seen = np.array(seen)                # the flight met both events
    assert np.count_nonzero(seen & STATUS_NAV_RESET) == 1 and np.count_nonzero(seen & STATUS_NAV_STEP) == 1
