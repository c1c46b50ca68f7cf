"""The compiled closed loop (host_sim/loops/closed_loop.c) against the Python loop with the SIL controller."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from arva_es.codegen.layout import MODE_DIG, status_mode

from tests.conftest import require_module, require_tool


def _words(records: np.ndarray) -> np.ndarray:
    return records.view(np.uint32).reshape(len(records), -1)


@pytest.fixture(scope="module")
def noisy_design():
    """The paper design with realistic estimator noise and a constant wind."""
    from arva_es.design import compute_design, load_config
    cfg = load_config("paper")
    sim = dataclasses.replace(cfg.sim, noise_position_m=0.02, noise_velocity_mps=0.05,
                              noise_angle_rad=0.005, noise_rate_rps=0.01, wind_ned_mps=(3.0, 1.0, 0.0))
    return compute_design(dataclasses.replace(cfg, sim=sim))


def _every_fault():
    from arva_es.host_sim.plant.faults import Fault, FaultScenario
    return FaultScenario(
        faults=(Fault("arva_silence", 3.0, 2.5), Fault("arva_outlier", 6.0, 1.0, magnitude=10.0),
                Fault("arva_outlier", 8.0, 1.0, variant="nan"), Fault("arva_outlier", 10.0, 1.0, variant="min_field"),
                Fault("arva_outlier", 12.0, 1.0, variant="max_field"),
                Fault("position_glitch", 14.0, 1.0, magnitude=0.5, vector=(1.0, 1.0, 0.0)),
                Fault("position_step", 16.0, magnitude=0.3, vector=(0.0, 1.0, 0.0)),
                Fault("position_reset", 17.0, magnitude=1.5, vector=(1.0, -1.0, 0.5)),
                Fault("position_reset", 18.05, magnitude=0.8, vector=(0.0, 1.0, 0.0)),   # inside the freeze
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
    from arva_es.host_sim.loops.closed_loop import simulate
    from arva_es.host_sim.loops.compiled_loop import simulate_compiled
    from arva_es.host_sim.controllers.sil import SILController
    faults = _every_fault() if with_faults else None
    ref = simulate(noisy_design, SILController(noisy_design), 30.0, seed=11, faults=faults)
    got = simulate_compiled(noisy_design, 30.0, seed=11, faults=faults)
    assert got.steps == ref.steps == 7500 and got.aborted == ref.aborted
    np.testing.assert_array_equal(_words(got.inputs), _words(ref.inputs))
    np.testing.assert_array_equal(_words(got.outputs), _words(ref.outputs))
    np.testing.assert_array_equal(got.true_state, ref.true_state)
    if with_faults:   # the faults reached the controller
        assert np.isnan(got.inputs["pos_ned_m"]).any() and np.isnan(got.inputs["field_strength"]).any()
        # the reset words: two xy resets, one z reset; the one inside the freeze delivered after it
        k = np.flatnonzero(np.diff(got.inputs["xy_reset_counter"].astype(np.int64)))
        assert (k + 1).tolist() == [int(17.0 * 250), int(18.1 * 250)] and got.inputs["xy_reset_counter"][-1] == 2
        assert got.inputs["z_reset_counter"][-1] == 1


@pytest.mark.slow
def test_abort_on_flip_matches(paper_design):
    """A 3 m start offset flips the vehicle; both loops stop on the same tick with the same reason."""
    require_tool("gcc", "the compiled loop is C")
    from arva_es.host_sim.loops.closed_loop import simulate
    from arva_es.host_sim.loops.compiled_loop import simulate_compiled
    from arva_es.host_sim.plant.faults import FaultScenario
    from arva_es.host_sim.controllers.sil import SILController
    fs = FaultScenario(start_offset_ned_m=(3.0, -2.0, 1.0), start_velocity_ned_mps=(2.0, 0.0, 0.0))
    ref = simulate(paper_design, SILController(paper_design), 20.0, seed=2, faults=fs, stop_when_flipped=True)
    got = simulate_compiled(paper_design, 20.0, seed=2, faults=fs, stop_when_flipped=True)
    assert (got.steps, got.aborted) == (ref.steps, ref.aborted)
    np.testing.assert_array_equal(got.true_state, ref.true_state)


def test_transmitter_override_changes_only_the_field(paper_design):
    """Another victim: same navigation inputs on tick 0, another field strength."""
    require_tool("gcc", "the compiled loop is C")
    from arva_es.design.arva_field import dipole_field
    from arva_es.host_sim.loops.compiled_loop import simulate_compiled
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
    from arva_es.host_sim.loops.compiled_loop import simulate_compiled
    with pytest.raises(ValueError, match="duration"):
        simulate_compiled(paper_design, float("nan"))


@pytest.mark.slow
def test_localisation_in_the_loop_same_bits_as_the_python_loop(noisy_design):
    """The compiled loop as the localisation's caller (push, work step, dig point into the next
    input) against the Python loop with LocateFeed, under every fault kind: the same inputs and
    outputs word for word, the same published estimates on the same ticks, the mission enters
    DIG, and the campaign's mission verdict of both runs is the same.  Both loops call the
    localisation's tracks with the one transmitter as track 0: the single unit replayed over
    the flight's samples publishes the same estimates, bit for bit."""
    require_tool("gcc", "the compiled loop is C")
    require_module("cffi")
    from arva_es.host_sim.campaigns.run import judge_mission
    from arva_es.host_sim.loops.closed_loop import simulate
    from arva_es.host_sim.loops.compiled_loop import simulate_compiled
    from arva_es.host_sim.loops.locate_run import LocateFeed
    from arva_es.host_sim.controllers.sil import SILController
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
    from arva_es.host_sim.controllers.locate_sil import LocateSIL
    from arva_es.host_sim.loops.locate_run import run_localisation
    single = run_localisation(noisy_design, got.inputs, got.outputs, unit=LocateSIL(noisy_design))
    np.testing.assert_array_equal(single.time_s, a.time_s)
    assert single.estimates.tobytes() == a.estimates.tobytes() and single.calls == a.calls
    assert (got.inputs["dig_valid"] == 1).any(), "the dig point reached the controller"
    assert (status_mode(got.outputs["status"]) == MODE_DIG).any(), "the mission entered DIG"
    verdict = judge_mission(got, noisy_design, "success", False)
    assert verdict == judge_mission(ref, noisy_design, "success", False)
    assert verdict["mission"]["t_dig_entry_s"] is not None and verdict["mission"]["dig_estimates"] == len(a.estimates)
    # without the switch the loop offers no dig point (the ES alone)
    alone = simulate_compiled(noisy_design, 20.0, seed=5, faults=faults)
    assert "locate" not in alone.extra and not alone.inputs["dig_valid"].any()


