"""The localisation's tracks (several transmitters): one track is the single-transmitter unit
bit for bit; two victims 2 m apart with overlapping pulses, nearly equal periods (the tracks
lost and reopened: merged, never reported twice) and a track swap after an overlap (the
identifiers follow their dipoles); numpy reference = host build = Cortex-M4F build."""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest

from arva_es.codegen import toolchain
from arva_es.codegen.locate import ESTIMATE_DTYPE, NO_TRACK, PUSH_BITS, STEP_BITS
from arva_es.design import ConfigError, compute_design, parse_config
from arva_es.design.config_text import with_values
from arva_es.host_sim.controllers.locate_ref import LocateReference
from arva_es.host_sim.controllers.locate_tracks_ref import LocateTracksReference
from arva_es.host_sim.plant.faults import Fault
from arva_es.host_sim.plant.pulse_receiver import OVERLAP
from tests.conftest import require_tool
from tests.host_sim.locate_helpers import samples, search_path
from tests.host_sim.tracks_helpers import STEP, buried, call_sequence, replay

PUSH = {k: 1 << b for k, b in PUSH_BITS.items()}
STEPB = {k: 1 << b for k, b in STEP_BITS.items()}


def _config_text(**values) -> str:
    text = (resources.files("arva_es.configs") / "paper.toml").read_text(encoding="utf-8")
    return with_values(text, {f"locate.{k}": v for k, v in values.items()})


@pytest.fixture(scope="module")
def four_design():
    """paper.toml with four tracks."""
    return compute_design(parse_config(_config_text(max_transmitters=4)))


@pytest.fixture(scope="module")
def four_sil(four_design):
    from arva_es.host_sim.controllers.locate_sil import LocateTracksSIL
    return LocateTracksSIL(four_design)


def _pair(design, timing_a, timing_b, spacing_m=2.0, depth_m=5.0):
    c = design.geometry.victim_plane[:2]
    tx = [buried(design, c, depth_m, (1.0, 0.0, 0.0), **timing_a),
          buried(design, c + [spacing_m, 0.0], depth_m, (0.0, 1.0, 0.0), **timing_b)]
    return tx, np.array([c, c + [spacing_m, 0.0]]), c + [spacing_m / 2.0, 0.0]


OVERLAPPING = ({"period_s": 1.0, "pulse_s": 0.1, "phase_s": 0.05},
               {"period_s": 1.1, "pulse_s": 0.12, "phase_s": 0.45})
#: 1.000 s and 1.004 s: B reaches A after 75 s and slides through it for 50 s.
NEARLY_EQUAL = ({"period_s": 1.0, "pulse_s": 0.1, "phase_s": 0.02},
                {"period_s": 1.004, "pulse_s": 0.1, "phase_s": 0.62})
#: Overlaps every 11 s; the one at 71.0 s (both fits confident by then) swaps the identifiers.
SWAPPING = ({"period_s": 1.0, "pulse_s": 0.08, "phase_s": 0.02},
            {"period_s": 1.1, "pulse_s": 0.08, "phase_s": 0.6})
SWAP_FAULT = Fault("track_swap", 70.9, 0.5)

#: timing, duration, faults, second look: with orbits of one radius only, a reopened track's
#: fit can settle on a wrong minimum with a small radius (not the same transmitter by the
#: merge rule); the nearly-equal scene flies out and back once after the overlap, as a search
#: that lost the signal would.
SCENES = {"overlapping": (OVERLAPPING, 150.0, (), None), "nearly_equal": (NEARLY_EQUAL, 300.0, (), 170.0),
          "swap": (SWAPPING, 160.0, (SWAP_FAULT,), None)}


def _scene(design, name):
    timing, duration, faults, leave_s = SCENES[name]
    tx, victims, centre = _pair(design, *timing)
    return call_sequence(design, tx, duration, centre, faults=faults, leave_s=leave_s), victims


def _estimates(state):
    """{slot: (dig point, depth, radius)} of the slots holding an estimate."""
    return {i: (state["est"][i]["dig_plane_m"].astype(float), float(state["est"][i]["depth_m"]),
                float(state["est"][i]["radius_m"]))
            for i in range(len(state["used"])) if state["used"][i] and state["have_est"][i]}


