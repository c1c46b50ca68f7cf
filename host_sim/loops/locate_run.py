"""Localisation on a flown search, as the firmware's caller runs it: every ARVA sample the
controller accepted (status ``ARVA_ACCEPTED``) is pushed into the unit with the measured
position of that tick in the controller's mission frame (less its ``nav_shift_ned_m``: the
samples of either side of an estimator reset agree), the work step runs at ``locate.work_hz``, and the latest published
estimate is copied into the controller's next inputs (``dig_valid``, ``dig_plane_m``,
``dig_radius_m``, ``dig_depth_m``; firmware/CONTROLLER.md, "Mission").  :class:`LocateFeed` is that caller;
the closed loop runs it in the loop, :func:`run_localisation` replays it over a recorded run
(the same calls in the same order, so it gives the in-loop estimates again).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from arva_es.codegen.layout import STATUS_ARVA_ACCEPTED
from arva_es.codegen.locate import ESTIMATE_DTYPE, LM, PUSH_BITS, STEP_BITS

#: A dig point within this distance of the transmitter's projection counts as found (m).
DIG_TOLERANCE_M = 0.5
_PUBLISHED = 1 << STEP_BITS["PUBLISHED"]
_OPENED = 1 << PUSH_BITS["OPENED"]


@dataclass
class LocateTrack:
    """Every estimate the unit published during a run, with the tick it came on."""

    time_s: np.ndarray        # (n,) publication times
    estimates: np.ndarray     # (n,) ESTIMATE_DTYPE
    calls: int                # work-step calls made
    first_sample_s: float | None

    @property
    def final(self):
        return self.estimates[-1] if len(self.estimates) else None


class OneTrack:
    """A tracks implementation (``init``, ``push(pos, h, track, flags)``, ``step()``,
    ``state``) behind the single unit's interface: the receiver's one transmitter is track 0
    (firmware/LOCATE.md, "Tracks"), so slot 0 makes the unit's calls and gives its bits."""

    def __init__(self, tracks):
        self.tracks = tracks

    def init(self) -> None:
        self.tracks.init()

    def push(self, pos_ned, field) -> int:
        return self.tracks.push(pos_ned, field, 0, 0) & ~_OPENED

    def step(self, estimate: np.ndarray) -> int:
        bits = self.tracks.step()
        if bits & _PUBLISHED:
            estimate[...] = self.tracks.state()["est"][0]
        return bits


class LocateFeed:
    """The caller of the localisation unit, one controller tick at a time.

    Parameters
    ----------
    design : design.Design
    unit : optional
        A localisation implementation (``init``, ``push``, ``step``); default the host build's
        tracks with the one transmitter as track 0 (:class:`OneTrack` of
        :class:`host_sim.locate_sil.LocateTracksSIL`), as the compiled loop calls them.
    """

    def __init__(self, design, unit=None):
        if unit is None:
            from arva_es.host_sim.controllers.locate_sil import LocateTracksSIL
            unit = OneTrack(LocateTracksSIL(design))
        self.unit = unit
        self.every = design.rates.llc_hz // design.config.locate.work_hz
        self.dt = design.rates.ts_llc
        self.reset()

    def reset(self) -> None:
        self.unit.init()
        self.estimate = np.zeros((), ESTIMATE_DTYPE)
        self.have = False
        self.times, self.published = [], []
        self.calls = 0
        self.first = None

    def after_tick(self, k: int, inp, out) -> None:
        """Push the sample the controller accepted on tick ``k`` at its position in the mission
        frame (the input's less the output's ``nav_shift_ned_m``, in float32), run the work step
        on its ticks; ``inp`` and ``out`` are the tick's 0-d INPUT_DTYPE and OUTPUT_DTYPE records."""
        if int(out["status"]) & STATUS_ARVA_ACCEPTED:
            pos = (inp["pos_ned_m"].astype(np.float32) - out["nav_shift_ned_m"].astype(np.float32))
            bits = self.unit.push(pos, inp["field_strength"])
            if self.first is None and bits & 1:
                self.first = k * self.dt
        if k % self.every == 0:
            self.calls += 1
            if self.unit.step(self.estimate) & _PUBLISHED:
                self.have = True
                self.times.append(k * self.dt)
                self.published.append(self.estimate.copy())

    def fill(self, inp) -> None:
        """Write the latest published estimate into the next input record (in place)."""
        if self.have:
            inp["dig_valid"] = 1
            inp["dig_plane_m"] = self.estimate["dig_plane_m"]
            inp["dig_radius_m"] = self.estimate["radius_m"]
            inp["dig_depth_m"] = self.estimate["depth_m"]
        else:
            inp["dig_valid"] = 0
            inp["dig_plane_m"] = 0.0
            inp["dig_radius_m"] = 0.0
            inp["dig_depth_m"] = 0.0

    def track(self) -> LocateTrack:
        return LocateTrack(np.asarray(self.times), np.asarray(self.published, dtype=ESTIMATE_DTYPE),
                           self.calls, self.first)


