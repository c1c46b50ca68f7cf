"""The mission verdict in true coordinates: found, late, confidently wrong, time to find, and the
estimator frame beside it (a position step moves the frame, not the dig point)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from arva_es.codegen.layout import MODE_DIG, MODE_SEEK, MODE_STRIP, STATUS_DIG_OVER, STATUS_MODE_SHIFT
from arva_es.host_sim.controllers.protocol import OUTPUT_DTYPE
from arva_es.host_sim.judging.outcome import confident_fit, dig_outcome, frame_offset_plane
from arva_es.host_sim.plant.faults import Fault, FaultScenario

DT = 0.5
#: A slope: the plane's x axis climbs 30 deg out of north, y is east.
C, S = math.cos(math.radians(30)), math.sin(math.radians(30))
GEOMETRY = SimpleNamespace(plane_rotation=np.array([[C, 0.0, S], [0.0, 1.0, 0.0], [-S, 0.0, C]]))
VICTIM = np.array([10.0, -4.0])


def _run(published, phases, over_from=None, faults=()):
    """A recorded mission: ``phases`` [(mode, ticks), ...], ``published`` the held dig point
    (plane) per tick, DIG_OVER from tick ``over_from`` while in DIG."""
    modes = np.concatenate([np.full(n, m) for m, n in phases])
    out = np.zeros(len(modes), OUTPUT_DTYPE)
    out["status"] = modes.astype(np.uint32) << STATUS_MODE_SHIFT
    if over_from is not None:
        k = np.arange(len(modes))
        out["status"][(k >= over_from) & (modes == MODE_DIG)] |= STATUS_DIG_OVER
    out["dig_plane_m"] = np.broadcast_to(published, (len(modes), 2))
    return SimpleNamespace(dt=DT, time_s=np.arange(len(modes)) * DT, outputs=out,
                           faults=FaultScenario(faults=tuple(faults)), design=SimpleNamespace(geometry=GEOMETRY))


def test_found_time_to_find_runs_from_the_first_signal_to_the_vehicle_over_the_point():
    run = _run(VICTIM + [0.3, 0.0], [(MODE_STRIP, 20), (MODE_SEEK, 40), (MODE_DIG, 100)], over_from=70)
    out = dig_outcome(run, VICTIM)
    assert out["dig_outcome"] == "found" and out["found"]
    assert out["t_signal_s"] == 10.0 and out["time_to_find_s"] == pytest.approx(70 * DT - 10.0)
    assert out["held_dig_error_m"] == pytest.approx(0.3) == out["held_dig_error_estimator_frame_m"]
    assert out["frame_offset_m"] == 0.0
    late = dig_outcome(run, VICTIM, deadline_s=20.0)
    assert late["dig_outcome"] == "late" and not late["found"] and late["time_to_find_s"] == 25.0
    never_over = dig_outcome(_run(VICTIM, [(MODE_SEEK, 10), (MODE_DIG, 10)]), VICTIM)
    assert never_over["dig_outcome"] == "late" and never_over["time_to_find_s"] is None


def test_off_withheld_and_wrong():
    assert dig_outcome(_run(VICTIM + [0.7, 0.0], [(MODE_SEEK, 5), (MODE_DIG, 5)], 5), VICTIM)["dig_outcome"] == "off"
    assert dig_outcome(_run(VICTIM, [(MODE_DIG, 5), (MODE_SEEK, 5)], 0), VICTIM)["dig_outcome"] == "withheld"
    assert dig_outcome(_run(VICTIM, [(MODE_SEEK, 5)]), VICTIM)["max_held_error_m"] is None
    wrong = dig_outcome(_run(VICTIM + [0.0, 1.2], [(MODE_DIG, 5), (MODE_SEEK, 5)], 0), VICTIM)
    assert wrong["dig_outcome"] == "confidently_wrong" and wrong["max_held_error_m"] == pytest.approx(1.2)


def test_a_position_step_moves_the_frame_and_the_judge_sees_through_it():
    """The estimator steps 3 m north at 5 s: a fit made after it publishes the victim 3 m
    (rotated into the plane) off, over the true victim - found in true coordinates, 3 m off
    in the estimator's frame; a dig point held from before the step is confidently wrong."""
    step = Fault("position_step", 5.0, magnitude=3.0, vector=(1.0, 0.0, 0.0))
    shift = frame_offset_plane(FaultScenario(faults=(step,)), GEOMETRY, np.array([4.5, 5.0, 100.0]))
    np.testing.assert_allclose(shift, [[0.0, 0.0], [3.0 * C, 0.0], [3.0 * C, 0.0]], atol=1e-12)
    phases = [(MODE_SEEK, 20), (MODE_DIG, 20)]
    refit = dig_outcome(_run(VICTIM + shift[1], phases, 20, [step]), VICTIM)
    assert refit["dig_outcome"] == "found" and refit["held_dig_error_m"] == pytest.approx(0.0, abs=1e-6)
    assert refit["held_dig_error_estimator_frame_m"] == pytest.approx(3.0 * C, abs=1e-6)
    assert refit["frame_offset_m"] == pytest.approx(3.0 * C)
    stale = dig_outcome(_run(VICTIM, [(MODE_DIG, 40)], 0, [step]), VICTIM)
    assert stale["dig_outcome"] == "confidently_wrong" and stale["max_held_error_estimator_frame_m"] < 1e-6
    # a glitch moves the position the controller is given while it lasts: the frame moves with
    # it, unless the controller took it into its shift (which cancels it)
    glitch = FaultScenario(faults=(Fault("position_glitch", 5.0, 2.0, magnitude=3.0),))
    np.testing.assert_allclose(frame_offset_plane(glitch, GEOMETRY, np.array([6.0, 7.0])),
                               [[3.0 * C, 0.0], [0.0, 0.0]], atol=1e-12)
    assert not frame_offset_plane(glitch, GEOMETRY, np.array([6.0]), np.array([[3.0, 0.0, 0.0]])).any()
    # a signalled reset taken into the shift: the mission frame is the true one
    reset = FaultScenario(faults=(Fault("position_reset", 5.0, magnitude=3.0, vector=(1.0, 0.0, 0.0)),))
    assert not frame_offset_plane(reset, GEOMETRY, np.array([6.0]), np.array([[3.0, 0.0, 0.0]])).any()


def test_calibration_counts_confident_misses_in_true_coordinates():
    est = np.zeros(4, [("dig_plane_m", "f4", 2), ("radius_m", "f4")])
    est["dig_plane_m"] = VICTIM + [[0.1, 0.0], [0.3, 0.0], [2.0, 0.0], [2.1, 0.0]]
    est["radius_m"] = [0.2, 0.2, 0.2, 5.0]                  # the last is not confident
    track = SimpleNamespace(estimates=est)
    assert confident_fit(track, VICTIM, 0.25) == {"confident_fits": 3, "confident_outside": 2,
                                                  "confident_max_error_m": pytest.approx(2.0)}
    moved = confident_fit(track, VICTIM, 0.25, frame_offset=np.array([[0.0, 0.0]] * 2 + [[2.0, 0.0]] * 2))
    assert moved["confident_outside"] == 1 and moved["confident_max_error_m"] == pytest.approx(0.3, abs=1e-6)
