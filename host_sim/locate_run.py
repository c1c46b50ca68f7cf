"""Localisation on a flown search: the samples the closed loop delivered, pushed into the
localisation unit as the firmware would (on every ``arva_new`` tick, with the measured
position), and the work step run at ``locate.work_hz``; then the dig-point figures of merit.

The unit does not feed back into the flight (it only publishes an estimate), so running it
on the recorded controller inputs after the flight gives the same calls, in the same order,
as running it in the loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from arva_es.codegen.locate import ESTIMATE_DTYPE, STEP_BITS

#: A dig point within this distance of the transmitter's projection counts as found (m).
DIG_TOLERANCE_M = 0.5
_PUBLISHED = 1 << STEP_BITS["PUBLISHED"]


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


def run_localisation(design, inputs: np.ndarray, unit=None) -> LocateTrack:
    """Push the recorded samples and run the work step at its rate.

    Parameters
    ----------
    design : design.Design
    inputs : ndarray of INPUT_DTYPE
        The controller inputs of a closed-loop run, one per tick.
    unit : optional
        A localisation implementation (``init``, ``push``, ``step``); default the host build
        (:class:`host_sim.locate_sil.LocateSIL`).
    """
    if unit is None:
        from .locate_sil import LocateSIL
        unit = LocateSIL(design)
    unit.init()
    every = design.rates.llc_hz // design.config.locate.work_hz
    dt = design.rates.ts_llc
    est = np.zeros((), ESTIMATE_DTYPE)
    times, published = [], []
    calls = 0
    first = None
    new = np.nonzero(inputs["arva_new"] != 0)[0]
    sample_at = set(new.tolist())
    pos, field = inputs["pos_ned_m"], inputs["field_strength"]
    for k in range(len(inputs)):
        if k in sample_at:
            bits = unit.push(pos[k], field[k])
            if first is None and bits & 1:
                first = k * dt
        if k % every == 0:
            calls += 1
            if unit.step(est) & _PUBLISHED:
                times.append(k * dt)
                published.append(est.copy())
    return LocateTrack(np.asarray(times), np.asarray(published, dtype=ESTIMATE_DTYPE), calls, first)


def _finite(x) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def locate_metrics(design, track: LocateTrack) -> dict:
    """Dig-point figures of a run (JSON-ready; None where there is no estimate).

    ``dig_point_error_m``: distance on the plane from the last published dig point to the
    transmitter's projection; ``t_dig_s``: first publication time after which every published
    dig point stays within :data:`DIG_TOLERANCE_M` of it (None if the last one is outside);
    ``depth_error_m``: published minus true burial depth; ``dig_radius_m``: the last 95 %
    confidence radius; ``t_dig_after_first_sample_s``: t_dig_s counted from the first
    accepted sample.
    """
    geo = design.geometry
    truth = np.asarray(geo.victim_projection_plane, dtype=float)
    out = {"dig_point_error_m": None, "t_dig_s": None, "t_dig_after_first_sample_s": None,
           "depth_error_m": None, "dig_radius_m": None, "dig_point_plane_m": None,
           "dig_estimates": int(len(track.estimates)), "locate_calls": track.calls,
           "p_star_to_projection_m": geo.p_star_offset_m}
    if not len(track.estimates):
        return out
    err = np.linalg.norm(track.estimates["dig_plane_m"].astype(float) - truth, axis=1)
    last = track.estimates[-1]
    out["dig_point_error_m"] = _finite(err[-1])
    out["depth_error_m"] = _finite(float(last["depth_m"]) - float(geo.victim_plane[2]))
    out["dig_radius_m"] = _finite(float(last["radius_m"]))
    out["dig_point_plane_m"] = [float(v) for v in last["dig_plane_m"]]
    if err[-1] <= DIG_TOLERANCE_M:
        outside = np.nonzero(err > DIG_TOLERANCE_M)[0]
        i = 0 if len(outside) == 0 else int(outside[-1]) + 1
        out["t_dig_s"] = float(track.time_s[i])
        if track.first_sample_s is not None:
            out["t_dig_after_first_sample_s"] = float(track.time_s[i] - track.first_sample_s)
    return out
