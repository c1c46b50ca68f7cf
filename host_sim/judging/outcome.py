"""The outcome of a flown mission, as a rescuer judges it: where the drone held, how far that
is from the transmitter, and how long it took.

One place for the thresholds and the rules.  The firmware publishes and holds its dig point in
its mission frame: the estimator's less the shift it keeps of the estimator's resets and steps
(output ``nav_shift_ned_m``).  A position offset it did not take into the shift (a step it
missed) moves that frame away from the true one, and the vehicle then holds over ``published -
offset`` in true coordinates.  Every verdict is judged in true coordinates
(:func:`frame_offset_plane` gives the offset the simulator knows); the same figures with the
published coordinates read as true ones (``*_estimator_frame_m``) sit beside them, so an error
of the frame shows as the difference of the two.

found
    the vehicle holds in DIG over a dig point within :data:`FOUND_M` of the transmitter's
    projection, by :data:`FIND_DEADLINE_S` after the first signal, and stays so to the end.
confidently wrong
    a dig point held in DIG (any tick) lies farther than :data:`WRONG_M` from the projection.
time to find
    first signal (the first tick out of STRIP) to the first tick of the final stretch in DIG
    within :data:`FOUND_M` at which the vehicle is over the point (status ``DIG_OVER``).
"""

from __future__ import annotations

import math

import numpy as np

from arva_es.codegen.layout import MODE_DIG, MODE_STRIP, STATUS_DIG_OVER, status_mode

#: A held dig point within this distance of the transmitter's projection is found, m
#: (about two probe spacings of a rescuer's spiral).
FOUND_M = 0.5

#: A dig point held in DIG farther than this from the truth is a confident miss, m.
WRONG_M = 1.0

#: Default time from the first signal by which the dig point must be held, s (the
#: campaign spec's ``campaign.find_deadline_s``): half the paper's 10 min run, a third of
#: the ~15 min a rescue team allows to locate a burial.
FIND_DEADLINE_S = 300.0


def frame_offset_plane(faults, geometry, time_s, shift_ned=None) -> np.ndarray:
    """Where the controller's mission frame sits relative to the true one, on the search plane.

    The sum of the position offsets active at each time (every ``position_*`` fault kind:
    steps, resets and glitches all move the position the controller is given) less the shift
    the controller took into its frame at that time, rotated into plane coordinates: a point
    published as ``p`` lies at ``p - offset`` in truth.

    Parameters
    ----------
    faults : FaultScenario or None
    geometry : SearchGeometry
    time_s : (n,) array
    shift_ned : (n, 3) array, optional
        The controller's ``nav_shift_ned_m`` at those times (:func:`run_shift_ned`); zero if
        not given.

    Returns
    -------
    (n, 2) array, m
    """
    t = np.asarray(time_s, dtype=float)
    out = np.zeros((len(t), 3))
    for f in (faults.faults if faults is not None else ()):
        if f.kind.startswith("position_"):
            out[f.active(t)] += f.offset_ned
    if shift_ned is not None:
        out = out - np.asarray(shift_ned, dtype=float).reshape(len(t), 3)
    return (out @ np.asarray(geometry.plane_rotation, dtype=float))[:, :2]


def run_shift_ned(run, time_s) -> np.ndarray:
    """The controller's shift (output ``nav_shift_ned_m``) of a flown run at the ticks of
    ``time_s`` ((n,) -> (n, 3), m)."""
    k = np.clip(np.rint(np.asarray(time_s, dtype=float) / float(run.dt)).astype(np.int64), 0,
                max(len(run.outputs) - 1, 0))
    if not len(run.outputs):
        return np.zeros((len(k), 3))
    return run.outputs["nav_shift_ned_m"][k].astype(float)