def _assert_each_victim_once(state, victims, within_m=0.1):
    est = _estimates(state)
    assert len(est) == len(victims), est
    near = sorted(int(np.argmin(np.linalg.norm(victims - dig, axis=1))) for dig, _, _ in est.values())
    assert near == list(range(len(victims))), est               # no transmitter reported twice
    for dig, depth, radius in est.values():
        assert np.min(np.linalg.norm(victims - dig, axis=1)) <= within_m, est
        assert abs(depth - 5.0) <= 0.1 and radius <= 0.2, est


def test_one_track_is_the_single_unit_bit_for_bit(paper_design):
    """With one transmitter the tracks (max_transmitters = 1, paper.toml) make the unit's calls
    on slot 0: every return value (but OPENED on the first sample), the fit state and every
    estimate equal to arva_es_locate_push / _step's."""
    from arva_es.host_sim.controllers.locate_sil import LocateSIL, LocateTracksSIL
    geo = paper_design.geometry
    path = search_path(geo.victim_plane[:2], geo.start_plane[:2], 30, 50)
    hover = geo.victim_plane[:2] + 0.02 * np.random.default_rng(3).standard_normal((30, 2))
    pos, field = samples(paper_design, geo.victim_plane, geo.moment_dir_ned, np.vstack([path, hover]), seed=3)
    field[[5, 41]] = [np.nan, np.inf]
    single, tracks = LocateSIL(paper_design), LocateTracksSIL(paper_design)
    est = np.zeros((), ESTIMATE_DTYPE)
    published = 0
    for i, (p, h) in enumerate(zip(pos, field)):
        b1, b2 = single.push(p, h), tracks.push(p, h, 0, 0)
        assert b2 == (b1 | (PUSH["OPENED"] if i == 0 else 0)), (i, b1, b2)
        for j in range(25):
            b1, b2 = single.step(est), tracks.step()
            assert b1 == b2, (i, j)
            t = tracks.state()
            assert single.state().tobytes() == t["fit"][0].tobytes(), (i, j)
            if b1 & STEPB["PUBLISHED"]:
                published += 1
                assert est.tobytes() == t["est"][0].tobytes()
    assert published >= 4


def test_max_transmitters_is_checked():
    with pytest.raises(ConfigError, match="max_transmitters"):
        parse_config(_config_text(max_transmitters=0))
    with pytest.raises(ConfigError, match="max_transmitters"):
        parse_config(_config_text(max_transmitters=9))


def test_overlaps_and_unattributed_samples_never_enter_a_fit(four_design, four_sil):
    calls, _ = _scene(four_design, "overlapping")
    before = None
    for c in calls[:1500]:
        if c is STEP:
            four_sil.step()
            continue
        if c.flags & OVERLAP or c.track == NO_TRACK:
            before = four_sil.state().tobytes()
        bits = four_sil.push(c.pos_ned, c.field, c.track, c.flags)
        if c.flags & OVERLAP:
            assert bits == PUSH["REJECTED_OVERLAP"] and four_sil.state().tobytes() == before
        elif c.track == NO_TRACK:
            assert bits == PUSH["REJECTED_TRACK"] and four_sil.state().tobytes() == before


def test_two_victims_two_metres_apart_with_overlapping_pulses(four_design, four_sil):
    calls, victims = _scene(four_design, "overlapping")
    assert sum(1 for c in calls if c is not STEP and c.flags & OVERLAP) >= 20
    replay(four_sil, calls)
    state = four_sil.state()
    _assert_each_victim_once(state, victims)
    assert state["merges"] == 0


def test_nearly_equal_periods_reopened_tracks_are_merged_not_reported_twice(four_design, four_sil):
    """Both tracks are lost in the 50 s overlap and reopen under new identifiers; each new fit
    lands on its transmitter's confident fit and is merged into it."""
    calls, victims = _scene(four_design, "nearly_equal")
    idents = {c.track for c in calls if c is not STEP and c.track != NO_TRACK}
    assert idents == {0, 1, 2, 3}
    bits = replay(four_sil, calls)
    state = four_sil.state()
    assert sum(1 for b in bits if b & STEPB["MERGED"]) == 2 and state["merges"] == 2
    _assert_each_victim_once(state, victims)
    assert sorted(state["ident"][state["used"] != 0]) == [2, 3]     # the live identifiers


