"""The pulse-separating receiver: one transmitter as ArvaSensor, overlaps flagged and never
attributed, nearly equal periods, a track swap, a late third transmitter, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from arva_es.host_sim.plant.faults import Fault, FaultError
from arva_es.host_sim.plant.pulse_receiver import OVERLAP, PulseReceiver
from arva_es.host_sim.plant.pulse_tracks import NO_TRACK
from arva_es.host_sim.plant.transmitter import Transmitter

DRONE = np.array([1.0, 5.0, -8.0])


def fly(design, transmitters, duration_s, seed=1, faults=(), where=None):
    """Reports over ``duration_s`` with the drone at DRONE (or at ``where(t)``)."""
    dt = design.rates.ts_llc
    t = np.arange(int(round(duration_s / dt))) * dt
    pos = np.tile(DRONE, (len(t), 1)) if where is None else np.array([where(x) for x in t])
    return PulseReceiver(design, transmitters, np.random.default_rng(seed), faults=faults).run(t, pos)


def idents_by_source(reports):
    """{transmitter index: set of track identifiers its clean, attributed reports carried}."""
    out: dict[int, set[int]] = {}
    for r in reports:
        if not r.flags & OVERLAP and r.track != NO_TRACK:
            out.setdefault(r.sources[0], set()).add(r.track)
    return out


def assert_overlaps_flagged_and_never_merged(reports):
    for r in reports:
        if len(r.sources) > 1:
            assert r.flags & OVERLAP and r.track == NO_TRACK, r
        else:
            assert not r.flags & OVERLAP, r
    ids = idents_by_source(reports)
    every = [i for s in ids.values() for i in s]
    assert len(every) == len(set(every)), f"a track identifier carried two transmitters' pulses: {ids}"


def test_one_transmitter_is_one_track_and_its_samples_are_arva_sensor_s(paper_design):
    """Same field model, same EMI model: with the drone at rest the n-th pulse reading is the
    n-th ArvaSensor reading from the same generator (to rounding of the pulse's mean field),
    one per pulse, at the pulse's onset."""
    from arva_es.host_sim.plant.receiver import ArvaSensor
    geo = paper_design.geometry
    tx = Transmitter(tuple(geo.victim_ned), tuple(geo.moment_dir_ned), period_s=0.93, pulse_s=0.09, phase_s=0.31)
    pos = geo.victim_ned + np.array([12.0, -7.0, -4.0])
    reports = fly(paper_design, [tx], 30.0, seed=5, where=lambda t: pos)
    sensor = ArvaSensor(paper_design, np.random.default_rng(5))
    expected = [sensor.measure(pos) for _ in reports]
    assert len(reports) == 32 and all(r.sources == (0,) and r.flags == 0 for r in reports)
    assert [r.track for r in reports] == [NO_TRACK, NO_TRACK] + [0] * 30
    np.testing.assert_allclose([r.field for r in reports], expected, rtol=1e-12)
    assert np.std(expected) > 0                                   # the noise is really drawn per pulse
    dt = paper_design.rates.ts_llc
    onsets = np.array([tx.onset(n) for n in range(len(reports))])
    assert np.all(np.array([r.t_s for r in reports]) - onsets >= 0)
    assert np.all(np.array([r.t_s for r in reports]) - onsets < dt * (1 + 1e-9))
    assert all(abs(r.length_s - 0.09) <= dt * (1 + 1e-9) for r in reports)


def test_two_victims_two_metres_apart_overlaps_are_flagged_never_a_clean_sample(paper_design):
    a = Transmitter((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), period_s=1.0, pulse_s=0.1, phase_s=0.05)
    b = Transmitter((2.0, 0.0, 0.0), (0.0, 1.0, 0.0), period_s=1.1, pulse_s=0.12, phase_s=0.45)
    reports = fly(paper_design, [a, b], 60.0)
    overlaps = [r for r in reports if r.flags & OVERLAP]
    assert len(overlaps) >= 9
    assert_overlaps_flagged_and_never_merged(reports)
    assert all(len(ids) == 1 for ids in idents_by_source(reports).values())    # short overlaps: both survive
    assert set(idents_by_source(reports)) == {0, 1}


def test_nearly_equal_periods_overlap_for_tens_of_seconds_and_the_tracks_are_lost_not_merged(paper_design):
    """Periods 1.000 s and 1.004 s, 100 ms pulses: B slides through A for 50 s.  The tracks are
    dropped during it (not heard for 15 s), both reopen with new identifiers afterwards."""
    a = Transmitter((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), period_s=1.0, pulse_s=0.1, phase_s=0.02)
    b = Transmitter((2.0, 0.0, 0.0), (0.0, 0.0, 1.0), period_s=1.004, pulse_s=0.1, phase_s=0.88)
    reports = fly(paper_design, [a, b], 85.0)
    assert_overlaps_flagged_and_never_merged(reports)
    overlap_t = [r.t_s for r in reports if r.flags & OVERLAP]
    assert overlap_t[-1] - overlap_t[0] >= 40.0
    assert not any(overlap_t[0] < r.t_s < overlap_t[-1] for r in reports if not r.flags & OVERLAP)
    before = {r.track for r in reports if r.t_s < overlap_t[0] and r.track != NO_TRACK}
    after = {r.sources[0]: r.track for r in reports if r.t_s > overlap_t[-1] + 4.0 and r.track != NO_TRACK}
    assert len(before) == 2 and set(after) == {0, 1}
    assert not before & set(after.values())


def first_overlap_s(design, transmitters) -> float:
    return next(r.t_s for r in fly(design, transmitters, 20.0) if r.flags & OVERLAP)


SWAP_PAIR = (Transmitter((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), period_s=1.0, pulse_s=0.08, phase_s=0.02),
             Transmitter((2.0, 0.0, 0.0), (0.0, 1.0, 0.0), period_s=1.1, pulse_s=0.08, phase_s=0.6))


def test_without_a_fault_the_tracks_survive_a_short_overlap(paper_design):
    reports = fly(paper_design, SWAP_PAIR, 30.0)
    assert sum(bool(r.flags & OVERLAP) for r in reports) >= 2
    assert idents_by_source(reports) == {0: {0}, 1: {1}}


def test_track_swap_after_an_overlap_exchanges_the_identifiers(paper_design):
    t0 = first_overlap_s(paper_design, SWAP_PAIR)
    reports = fly(paper_design, SWAP_PAIR, 30.0, faults=[Fault("track_swap", t0, 0.5)])
    early = idents_by_source([r for r in reports if r.t_s < t0])
    late = idents_by_source([r for r in reports if r.t_s > t0 + 0.5])
    assert early == {0: {0}, 1: {1}} and late == {0: {1}, 1: {0}}
    assert all(len(r.sources) == 1 or (r.flags & OVERLAP and r.track == NO_TRACK) for r in reports)


def test_track_loss_after_an_overlap_reopens_both_with_new_identifiers(paper_design):
    t0 = first_overlap_s(paper_design, SWAP_PAIR)
    reports = fly(paper_design, SWAP_PAIR, 30.0, faults=[Fault("track_loss", t0, 0.5)])
    assert_overlaps_flagged_and_never_merged(reports)
    late = idents_by_source([r for r in reports if r.t_s > t0 + 0.5])
    assert late == {0: {2}, 1: {3}} or late == {0: {3}, 1: {2}}


def test_a_third_transmitter_heard_later_opens_a_new_track(paper_design):
    a = Transmitter((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), period_s=1.0, pulse_s=0.1, phase_s=0.05)
    b = Transmitter((2.0, 0.0, 0.0), (0.0, 1.0, 0.0), period_s=1.1, pulse_s=0.12, phase_s=0.45)
    c = Transmitter((40.0, 30.0, 0.0), (0.0, 0.0, 1.0), period_s=0.9, pulse_s=0.07, phase_s=0.3)
    far, near = np.array([-5.0, -5.0, -8.0]), np.array([15.0, 10.0, -8.0])     # C 57 m, then 33 m away
    reports = fly(paper_design, [a, b, c], 40.0, where=lambda t: far if t < 20.0 else near)
    assert not any(2 in r.sources for r in reports if r.t_s < 20.0)
    assert_overlaps_flagged_and_never_merged(reports)
    ids = idents_by_source(reports)
    assert ids[0] == {0} and ids[1] == {1} and ids[2] == {2}
    assert min(r.t_s for r in reports if r.track == 2) > 20.0


def test_same_seed_same_reports_other_seed_same_timing_other_noise(paper_design):
    a, b = SWAP_PAIR
    one, two, other = (fly(paper_design, [a, b], 20.0, seed=s) for s in (7, 7, 8))
    assert one == two
    strip = [(r.t_s, r.length_s, r.track, r.flags, r.sources) for r in one]
    assert strip == [(r.t_s, r.length_s, r.track, r.flags, r.sources) for r in other]
    assert all(x.field != y.field for x, y in zip(one, other))


def test_closed_loop_faults_are_not_receiver_faults(paper_design):
    a, _ = SWAP_PAIR
    with pytest.raises(FaultError, match="arva_silence: not a fault of the receiver's tracks"):
        PulseReceiver(paper_design, [a], np.random.default_rng(0), faults=[Fault("arva_silence", 1.0, 1.0)])
    with pytest.raises(ValueError, match="at least one transmitter"):
        PulseReceiver(paper_design, [], np.random.default_rng(0))


def test_random_scenes_of_two_to_four_transmitters_never_merge_two_in_one_track(paper_design):
    """Random EN 300 718 timings (periods, 70-150 ms pulses, phases, drifts), 2-4 transmitters
    within a few metres: in every scene every overlap is flagged and no identifier carries two
    transmitters' pulses; over all scenes most clean pulses are attributed (the rest are the
    first pulses of each track, or of one reopened after a long overlap) and most transmitters
    tracked within 30 s."""
    g = np.random.default_rng(2026)
    tracked = heard = attributed = total = 0
    for scene in range(12):
        txs = []
        for _ in range(int(g.integers(2, 5))):
            period = g.uniform(0.7, 1.3)
            pulse = g.uniform(0.07, 0.15)
            txs.append(Transmitter(tuple(g.uniform(-10.0, 10.0, 3) * [1.0, 1.0, 0.0] + [0.0, 0.0, 2.0]),
                                   tuple(g.standard_normal(3)), period_s=period, pulse_s=pulse,
                                   phase_s=g.uniform(0.0, period), drift_s=g.uniform(-2e-5, 2e-5)))
        reports = fly(paper_design, txs, 30.0, seed=scene, where=lambda t: np.array([0.0, 0.0, -8.0]))
        assert_overlaps_flagged_and_never_merged(reports)
        clean = [r for r in reports if not r.flags & OVERLAP]
        attributed, total = attributed + sum(r.track != NO_TRACK for r in clean), total + len(clean)
        tracked, heard = tracked + len(idents_by_source(reports)), heard + len(txs)
    print(f"{attributed} of {total} clean pulses attributed, {tracked} of {heard} transmitters tracked")
    assert attributed >= 0.7 * total and tracked >= 0.9 * heard    # one that keeps overlapping may stay unattributed
