"""A pulse-separating ARVA receiver: one report per pulse, attributed to a transmitter by timing.

Digital transceivers do not sample a field at a fixed rate: they measure each pulse and tell
the transmitters apart by their pulse timing.  This receiver does the same with several
:class:`~arva_es.host_sim.plant.transmitter.Transmitter`, tick by tick of the simulation:

* A transmitter is *heard* on a tick when it is pulsing and its own noise-free ``|h|`` at the
  drone reaches the receiver's threshold (:func:`receiver.detection_field` of
  ``sim.arva_range_m``, as for :class:`~arva_es.host_sim.plant.receiver.ArvaSensor`).
* A *burst* is a maximal run of ticks on which at least one transmitter is heard.  Its
  measurement is ``|mean over its ticks of (sum of the heard fields) + bias + n|`` with one
  noise vector ``n`` drawn uniformly in the ball of ``sim.arva_noise_max`` per burst: the EMI
  of ArvaSensor (quasi-constant bias plus ball noise, overridable the same way, so a campaign's
  ``emi_scale`` scales it the same way).  With one transmitter and the drone at rest, the
  n-th report is ArvaSensor's n-th reading from the same generator (to rounding of the mean).
* A burst made of one pulse is *clean*: its onset and length go to the
  :class:`~arva_es.host_sim.plant.pulse_tracks.PulseTracker`, which names its track (or
  ``NO_TRACK`` until three pulses have confirmed one).
* A burst made of two or more pulses (overlapping or touching) is an *overlap*.

The overlap rule: report, flagged, never attributed
---------------------------------------------------
An overlap is reported with the flag ``OVERLAP``, track ``NO_TRACK`` and the mixed field
(the magnitude of the summed field over the burst, which is the field of none of the
transmitters), rather than dropped.  Dropping it would make a long overlap (two transmitters
with nearly equal periods overlap for tens of seconds) look like silence, and a mission that
resumes its search when the signal is lost would leave a place where two victims lie; the
flagged report says "signals present, none measurable", which is what a handheld's "stop"
says.  It is never a sample of either transmitter: no track is updated by it, and a consumer
that fits per track must skip every OVERLAP report.  The receiver is assumed to recognise
every overlap (by the step in amplitude at the later onset or earlier end, or the beat of the
two carriers); a real receiver can miss a near-coincident pair, and what that does to the
identifiers is what the ``track_swap`` and ``track_loss`` faults (host_sim/plant/faults.py)
model.

A report is made on the first tick after its burst on which nothing is heard; a burst still
running when the simulation stops is not reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arva_es.host_sim.plant.faults import RECEIVER_KINDS, FaultError
from arva_es.host_sim.plant.pulse_tracks import NO_TRACK, PulseTracker
from arva_es.host_sim.plant.receiver import detection_field, uniform_in_ball

#: Flag bits of a report.
OVERLAP = 1


@dataclass(frozen=True)
class PulseReport:
    """What the receiver reports for one burst.

    ``t_s`` is the onset (the burst's first tick), ``length_s`` its length (ticks times dt),
    ``field`` the measured ``|h_m|``, ``track`` the identifier (``NO_TRACK`` when
    unattributed), ``flags`` the bit word (``OVERLAP``).  ``sources`` is simulation truth
    (the indices of the transmitters whose pulses made the burst), for judging only: the
    receiver's outputs never depend on it.
    """

    t_s: float
    length_s: float
    field: float
    track: int
    flags: int
    sources: tuple[int, ...]


class PulseReceiver:
    """The receiver of several transmitters (see the module docstring).

    Parameters
    ----------
    design : design.Design
        The ARVA EMI levels, the receiver's range and the tick ``dt``.
    transmitters : sequence of Transmitter
    rng : numpy.random.Generator
        Source of the per-pulse noise.
    faults : sequence of faults.Fault
        Faults of :data:`faults.RECEIVER_KINDS` (``track_swap``, ``track_loss``).
    noise_max, bias : float, sequence of 3 floats, optional
        Override ``config.sim.arva_noise_max`` / ``arva_bias``, as for ArvaSensor.
    tracker : PulseTracker, optional
        The timing separation (default gate, length tolerance and timeout).
    """

    def __init__(self, design, transmitters, rng: np.random.Generator, faults=(),
                 noise_max: float | None = None, bias=None, tracker: PulseTracker | None = None):
        s = design.config.sim
        self.transmitters = tuple(transmitters)
        if not self.transmitters:
            raise ValueError("the receiver needs at least one transmitter")
        self.dt = float(design.rates.ts_llc)
        self.noise_max = float(s.arva_noise_max if noise_max is None else noise_max)
        self.bias = np.asarray(s.arva_bias if bias is None else bias, dtype=float)
        if self.noise_max < 0 or self.bias.shape != (3,):
            raise ValueError("ARVA noise radius must be >= 0 and the bias a 3-vector")
        self.faults = tuple(faults)
        wrong = sorted({f.kind for f in self.faults if f.kind not in RECEIVER_KINDS})
        if wrong:
            raise FaultError(f"{', '.join(wrong)}: not a fault of the receiver's tracks "
                             f"(receiver kinds: {', '.join(RECEIVER_KINDS)})")
        self.detect_field = detection_field(s.arva_range_m)
        self.rng = rng
        self.tracker = tracker if tracker is not None else PulseTracker()
        self._burst = None

    def tick(self, t: float, pos_ned) -> list[PulseReport]:
        """Advance to the tick at time ``t`` with the drone at ``pos_ned``; the reports it completes."""
        pos = np.asarray(pos_ned, dtype=float)
        heard, total = [], np.zeros(3)
        for i, tx in enumerate(self.transmitters):
            n = tx.pulse_at(t)
            if n is None:
                continue
            h = tx.field(pos)
            if np.linalg.norm(h) >= self.detect_field:
                heard.append((i, n))
                total = total + h
        if heard:
            if self._burst is None:
                self._burst = {"start": t, "ticks": 0, "sum": np.zeros(3), "pulses": set()}
            b = self._burst
            b["ticks"] += 1
            b["sum"] = b["sum"] + total
            b["pulses"].update(heard)
            return []
        if self._burst is None:
            self.tracker.expire(t)
            return []
        b, self._burst = self._burst, None
        return [self._report(b, t)]

    def _report(self, b: dict, t_end: float) -> PulseReport:
        w = self.bias + uniform_in_ball(self.rng, self.noise_max)
        value = float(np.linalg.norm(b["sum"] / b["ticks"] + w))
        length = b["ticks"] * self.dt
        sources = tuple(sorted({i for i, _ in b["pulses"]}))
        if len(b["pulses"]) == 1:
            return PulseReport(b["start"], length, value, self.tracker.clean(b["start"], length), 0, sources)
        hidden = self.tracker.overlap(b["start"], t_end)
        for f in self.faults:
            if f.active(t_end):
                if f.kind == "track_swap":
                    self.tracker.swap(hidden)
                else:
                    self.tracker.drop(hidden)
        return PulseReport(b["start"], length, value, NO_TRACK, OVERLAP, sources)

    def run(self, times, positions) -> list[PulseReport]:
        """Every report over the ticks ``times`` with the drone at ``positions`` (n x 3)."""
        out = []
        for t, p in zip(times, positions):
            out.extend(self.tick(float(t), p))
        return out


__all__ = ["OVERLAP", "PulseReceiver", "PulseReport"]
