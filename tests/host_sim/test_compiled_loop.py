"""The compiled closed loop (host_sim/closed_loop.c) against the Python loop with the SIL controller."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests.conftest import require_module, require_tool


def _words(records: np.ndarray) -> np.ndarray:
    return records.view(np.uint32).reshape(len(records), -1)


@pytest.fixture(scope="module")
def noisy_design():
    """The paper design with realistic estimator noise and a constant wind."""
    from arva_es.design import compute_design, load_config
    cfg = load_config()
    sim = dataclasses.replace(cfg.sim, noise_position_m=0.02, noise_velocity_mps=0.05,
                              noise_angle_rad=0.005, noise_rate_rps=0.01, wind_ned_mps=(3.0, 1.0, 0.0))
    return compute_design(dataclasses.replace(cfg, sim=sim))


def _every_fault():
    from arva_es.host_sim.faults import Fault, FaultScenario
    return FaultScenario(
        faults=(Fault("arva_silence", 3.0, 2.5), Fault("arva_outlier", 6.0, 1.0, magnitude=10.0),
                Fault("arva_outlier", 8.0, 1.0, variant="nan"), Fault("arva_outlier", 10.0, 1.0, variant="min_field"),
                Fault("arva_outlier", 12.0, 1.0, variant="max_field"),
                Fault("position_glitch", 14.0, 1.0, magnitude=0.5, vector=(1.0, 1.0, 0.0)),
                Fault("position_step", 16.0, magnitude=0.3, vector=(0.0, 1.0, 0.0)),
                Fault("frozen_measurements", 18.0, 0.1), Fault("attitude_invalid", 20.0, 0.1),
                Fault("posvel_invalid", 22.0, 0.2), Fault("nav_invalid_all", 24.0, 0.3)),
        start_velocity_ned_mps=(0.5, 0.0, 0.1), emi_scale=2.0, noise_scale=1.2, wind_ned_mps=(2.0, -1.0, 0.0))


@pytest.mark.slow
@pytest.mark.parametrize("with_faults", [False, True])
def test_same_bits_as_the_python_loop(noisy_design, with_faults):
    """Noise, wind, every fault kind, an off-nominal start: the controller sees and sends the
    same bits, and the plant state is the same double, tick for tick."""
    require_tool("gcc", "the compiled loop is C")
    require_module("cffi")
    from arva_es.host_sim.closed_loop import simulate
    from arva_es.host_sim.compiled_loop import simulate_compiled
    from arva_es.host_sim.sil import SILController
    faults = _every_fault() if with_faults else None
    ref = simulate(noisy_design, SILController(noisy_design), 30.0, seed=11, faults=faults)
    got = simulate_compiled(noisy_design, 30.0, seed=11, faults=faults)
    assert got.steps == ref.steps == 7500 and got.aborted == ref.aborted
    np.testing.assert_array_equal(_words(got.inputs), _words(ref.inputs))
    np.testing.assert_array_equal(_words(got.outputs), _words(ref.outputs))
    np.testing.assert_array_equal(got.true_state, ref.true_state)
    if with_faults:   # the faults reached the controller
        assert np.isnan(got.inputs["pos_ned_m"]).any() and np.isnan(got.inputs["field_strength"]).any()


@pytest.mark.slow
def test_abort_on_flip_matches(paper_design):
    """A 3 m start offset flips the vehicle; both loops stop on the same tick with the same reason."""
    require_tool("gcc", "the compiled loop is C")
    from arva_es.host_sim.closed_loop import simulate
    from arva_es.host_sim.compiled_loop import simulate_compiled
    from arva_es.host_sim.faults import FaultScenario
    from arva_es.host_sim.sil import SILController
    fs = FaultScenario(start_offset_ned_m=(3.0, -2.0, 1.0), start_velocity_ned_mps=(2.0, 0.0, 0.0))
    ref = simulate(paper_design, SILController(paper_design), 20.0, seed=2, faults=fs, stop_when_flipped=True)
    got = simulate_compiled(paper_design, 20.0, seed=2, faults=fs, stop_when_flipped=True)
    assert (got.steps, got.aborted) == (ref.steps, ref.aborted)
    np.testing.assert_array_equal(got.true_state, ref.true_state)


def test_transmitter_override_changes_only_the_field(paper_design):
    """Another victim: same navigation inputs on tick 0, another field strength."""
    require_tool("gcc", "the compiled loop is C")
    from arva_es.design.arva_field import dipole_field
    from arva_es.host_sim.compiled_loop import simulate_compiled
    a = simulate_compiled(paper_design, 1.0, seed=3)
    victim = np.asarray(paper_design.geometry.victim_ned) + [5.0, -3.0, 1.0]
    b = simulate_compiled(paper_design, 1.0, seed=3, victim_ned=victim, moment_dir_ned=(0.0, 0.0, 1.0))
    np.testing.assert_array_equal(a.inputs["pos_ned_m"][0], b.inputs["pos_ned_m"][0])
    h = np.linalg.norm(dipole_field(a.true_state[0, :3] - victim, np.array([0.0, 0.0, 1.0])))
    assert b.inputs["field_strength"][0] != a.inputs["field_strength"][0]
    sim = paper_design.config.sim
    emi = np.linalg.norm(sim.arva_bias) + sim.arva_noise_max          # |h_m - h| <= |w|
    assert abs(float(b.inputs["field_strength"][0]) - h) <= emi + 1e-6 * h


def test_refuses_bad_duration(paper_design):
    from arva_es.host_sim.compiled_loop import simulate_compiled
    with pytest.raises(ValueError, match="duration"):
        simulate_compiled(paper_design, float("nan"))


@pytest.mark.slow
def test_localisation_in_the_loop_same_bits_as_the_python_loop(noisy_design):
    """The compiled loop as the localisation's caller (push, work step, dig point into the next
    input) against the Python loop with LocateFeed, under every fault kind: the same inputs and
    outputs word for word, the same published estimates on the same ticks, the mission enters
    DIG, and the campaign's mission verdict of both runs is the same."""
    require_tool("gcc", "the compiled loop is C")
    require_module("cffi")
    from arva_es.host_sim.campaign_run import judge_mission
    from arva_es.host_sim.closed_loop import simulate
    from arva_es.host_sim.compiled_loop import simulate_compiled
    from arva_es.host_sim.locate_run import LocateFeed
    from arva_es.host_sim.sil import SILController
    faults = _every_fault()
    # 160 s: the DIG entry of this noisy, faulted flight moves by tens of seconds with any
    # change of the flight (124 s before the noise-aware ES heading, 148 s with it)
    ref = simulate(noisy_design, SILController(noisy_design), 160.0, seed=6, faults=faults,
                   locate=LocateFeed(noisy_design))
    got = simulate_compiled(noisy_design, 160.0, seed=6, faults=faults, locate=True)
    np.testing.assert_array_equal(_words(got.inputs), _words(ref.inputs))
    np.testing.assert_array_equal(_words(got.outputs), _words(ref.outputs))
    np.testing.assert_array_equal(got.true_state, ref.true_state)
    a, b = got.extra["locate"], ref.extra["locate"]
    assert (a.calls, a.first_sample_s) == (b.calls, b.first_sample_s) == (8000, 0.0)
    np.testing.assert_array_equal(a.time_s, b.time_s)
    assert len(a.estimates) >= 5 and a.estimates.tobytes() == b.estimates.tobytes()
    assert (got.inputs["dig_valid"] == 1).any(), "the dig point reached the controller"
    assert ((got.outputs["status"].astype(np.int64) >> 8) & 3 == 3).any(), "the mission entered DIG"
    verdict = judge_mission(got, noisy_design, "success", False)
    assert verdict == judge_mission(ref, noisy_design, "success", False)
    assert verdict["mission"]["t_dig_entry_s"] is not None and verdict["mission"]["dig_estimates"] == len(a.estimates)
    # without the switch the loop offers no dig point (the ES alone, as before)
    alone = simulate_compiled(noisy_design, 20.0, seed=5, faults=faults)
    assert "locate" not in alone.extra and not alone.inputs["dig_valid"].any()