def describe_radius(radius_m: float | None) -> str:
    """The published 95 % radius in words, for reports.

    ``RADIUS_UNKNOWN`` (a degenerate geometry, or a fit the noise model rejects) is a
    sentinel, not a distance: printing it as 1e30 m reads as a number.

    Parameters
    ----------
    radius_m : float or None
        ``final_radius_m`` of the metrics (None: no estimate).

    Returns
    -------
    str
        ``"undefined"``, ``"unknown (no covariance, or the fit contradicts the noise
        model)"`` or the radius in metres with two decimals.
    """
    if radius_m is None:
        return "undefined"
    if not radius_m < 0.5 * LM["RADIUS_UNKNOWN"][0]:
        return "unknown (no covariance, or the fit contradicts the noise model)"
    return f"{radius_m:.2f} m"


def run_localisation(design, inputs: np.ndarray, outputs: np.ndarray, unit=None) -> LocateTrack:
    """Replay the caller over a recorded run.

    Parameters
    ----------
    design : design.Design
    inputs, outputs : ndarray of INPUT_DTYPE / OUTPUT_DTYPE
        The controller inputs and outputs of a closed-loop run, one per tick.
    unit : optional
        A localisation implementation (``init``, ``push``, ``step``); default the host build.
    """
    feed = LocateFeed(design, unit)
    for k in range(len(inputs)):
        feed.after_tick(k, inputs[k], outputs[k])
    return feed.track()


def _finite(x) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def locate_metrics(design, track: LocateTrack, frame_offset=None) -> dict:
    """Dig-point figures of a run (JSON-ready; None where there is no estimate).

    ``dig_point_error_m``: distance on the plane from the last published dig point to the
    transmitter's projection; ``t_dig_s``: first publication time after which every published
    dig point stays within :data:`DIG_TOLERANCE_M` of it (None if the last one is outside);
    ``depth_error_m``: published minus true burial depth; ``final_radius_m``: the last
    estimate's 95 % confidence radius (the DIG threshold is ``mission.dig_radius_m``); ``t_dig_after_first_sample_s``: t_dig_s counted from the first
    accepted sample.

    ``frame_offset``: (n, 2) offset of the estimator's frame from the true one at each
    estimate's publication (judging/outcome.py's ``frame_offset_plane``): the errors are then
    in true coordinates (``dig_plane_m - offset``); ``dig_point_plane_m`` stays as published.
    """
    geo = design.geometry
    truth = np.asarray(geo.victim_projection_plane, dtype=float)
    out = {"dig_point_error_m": None, "t_dig_s": None, "t_dig_after_first_sample_s": None,
           "depth_error_m": None, "final_radius_m": None, "dig_point_plane_m": None,
           "dig_estimates": int(len(track.estimates)), "locate_calls": track.calls,
           "p_star_to_projection_m": geo.p_star_offset_m}
    if not len(track.estimates):
        return out
    dig = track.estimates["dig_plane_m"].astype(float)
    err = np.linalg.norm(dig - (0.0 if frame_offset is None else frame_offset) - truth, axis=1)
    last = track.estimates[-1]
    out["dig_point_error_m"] = _finite(err[-1])
    out["depth_error_m"] = _finite(float(last["depth_m"]) - float(geo.victim_plane[2]))
    out["final_radius_m"] = _finite(float(last["radius_m"]))
    out["dig_point_plane_m"] = [float(v) for v in last["dig_plane_m"]]
    if err[-1] <= DIG_TOLERANCE_M:
        outside = np.nonzero(err > DIG_TOLERANCE_M)[0]
        i = 0 if len(outside) == 0 else int(outside[-1]) + 1
        out["t_dig_s"] = float(track.time_s[i])
        if track.first_sample_s is not None:
            out["t_dig_after_first_sample_s"] = float(track.time_s[i] - track.first_sample_s)
    return out
