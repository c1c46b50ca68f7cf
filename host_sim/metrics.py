"""Figures of merit of a search run, as the paper reports them (loiter centre in the 5x5 / 1x1 m box).

The loiter centre is the moving average of the drone's plane position over one ES period
``2 pi / omega`` (the orbit averages out); a box time is the first time after which the
centre stays inside the square box of that side around p* until the end of the run.
"""

from __future__ import annotations

import math

import numpy as np

#: Paper's reported results (reference-facts section 1): box side m -> seconds.
PAPER_RESULTS = {"SITL": {5.0: 150.0, 1.0: 300.0}, "HITL": {5.0: 180.0, 1.0: 390.0}}


def loiter_centre(time_s: np.ndarray, xy: np.ndarray, period_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Trailing moving average of ``xy`` over one ``period_s`` window.

    Parameters
    ----------
    time_s : (n,) array
        Uniformly spaced sample times.
    xy : (n, 2) array
        Positions.
    period_s : float
        Window length.

    Returns
    -------
    t_centre : (m,) array
        Time of the last sample of each full window (the centre is known from then on).
    centre : (m, 2) array
    """
    time_s = np.asarray(time_s, dtype=float)
    xy = np.asarray(xy, dtype=float)
    if len(time_s) < 2:
        return np.empty(0), np.empty((0, 2))
    dt = (time_s[-1] - time_s[0]) / (len(time_s) - 1)
    w = max(1, int(round(period_s / dt)))
    if len(xy) < w:
        return np.empty(0), np.empty((0, 2))
    c = np.cumsum(np.vstack([np.zeros((1, 2)), xy]), axis=0)
    centre = (c[w:] - c[:-w]) / w
    return time_s[w - 1:], centre


def time_inside_box(t: np.ndarray, points: np.ndarray, centre, side_m: float) -> float | None:
    """First time after which every point stays in the square of ``side_m`` around ``centre``.

    ``None`` if the last point is outside (never settles); ``t[0]`` if it is inside throughout.
    """
    if len(t) == 0:
        return None
    inside = np.all(np.abs(np.asarray(points) - np.asarray(centre)) <= side_m / 2.0, axis=1)
    if not inside[-1]:
        return None
    outside = np.nonzero(~inside)[0]
    return float(t[0]) if len(outside) == 0 else float(t[outside[-1] + 1])


def _finite_or_none(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def compute_metrics(result) -> dict:
    """The metrics dictionary of a :class:`host_sim.closed_loop.SimResult` (JSON-ready)."""
    d = result.design
    geo = d.geometry
    t = result.time_s
    plane = result.pos_plane[:, :2]
    tc, centre = loiter_centre(t, plane, d.es.period_s)
    p_star = np.asarray(geo.p_star_plane)
    proj = np.asarray(geo.victim_projection_plane)
    vel = result.vel_ned
    speed = np.linalg.norm(vel, axis=1)
    acc = np.linalg.norm(np.diff(vel, axis=0), axis=1) / result.dt if len(vel) > 1 else np.zeros(1)
    track = np.linalg.norm(result.pos_ned - result.ref_ned, axis=1)
    final = centre[-1] if len(centre) else np.full(2, np.nan)
    return {
        "mode": result.controller,
        "seed": result.seed,
        "duration_s": result.duration_s,
        "config_hash": d.config_hash,
        "t_box5_s": time_inside_box(tc, centre, p_star, 5.0),
        "t_box1_s": time_inside_box(tc, centre, p_star, 1.0),
        "final_centre_plane_m": [_finite_or_none(v) for v in final],
        "final_centre_error_m": _finite_or_none(float(np.linalg.norm(final - p_star))),
        "victim_projection_error_m": _finite_or_none(float(np.linalg.norm(final - proj))),
        "p_star_offset_m": geo.p_star_offset_m,
        "max_speed_mps": float(speed.max()),
        "max_accel_mps2": float(acc.max()),
        "max_tracking_error_m": float(track.max()),
        "steps": result.steps,
        "wall_s": result.wall_s,
        "realtime_factor": result.realtime_factor,
    }


def paper_comparison(metrics: dict) -> list[str]:
    """Human-readable lines putting a run next to the paper's reported SITL/HITL results."""
    def fmt(v):
        return "never" if v is None else f"{v:.1f} s"
    rows = [(f"this run ({metrics['mode']})", fmt(metrics["t_box5_s"]), fmt(metrics["t_box1_s"])),
            ("paper SITL", "< " + fmt(PAPER_RESULTS["SITL"][5.0]), "~ " + fmt(PAPER_RESULTS["SITL"][1.0])),
            ("paper HITL", "~ " + fmt(PAPER_RESULTS["HITL"][5.0]), "~ " + fmt(PAPER_RESULTS["HITL"][1.0]))]
    lines = [f"{'loiter centre inside':24s}{'5x5 m box':>12s}{'1x1 m box':>12s}"]
    lines += [f"{a:24s}{b:>12s}{c:>12s}" for a, b, c in rows]
    return lines