def _same_flight(a, b) -> None:
    assert (a.steps, a.aborted) == (b.steps, b.aborted)
    np.testing.assert_array_equal(a.time_s, b.time_s)
    np.testing.assert_array_equal(_words(a.inputs), _words(b.inputs))
    np.testing.assert_array_equal(_words(a.outputs), _words(b.outputs))
    np.testing.assert_array_equal(a.true_state, b.true_state)


@pytest.mark.slow
def test_es_only_flight_flown_alongside_same_bits(noisy_design):
    """The ES-only flight flown alongside the mission (one vehicle up to the first tick where
    the dig estimate changes the plant command, two vehicles through the 2-lane plant tick
    after it) is, word for word, the run flown alone from tick 0 without the localisation,
    under noise and every fault kind; flying it leaves the mission's own flight unchanged."""
    require_tool("gcc", "the compiled loop is C")
    from arva_es.host_sim.loops.compiled_loop import es_only_flight, simulate_compiled
    faults = _every_fault()
    plain = simulate_compiled(noisy_design, 160.0, seed=6, faults=faults, locate=True)
    mission = simulate_compiled(noisy_design, 160.0, seed=6, faults=faults, locate=True, with_es_only=True)
    _same_flight(mission, plain)
    assert mission.extra["locate"].estimates.tobytes() == plain.extra["locate"].estimates.tobytes()
    es_only = es_only_flight(mission)
    split = es_only.extra["split_tick"]
    first_dig_input = int(np.argmax(mission.inputs["dig_valid"] != 0))
    dig_entry = int(np.argmax(status_mode(mission.outputs["status"]) == MODE_DIG))
    assert 0 < first_dig_input < split == dig_entry < mission.steps - 1000, "the vehicles part at DIG entry"
    _same_flight(es_only, simulate_compiled(noisy_design, 160.0, seed=6, faults=faults, stop_when_flipped=False))
    assert "locate" not in es_only.extra and not es_only.inputs["dig_valid"].any()
    # the ES-only controller words differ from the first estimate on, the plant's only after the split
    assert (_words(es_only.outputs[first_dig_input:split]) != _words(mission.outputs[first_dig_input:split])).any()
    np.testing.assert_array_equal(es_only.true_state[:split + 1], mission.true_state[:split + 1])
    assert (es_only.true_state[split + 1:] != mission.true_state[split + 1:]).any()