def test_a_track_swap_after_an_overlap_moves_the_identifiers_with_their_dipoles(four_design, four_sil):
    calls, victims = _scene(four_design, "swap")
    bits = replay(four_sil, calls)
    state = four_sil.state()
    _assert_each_victim_once(state, victims)
    assert state["merges"] == 0
    swap_at = next(i for i, c in enumerate(calls) if c is not STEP and c.pos_ned is not None
                   and i > 0 and bits[i] & PUSH["REBOUND"])
    assert all(not b & PUSH["REBOUND"] for c, b in zip(calls[:swap_at], bits[:swap_at]) if c is not STEP)
    # after the swap each slot listens to the identifier its transmitter now has
    late = {c.sources[0]: c.track for c in calls[-3000:] if c is not STEP and c.track != NO_TRACK}
    assert late == {0: 1, 1: 0}
    for src, ident in late.items():
        slot = int(np.flatnonzero((state["ident"] == ident) & (state["used"] != 0))[0])
        dig = state["est"][slot]["dig_plane_m"]
        assert np.linalg.norm(victims[src] - dig) <= 0.1
    # no sample of the other dipole entered a fit: each fit stays consistent
    assert all(state["est"][i]["variance_factor"] < 3.0 for i in _estimates(state))


def _bit_exact(units, calls, every=1):
    for u in units:
        u.init()
    n = 0
    for i, c in enumerate(calls):
        bits = [u.step() if c is STEP else u.push(c.pos_ned, c.field, c.track, c.flags) for u in units]
        assert len(set(bits)) == 1, (i, bits)
        if i % every == 0 or (c is STEP and bits[0] & (STEPB["PUBLISHED"] | STEPB["MERGED"])):
            states = [u.state().tobytes() for u in units]
            assert all(s == states[0] for s in states), i
            n += 1
    assert len({u.state().tobytes() for u in units}) == 1
    return n


@pytest.mark.slow
@pytest.mark.parametrize("scene", sorted(SCENES))
def test_reference_equals_host_build(four_design, four_sil, scene):
    calls, _ = _scene(four_design, scene)
    _bit_exact([LocateTracksReference(four_design), four_sil], calls, every=7)


@pytest.mark.slow
@pytest.mark.arm
def test_reference_host_and_cortex_m4f_bit_exact_on_a_swap(four_design, four_sil):
    require_tool(toolchain.ARM_CC)
    from arva_es.firmware.locate_pil import LocateTracksPIL
    calls, _ = _scene(four_design, "swap")
    _bit_exact([LocateTracksReference(four_design), four_sil, LocateTracksPIL(four_design)], calls, every=13)


def test_reference_equals_host_build_on_one_track(paper_design):
    """The reference's slot 0 is LocateReference on a view of the tracks record."""
    from arva_es.host_sim.controllers.locate_sil import LocateTracksSIL
    geo = paper_design.geometry
    pos, field = samples(paper_design, geo.victim_plane, geo.moment_dir_ned,
                         search_path(geo.victim_plane[:2], geo.start_plane[:2], 15, 15), seed=4)
    ref, sil, single = LocateTracksReference(paper_design), LocateTracksSIL(paper_design), LocateReference(paper_design)
    est = np.zeros((), ESTIMATE_DTYPE)
    for p, h in zip(pos, field):
        assert ref.push(p, h, 7, 0) == sil.push(p, h, 7, 0)
        single.push(p, h)
        for _ in range(10):
            assert ref.step() == sil.step() == single.step(est)
    assert ref.state().tobytes() == sil.state().tobytes()
    assert ref.state()["fit"][0].tobytes() == single.state().tobytes()


