"""Separating transmitters by pulse timing: bursts in, track identifiers out.

A *track* is one transmitter as the receiver knows it: the onset of its last clean pulse, its
period, its pulse length and its next *slot* (the predicted onset of its next pulse).  The
receiver (:mod:`pulse_receiver`) hands over every burst it hears: clean pulses (one pulse
alone) and overlaps (several at once).  Each clean pulse (onset ``t``, length ``L``) goes
through these rules in order:

1. A track whose slot is within ``gate_s`` of ``t`` and whose length is within
   ``length_tol_s`` of ``L`` takes the pulse (the nearest slot if several).  Its period follows
   the measured interval (a first-order filter, gain 1/2: the transmitters drift).
2. Otherwise the pulse may confirm a new track: two earlier unattributed pulses ``a``, ``b``
   of the same length, ``g`` EN 300 718 periods ``P = (b - a) / g`` apart, that this pulse
   continues (``t`` within the gate of ``b + m P``), with ``g, m <= MISSED_MAX + 1``: up to
   ``MISSED_MAX`` pulses between each two, each skipped slot covered by an overlap (hidden, as
   defined below; a skipped slot left clear means the three are not one transmitter).  Three
   pulses, not two: two pulses in the period band prove nothing when several transmitters
   pulse, since any two of them are likely to be one period apart.  The three leave the
   unattributed list.
3. Otherwise the pulse is unattributed (``NO_TRACK``): it is kept for rule 2 as long as it
   can still be the first of three, then forgotten.

A slot is *explained* by the track's own clean pulse (rule 1) or by an overlap that covers it
(from its start minus the gate to its end: the pulse was hidden, :meth:`PulseTracker.overlap`).
A slot that passes unexplained drops the track at once: a transmitter in range is heard or
hidden at every slot, so a missing pulse means the track was wrong (three pulses of several
transmitters that happened to line up), or the transmitter is out of range, or its drift has
left the gate.  A track not heard for ``hidden_max_s`` is dropped even if every slot was
hidden (default 15 s, the longest "stop" of the best handhelds during overlaps: beyond it a
coasted prediction is not trusted).  Identifiers count up from 0 and are never reused, so a
lost-then-reopened transmitter gets a new one.  Two clean pulses of different transmitters
start at least one pulse length (>= 70 ms) apart, so a gate below 35 ms lets no slot take
two of them.
"""

from __future__ import annotations

from dataclasses import dataclass

from arva_es.host_sim.plant.transmitter import PERIOD_MAX_S, PERIOD_MIN_S

#: The track identifier of a pulse attributed to no track.
NO_TRACK = -1
#: Pulses a confirmation may miss between each two of its three (hidden by overlaps, say).
MISSED_MAX = 1


@dataclass
class Track:
    """A track: identifier, last clean onset, period, pulse length and next slot (s)."""

    ident: int
    last_s: float
    period_s: float
    length_s: float
    slot_s: float