def _norm_or_none(x) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def dig_outcome(run, victim_xy, deadline_s: float = FIND_DEADLINE_S) -> dict:
    """The dig-point outcome of a flown mission (``run``: a SimResult), in true coordinates.

    Returns
    -------
    dict
        ``dig_outcome``: ``confidently_wrong`` (a held point beyond :data:`WRONG_M`),
        ``found`` (held within :data:`FOUND_M` to the end, reached by ``deadline_s`` after the
        first signal), ``late`` (held within it to the end, reached later or not yet over it),
        ``off`` (ends in DIG over a point farther than :data:`FOUND_M`) or ``withheld``
        (does not end in DIG).  ``found``: bool.  ``t_signal_s``: first tick out of STRIP.
        ``time_to_find_s``: from it to the held point that stays found (None if none).
        ``max_held_error_m`` / ``held_dig_error_m``: largest and final held-point distance
        from the projection, true coordinates; ``*_estimator_frame_m``: the same with the
        published coordinates; ``frame_offset_m``: the estimator frame's offset at the end.
    """
    dt = float(run.dt)
    status = run.outputs["status"]
    mode = status_mode(status)
    out = {"dig_outcome": "withheld", "found": False, "t_signal_s": None, "time_to_find_s": None,
           "max_held_error_m": None, "max_held_error_estimator_frame_m": None, "held_dig_error_m": None,
           "held_dig_error_estimator_frame_m": None, "frame_offset_m": None}
    searching = np.flatnonzero(mode != MODE_STRIP)
    if len(searching):
        out["t_signal_s"] = float(searching[0] * dt)
    offset = frame_offset_plane(run.faults, run.design.geometry, run.time_s,
                                run.outputs["nav_shift_ned_m"].astype(float))
    if len(offset):
        out["frame_offset_m"] = float(np.linalg.norm(offset[-1]))
    dig = mode == MODE_DIG
    if not dig.any():
        return out
    published = run.outputs["dig_plane_m"].astype(float)
    victim_xy = np.asarray(victim_xy, dtype=float)
    err = np.linalg.norm(published - offset - victim_xy, axis=1)
    raw = np.linalg.norm(published - victim_xy, axis=1)
    out["max_held_error_m"] = _norm_or_none(float(err[dig].max()))
    out["max_held_error_estimator_frame_m"] = _norm_or_none(float(raw[dig].max()))
    if dig[-1]:
        out["held_dig_error_m"] = _norm_or_none(float(err[-1]))
        out["held_dig_error_estimator_frame_m"] = _norm_or_none(float(raw[-1]))
    if not err[dig].max() <= WRONG_M:                     # NaN counts as wrong
        out["dig_outcome"] = "confidently_wrong"
        return out
    if not dig[-1]:
        return out
    if not err[-1] <= FOUND_M:
        out["dig_outcome"] = "off"
        return out
    good = dig & (err <= FOUND_M)
    bad = np.flatnonzero(~good)
    first = 0 if len(bad) == 0 else int(bad[-1]) + 1     # the final stretch held within FOUND_M
    over = np.flatnonzero((status[first:] & STATUS_DIG_OVER) != 0)
    if len(over) and out["t_signal_s"] is not None:
        out["time_to_find_s"] = float((first + over[0]) * dt) - out["t_signal_s"]
    out["found"] = out["time_to_find_s"] is not None and out["time_to_find_s"] <= deadline_s
    out["dig_outcome"] = "found" if out["found"] else "late"
    return out


def confident_fit(track, victim_xy, dig_threshold_m: float, frame_offset=None) -> dict:
    """The published fits confident enough for DIG (95 % radius at most ``dig_threshold_m``,
    the configuration's ``mission.dig_radius_m``): how many, how many of them miss the
    projection by more than their own radius (``confident_outside``, expected ~5 % of them
    if the radius is honest), and the largest miss among them (``confident_max_error_m``;
    above :data:`WRONG_M` the fit itself was confidently wrong, whether or not the
    controller acted on it).

    ``frame_offset``: (n, 2) estimator-frame offset at each estimate's publication
    (:func:`frame_offset_plane`); the misses are then in true coordinates.
    """
    est = track.estimates
    if not len(est):
        return {"confident_fits": 0, "confident_outside": 0, "confident_max_error_m": None}
    dig = est["dig_plane_m"].astype(float)
    if frame_offset is not None:
        dig = dig - frame_offset
    err = np.linalg.norm(dig - victim_xy, axis=1)
    rad = est["radius_m"].astype(float)
    conf = rad <= dig_threshold_m
    return {"confident_fits": int(conf.sum()), "confident_outside": int(np.sum(~(err[conf] <= rad[conf]))),
            "confident_max_error_m": float(err[conf].max()) if conf.any() else None}