def _invariants(state, n):
    used = state["used"] != 0
    live = state["ident"][used & (state["ident"] != NO_TRACK)]
    assert len(set(live.tolist())) == len(live), state["ident"]       # one slot per identifier
    assert np.all(state["ident"][~used] == NO_TRACK) and np.all(state["have_est"][~used] == 0)
    assert -1 <= state["current"] < n and (state["current"] < 0 or used[state["current"]])
    assert 0 <= state["next"] < n and np.all(state["strikes"] < 3)


def test_hostile_reports_are_defined_and_the_reference_agrees(four_design, four_sil):
    """More identifiers than slots, identifiers at the int32 limits, random flag words, NaN,
    infinite, subnormal and out-of-range fields and positions mixed into a real scene: the
    reference and the host build agree on every return value and state word, and the slots
    stay consistent (one slot per identifier, a free slot holds nothing)."""
    calls, _ = _scene(four_design, "swap")
    rng = np.random.default_rng(11)
    hostile = []
    for c in calls[:4000]:
        hostile.append(c)
        if c is not STEP and rng.random() < 0.5:
            pos = c.pos_ned.copy()
            kind = rng.integers(6)
            field, track, flags = c.field, int(rng.integers(0, 9)), int(rng.integers(0, 2 ** 32, dtype=np.uint64)) & ~1
            if kind == 1:
                field = float(rng.choice([np.nan, np.inf, -np.inf, 1e-45, 1e30, -1.0]))
            elif kind == 2:
                pos[int(rng.integers(3))] = np.float32(rng.choice([np.nan, np.inf, 1e9]))
            elif kind == 3:
                track = int(rng.choice([2 ** 31 - 1, -2 ** 31, -2]))
            elif kind == 4:
                flags |= 1
            hostile.append(type(c)(pos, field, track, flags, c.sources))
    ref = LocateTracksReference(four_design)
    for u in (ref, four_sil):
        u.init()
    n = four_design.config.locate.max_transmitters
    opened = 0
    for i, c in enumerate(hostile):
        if c is STEP:
            bits = [ref.step(), four_sil.step()]
        else:
            bits = [ref.push(c.pos_ned, c.field, c.track, c.flags),
                    four_sil.push(c.pos_ned, c.field, c.track, c.flags)]
            opened += bool(bits[0] & PUSH["OPENED"])
        assert bits[0] == bits[1], (i, bits)
        if i % 50 == 0 or c is not STEP:
            s = ref.state()
            assert s.tobytes() == four_sil.state().tobytes(), i
            _invariants(s, n)
    assert opened > 2 * n                # nine identifiers recycled the four slots


def test_one_slot_a_new_identifier_goes_to_the_fit_that_explains_it_else_is_refused(paper_design):
    """max_transmitters = 1: after a confident fit, a new identifier (the receiver lost and
    reopened the track) whose sample the fit explains takes the slot over (REBOUND); a sample
    of another dipole under a new identifier finds no slot (REJECTED_FULL, nothing changes)."""
    from arva_es.host_sim.controllers.locate_sil import LocateTracksSIL
    geo = paper_design.geometry
    victim = np.array([*geo.victim_plane[:2], 5.0])
    path = search_path(victim[:2], geo.start_plane[:2], 30, 60)
    pos, field = samples(paper_design, victim, geo.moment_dir_ned, path, seed=2)
    u = LocateTracksSIL(paper_design)
    for p, h in zip(pos, field):
        u.push(p, h, 5, 0)
        for _ in range(25):
            u.step()
    s = u.state()
    assert s["have_est"][0] and s["est"][0]["radius_m"] <= paper_design.config.locate.merge_radius_m
    other_pos, other_field = samples(paper_design, victim + [3.0, 0.0, 0.0], (0.0, 0.0, 1.0), path[-3:], seed=4)
    before = u.state().tobytes()
    assert u.push(other_pos[0], other_field[0], 6, 0) == PUSH["REJECTED_FULL"]
    assert u.state().tobytes() == before
    same_pos, same_field = samples(paper_design, victim, geo.moment_dir_ned, path[-3:], seed=5)
    assert u.push(same_pos[0], same_field[0], 7, 0) & (PUSH["ACCEPTED"] | PUSH["REBOUND"]) == PUSH["REBOUND"] | PUSH["ACCEPTED"]
    assert u.state()["ident"][0] == 7