def _same_flight(a, b) -> None:
    assert (a.steps, a.aborted) == (b.steps, b.aborted)
    np.testing.assert_array_equal(a.time_s, b.time_s)
    np.testing.assert_array_equal(_words(a.inputs), _words(b.inputs))
    np.testing.assert_array_equal(_words(a.outputs), _words(b.outputs))
    np.testing.assert_array_equal(a.true_state, b.true_state)


@pytest.mark.slow
def test_es_only_flight_from_the_checkpoint_same_bits(noisy_design):
    """The ES-only flight flown on from the mission's checkpoint (the first tick where the dig
    estimate changes the controller's state or output) is, word for word, the run flown from
    tick 0 without the localisation, under noise and every fault kind; recording the
    checkpoint leaves the mission's own flight unchanged."""
    require_tool("gcc", "the compiled loop is C")
    from arva_es.host_sim.compiled_loop import fly_es_only, simulate_compiled
    faults = _every_fault()
    plain = simulate_compiled(noisy_design, 160.0, seed=6, faults=faults, locate=True)
    mission = simulate_compiled(noisy_design, 160.0, seed=6, faults=faults, locate=True, es_only_checkpoint=True)
    _same_flight(mission, plain)
    assert mission.extra["locate"].estimates.tobytes() == plain.extra["locate"].estimates.tobytes()
    tick = int(mission.extra["es_only_checkpoint"].checkpoint.tick)
    first_dig_input = int(np.argmax(mission.inputs["dig_valid"] != 0))
    assert 0 < first_dig_input <= tick < mission.steps, "the flights part after the first estimate"
    es_only = fly_es_only(mission)
    _same_flight(es_only, simulate_compiled(noisy_design, 160.0, seed=6, faults=faults, stop_when_flipped=False))
    assert "locate" not in es_only.extra and not es_only.inputs["dig_valid"].any()
    # the mission's arrays are not touched by the ES-only flight
    _same_flight(mission, plain)


@pytest.mark.slow
def test_es_only_flight_that_never_parted_and_a_stale_noise_buffer(noisy_design):
    """A mission that never received an estimate is its own ES-only flight (the dig words
    aside); a checkpoint whose estimator noise was overwritten by a later draw is refused."""
    require_tool("gcc", "the compiled loop is C")
    from arva_es.host_sim.compiled_loop import fly_es_only, simulate_compiled
    faults = _every_fault()
    mission = simulate_compiled(noisy_design, 8.0, seed=4, faults=faults, locate=True, es_only_checkpoint=True)
    assert not mission.inputs["dig_valid"].any() and int(mission.extra["es_only_checkpoint"].checkpoint.tick) == -1
    _same_flight(fly_es_only(mission), simulate_compiled(noisy_design, 8.0, seed=4, faults=faults))
    with pytest.raises(ValueError, match="es_only_checkpoint"):
        fly_es_only(simulate_compiled(noisy_design, 8.0, seed=4, faults=faults, locate=True))
    later = simulate_compiled(noisy_design, 60.0, seed=4, faults=faults, locate=True, es_only_checkpoint=True)
    simulate_compiled(noisy_design, 1.0, seed=5, faults=faults)          # draws into the shared buffer
    with pytest.raises(RuntimeError, match="noise buffer"):
        fly_es_only(later)