@pytest.mark.slow
def test_es_only_flight_that_never_parted(noisy_design):
    """A mission that never received an estimate is its own ES-only flight (the dig words
    aside); a mission flown without it has none."""
    require_tool("gcc", "the compiled loop is C")
    from arva_es.host_sim.loops.compiled_loop import es_only_flight, simulate_compiled
    faults = _every_fault()
    mission = simulate_compiled(noisy_design, 8.0, seed=4, faults=faults, locate=True, with_es_only=True)
    assert not mission.inputs["dig_valid"].any() and es_only_flight(mission).extra["split_tick"] == -1
    _same_flight(es_only_flight(mission), simulate_compiled(noisy_design, 8.0, seed=4, faults=faults))
    with pytest.raises(ValueError, match="with_es_only"):
        es_only_flight(simulate_compiled(noisy_design, 8.0, seed=4, faults=faults, locate=True))


@pytest.mark.slow
@pytest.mark.parametrize("run, flips", [(0, "mission"), (5, "es_only")])
def test_one_vehicle_flips_after_the_split(paper_design, monkeypatch, run, flips):
    """After the split each vehicle stops on its own: with a flip limit between the two
    vehicles' largest tilts after it (and above the shared part's), one of them is stopped
    as flipped and the other flies on alone, each with the bits of its plain flight.  Runs 0
    and 5 of the default campaign, where the mission (0) or the ES-only vehicle (5) tilts most
    after DIG entry."""
    require_tool("gcc", "the compiled loop is C")
    from arva_es.host_sim.loops import compiled_loop
    from arva_es.host_sim.campaigns.run import _fly, run_design
    from arva_es.host_sim.campaigns.spec import DEFAULT_SPEC_PATH, parse_spec, sample_run
    from arva_es.host_sim.judging.metrics import tilt_rad
    spec = parse_spec(DEFAULT_SPEC_PATH.read_text())
    scenario = sample_run(spec, paper_design, run)
    d = run_design(paper_design, scenario)
    free = _fly(d, spec, scenario, True, with_es_only=True)
    es_free = compiled_loop.es_only_flight(free)
    k = es_free.extra["split_tick"]
    shared, m_after, e_after = (tilt_rad(free.true_state[:k + 1]).max(), tilt_rad(free.true_state[k + 1:]).max(),
                                tilt_rad(es_free.true_state[k + 1:]).max())
    top, other = (m_after, e_after) if flips == "mission" else (e_after, m_after)
    assert k > 0 and top > max(shared, other), "the scenario no longer separates the vehicles"
    limit = (top + max(shared, other)) / 2
    monkeypatch.setattr(compiled_loop, "MAX_TILT_RAD", limit)
    monkeypatch.setattr(compiled_loop, "FLIP_FREE_RAD", limit / 2)
    mission = _fly(d, spec, scenario, True, with_es_only=True)
    es_only = compiled_loop.es_only_flight(mission)
    flipped, flew_on = (mission, es_only) if flips == "mission" else (es_only, mission)
    assert flipped.aborted == "flipped" and k < flipped.steps < free.steps
    assert flew_on.aborted is None and flew_on.steps == free.steps
    _same_flight(mission, _fly(d, spec, scenario, True))
    _same_flight(es_only, _fly(d, spec, scenario, False))


@pytest.mark.slow
def test_reused_buffers_give_the_flight_of_fresh_arrays(noisy_design):
    """Flights written into the thread's reused buffers (as campaign workers fly) are those
    written into fresh arrays, also after a longer, different flight (with its ES-only flight)
    left its words in the buffers; the next flight overwrites them."""
    require_tool("gcc", "the compiled loop is C")
    from arva_es.host_sim.loops.compiled_loop import es_only_flight, simulate_compiled
    faults = _every_fault()
    first = simulate_compiled(noisy_design, 160.0, seed=6, faults=faults, locate=True, with_es_only=True,
                              reuse_buffers=True)
    kept = first.outputs.copy()
    again = simulate_compiled(noisy_design, 150.0, seed=3, faults=faults, locate=True, with_es_only=True,
                              reuse_buffers=True)
    fresh = simulate_compiled(noisy_design, 150.0, seed=3, faults=faults, locate=True, with_es_only=True)
    _same_flight(again, fresh)
    _same_flight(es_only_flight(again), es_only_flight(fresh))
    assert np.shares_memory(first.outputs, again.outputs) and not np.array_equal(_words(first.outputs[:100]),
                                                                                  _words(kept[:100]))
