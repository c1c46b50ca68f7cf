"""Timing separation: three pulses confirm a track, a track follows its transmitter through
hidden pulses, an unexplained slot drops it, identifiers swap and are never reused."""

import pytest

from arva_es.host_sim.plant.pulse_tracks import NO_TRACK, PulseTracker


def confirmed(tr, times, length=0.1):
    return [tr.clean(t, length) for t in times]


def test_three_pulses_one_period_apart_confirm_a_track_two_do_not():
    tr = PulseTracker()
    assert confirmed(tr, (0.0, 1.0)) == [NO_TRACK, NO_TRACK]
    assert tr.clean(2.006, 0.1) == 0 and tr.tracks[0].period_s == pytest.approx(1.003, abs=1e-12)
    assert tr.clean(3.0, 0.1) == 0 and tr.tracks[0].period_s == pytest.approx(0.9985, abs=1e-12)   # gain 1/2
    assert tr.tracks[0].slot_s == pytest.approx(3.9985, abs=1e-12)


def test_a_confirmation_may_skip_one_hidden_pulse_not_a_clear_slot_nor_two():
    tr = PulseTracker()
    assert tr.clean(0.0, 0.1) == NO_TRACK and tr.overlap(0.99, 1.15) == []     # pulse 1 hidden
    assert confirmed(tr, (2.0, 3.0)) == [NO_TRACK, 0]
    tr = PulseTracker()
    assert confirmed(tr, (0.0, 2.0, 3.0)) == [NO_TRACK, NO_TRACK, NO_TRACK]  # slot 1 clear: not one transmitter
    tr = PulseTracker()
    assert tr.clean(0.0, 0.1) == NO_TRACK and tr.overlap(0.99, 1.15) == [] and tr.overlap(1.99, 2.15) == []
    assert confirmed(tr, (3.0, 4.0)) == [NO_TRACK, NO_TRACK]               # pulses 1 and 2 hidden: too many


def test_a_pulse_of_another_length_or_off_the_slot_is_not_the_track_s():
    tr = PulseTracker()
    confirmed(tr, (0.0, 1.0, 2.0))
    assert tr.clean(3.0, 0.2) == NO_TRACK                      # length differs: the slot passes unexplained
    tr.expire(3.02)
    assert tr.tracks == []
    tr = PulseTracker()
    confirmed(tr, (0.0, 1.0, 2.0))
    assert tr.clean(3.011, 0.1) == 0 and tr.clean(4.03, 0.1) == NO_TRACK


def test_two_transmitters_one_period_apart_pairwise_are_not_crossed():
    """A at 1.0 s period, B at 1.0 s starting 0.3 s later: A0-B1 and B0-A1 are also in the period
    band; only the three-pulse rule keeps them apart."""
    tr = PulseTracker()
    out = {}
    for n in range(6):
        for name, t in (("A", n * 1.0), ("B", 0.3 + n * 1.0)):
            out.setdefault(name, []).append(tr.clean(t, 0.1))
    assert out["A"] == [NO_TRACK, NO_TRACK, 0, 0, 0, 0]
    assert out["B"] == [NO_TRACK, NO_TRACK, 1, 1, 1, 1]


def test_an_unexplained_slot_drops_the_track_and_its_identifier_is_never_reused():
    tr = PulseTracker()
    confirmed(tr, (0.0, 1.0, 2.0))
    tr.expire(3.0 + tr.gate_s * 0.99)
    assert [x.ident for x in tr.tracks] == [0]
    tr.expire(3.0 + tr.gate_s * 1.01)
    assert tr.tracks == []
    assert confirmed(tr, (6.0, 7.0, 8.0)) == [NO_TRACK, NO_TRACK, 1]


def test_a_hidden_pulse_is_not_a_missing_one_up_to_hidden_max():
    tr = PulseTracker(hidden_max_s=8.0)
    confirmed(tr, (0.0, 1.0, 2.0))
    for n in range(3, 12):                       # pulses 3..11 each hidden by an overlap
        assert tr.overlap(n - 0.01, n + 0.15) == ([0] if n - 0.01 - 2.0 <= 8.0 else []), n
        tr.expire(n + 0.5)
        assert [x.ident for x in tr.tracks] == ([0] if n + 0.5 - 2.0 <= 8.0 else []), n
    tr = PulseTracker()
    confirmed(tr, (0.0, 1.0, 2.0))
    assert tr.overlap(3.05, 3.2) == [] and tr.clean(3.3, 0.1) == NO_TRACK and tr.tracks == []  # slot not covered


def test_swap_rotates_identifiers_and_drop_forgets():
    tr = PulseTracker()
    for n in range(3):
        for k, off in enumerate((0.0, 0.3, 0.6)):
            tr.clean(off + n, 0.1 + 0.05 * k)
    assert sorted(x.ident for x in tr.tracks) == [0, 1, 2]
    assert tr.overlap(2.99, 3.05) == [0] and tr.overlap(3.29, 3.7) == [1, 2]
    tr.swap([0, 2, 1])
    assert tr.clean(4.0, 0.1) == 1 and tr.clean(4.3, 0.15) == 2 and tr.clean(4.6, 0.2) == 0
    tr.swap([1])
    tr.drop([2])
    assert tr.clean(5.0, 0.1) == 1 and tr.clean(5.3, 0.15) == NO_TRACK


@pytest.mark.parametrize("kw", [dict(gate_s=0.0), dict(gate_s=0.035), dict(length_tol_s=-1.0), dict(hidden_max_s=0.0),
                                dict(hidden_max_s=float("inf"))])
def test_bad_tracker_parameters_are_refused(kw):
    with pytest.raises(ValueError, match="tracker needs"):
        PulseTracker(**kw)