class PulseTracker:
    """Attributes clean pulses to tracks by their timing (see the module docstring).

    Parameters
    ----------
    gate_s : float
        How far an onset may lie from a slot, s (0 < gate < 35 ms; the default is three ticks
        of a 250 Hz simulation, the onset's resolution).
    length_tol_s : float
        How far a pulse length may lie from its track's, s.
    hidden_max_s : float
        A track not heard for this long is dropped even if every slot was hidden, s.
    """

    def __init__(self, gate_s: float = 0.012, length_tol_s: float = 0.02, hidden_max_s: float = 15.0):
        if not (0.0 < gate_s < 0.035 and length_tol_s >= 0.0 and 0.0 < hidden_max_s < float("inf")):
            raise ValueError(f"tracker needs 0 < gate_s < 0.035, length_tol_s >= 0, 0 < hidden_max_s (finite); "
                             f"got {gate_s}, {length_tol_s}, {hidden_max_s}")
        self.gate_s, self.length_tol_s, self.hidden_max_s = float(gate_s), float(length_tol_s), float(hidden_max_s)
        self.tracks: list[Track] = []
        self.unattributed: list[tuple[float, float]] = []
        self.overlaps: list[tuple[float, float]] = []
        self.next_ident = 0

    def clean(self, t: float, length: float) -> int:
        """Attribute the clean pulse starting at ``t`` of ``length``; its track identifier or NO_TRACK."""
        self.expire(t)
        near = [(abs(t - tr.slot_s), tr) for tr in self.tracks
                if abs(t - tr.slot_s) <= self.gate_s and abs(length - tr.length_s) <= self.length_tol_s]
        if near:
            tr = min(near, key=lambda e: e[0])[1]
            m = max(1, round((t - tr.last_s) / tr.period_s))
            tr.period_s += 0.5 * ((t - tr.last_s) / m - tr.period_s)
            tr.last_s = t
            tr.slot_s = t + tr.period_s
            return tr.ident
        best = None
        for i, (ta, la) in enumerate(self.unattributed):
            for j, (tb, lb) in enumerate(self.unattributed):
                if not (tb > ta and abs(la - lb) <= self.length_tol_s and abs(length - lb) <= self.length_tol_s):
                    continue
                for gap in range(1, MISSED_MAX + 2):
                    period = (tb - ta) / gap
                    if not (PERIOD_MIN_S - self.gate_s <= period <= PERIOD_MAX_S + self.gate_s):
                        continue
                    m = round((t - tb) / period)
                    err = abs(t - (tb + m * period))
                    skipped = [ta + k * period for k in range(1, gap)] + [tb + k * period for k in range(1, m)]
                    if (1 <= m <= MISSED_MAX + 1 and err <= self.gate_s and (best is None or err < best[0])
                            and all(self._hidden(x) for x in skipped)):
                        best = (err, i, j, (t - ta) / (gap + m))
        if best is not None:
            _, i, j, period = best
            self.unattributed = [p for k, p in enumerate(self.unattributed) if k not in (i, j)]
            tr = Track(self.next_ident, t, period, length, t + period)
            self.next_ident += 1
            self.tracks.append(tr)
            return tr.ident
        self.unattributed.append((t, length))
        return NO_TRACK

    def overlap(self, start_s: float, end_s: float) -> list[int]:
        """An overlap from ``start_s`` to ``end_s``: the tracks whose slot it covers (from
        ``start - gate`` to ``end``) move their slot on by a period (the pulse was hidden).
        Their identifiers, ascending."""
        self.expire(start_s)
        self.overlaps.append((start_s, end_s))
        hid = []
        for tr in self.tracks:
            if start_s - self.gate_s <= tr.slot_s <= end_s:
                hid.append(tr.ident)
                while tr.slot_s <= end_s:
                    tr.slot_s += tr.period_s
        return sorted(hid)

    def expire(self, t: float) -> None:
        """Everything heard before ``t`` has been handed over: drop the tracks whose slot passed
        unexplained or not heard for ``hidden_max_s``, forget the pulses too old for rule 2."""
        self.tracks = [tr for tr in self.tracks
                       if t <= tr.slot_s + self.gate_s and t - tr.last_s <= self.hidden_max_s]
        horizon = 2.0 * (MISSED_MAX + 1) * (PERIOD_MAX_S + self.gate_s)
        self.unattributed = [p for p in self.unattributed if t - p[0] <= horizon]
        self.overlaps = [o for o in self.overlaps if t - o[1] <= horizon]

    def _hidden(self, slot: float) -> bool:
        return any(start - self.gate_s <= slot <= end for start, end in self.overlaps)

    def swap(self, idents) -> None:
        """Rotate the identifiers of the tracks ``idents`` (ascending) by one: the ``track_swap`` fault."""
        idents = sorted(idents)
        if len(idents) < 2:
            return
        rotated = dict(zip(idents, idents[1:] + idents[:1]))
        for tr in self.tracks:
            if tr.ident in rotated:
                tr.ident = rotated[tr.ident]

    def drop(self, idents) -> None:
        """Forget the tracks ``idents``: the ``track_loss`` fault."""
        gone = set(idents)
        self.tracks = [tr for tr in self.tracks if tr.ident not in gone]


__all__ = ["MISSED_MAX", "NO_TRACK", "PulseTracker", "Track"]
