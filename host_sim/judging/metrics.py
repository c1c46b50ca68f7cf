"""Figures of merit of a search run, as the paper reports them (loiter centre in the 5x5 / 1x1 m box).

The loiter centre is the moving average of the drone's plane position over one ES period
``2 pi / omega`` (the orbit averages out); a box time is the first time after which the
centre stays inside the square box of that side around p* until the end of the run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from arva_es.codegen.layout import MODE_NAMES, status_mode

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
    near = np.abs(np.asarray(points) - np.asarray(centre)) <= side_m / 2.0
    inside = near[:, 0].copy()                  # np.all(near, axis=1), column by column: 4x faster
    for j in range(1, near.shape[1]):
        inside &= near[:, j]
    if not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    return float(t[0]) if len(outside) == 0 else float(t[outside[-1] + 1])


def max_norm(rows: np.ndarray) -> float:
    """Largest Euclidean norm of the rows: one square root (sqrt is monotone), no (n,) temporary."""
    return float(np.sqrt(np.einsum("ij,ij->i", rows, rows).max()))


def _finite_or_none(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


#: Names of the mission phases (state word ``mode``, status bits 8..9).
PHASE_NAMES = tuple(MODE_NAMES[m].lower() for m in sorted(MODE_NAMES))
#: The hover over the dig point is judged on the last this many seconds of a run.
HOVER_WINDOW_S = 10.0


def mission_phases(result) -> list[dict]:
    """The phase segments of a run: ``[{"phase", "start_s", "end_s"}, ...]`` in time order."""
    modes = status_mode(result.outputs["status"])
    if not len(modes):
        return []
    cuts = np.flatnonzero(np.diff(modes)) + 1
    starts = np.concatenate([[0], cuts])
    ends = np.concatenate([cuts, [len(modes)]])
    return [{"phase": PHASE_NAMES[int(modes[a])], "start_s": float(a * result.dt),
             "end_s": float(b * result.dt)} for a, b in zip(starts, ends)]


def mission_metrics(result, victim_plane_xy=None) -> dict:
    """Mission figures: the phases and their times, and the hover over the dig point.

    ``t_signal_s``: first end of the strip search (the first signal); ``t_dig_entry_s``: first
    tick in DIG; ``dig_hover_error_m``: distance from the vehicle's mean plane position over
    the last :data:`HOVER_WINDOW_S` to the transmitter's projection, if the run ends in DIG.
    ``victim_plane_xy`` is that projection when the flown receiver's victim is not the
    design's (random scenarios); by default the design's.
    """
    if victim_plane_xy is None:
        victim_plane_xy = result.design.geometry.victim_projection_plane
    phases = mission_phases(result)
    time_in = {name: 0.0 for name in PHASE_NAMES}
    for p in phases:
        time_in[p["phase"]] += p["end_s"] - p["start_s"]
    first = {name: next((p["start_s"] for p in phases if p["phase"] == name), None) for name in PHASE_NAMES}
    t_signal = next((p["start_s"] for p in phases if p["phase"] != "strip"), None)
    hover = None
    if phases and phases[-1]["phase"] == "dig":
        n = max(1, int(round(HOVER_WINDOW_S / result.dt)))
        mean = result.pos_plane[-n:, :2].mean(axis=0)
        hover = _finite_or_none(float(np.linalg.norm(mean - np.asarray(victim_plane_xy, dtype=float))))
    return {"phases": phases, "phase_final": phases[-1]["phase"] if phases else None,
            "t_signal_s": t_signal, "t_dig_entry_s": first["dig"],
            "time_in_phase_s": time_in, "dig_hover_error_m": hover}


def es_loiter_centre(result, mission: dict) -> tuple[np.ndarray, np.ndarray]:
    """:func:`loiter_centre` over the ES part of the run: up to the first DIG tick of
    ``mission`` (:func:`mission_metrics` of the run), the whole run if there is none."""
    es_end = result.steps if mission["t_dig_entry_s"] is None else int(round(mission["t_dig_entry_s"] / result.dt))
    return loiter_centre(result.time_s[:es_end], result.pos_plane[:es_end, :2], result.design.es.period_s)


@dataclass(frozen=True)
class CampaignMetric:
    """An ES figure of :func:`es_metrics` that a campaign records per run; ``reported``: the
    campaign report gives its distribution (all runs and successful ones), a row of the
    summary table and a histogram."""

    key: str
    label: str
    unit: str
    reported: bool = False


#: The ES figures a campaign record holds (host_sim/campaigns/run.py) and reports
#: (host_sim/campaigns/report.py), declared once: a new figure is computed in
#: :func:`es_metrics` and named here.
CAMPAIGN_METRICS = (
    CampaignMetric("t_box5_s", "t_box5", "s", reported=True),
    CampaignMetric("t_box1_s", "t_box1", "s", reported=True),
    CampaignMetric("final_centre_error_m", "final error", "m", reported=True),
    CampaignMetric("max_speed_mps", "max speed", "m/s"),
    CampaignMetric("max_tracking_error_m", "max tracking error", "m"),
)


def reported_metrics() -> tuple[CampaignMetric, ...]:
    """The :data:`CAMPAIGN_METRICS` a campaign report shows, in their order."""
    return tuple(m for m in CAMPAIGN_METRICS if m.reported)


def es_metrics(result, mission: dict | None = None) -> dict:
    """The ES figures of :func:`compute_metrics` (box times, final loiter centre, speed,
    tracking) and the mission figures, without the rest: what a campaign judges a run on.

    ``mission``: :func:`mission_metrics` of the run, if already known.
    """
    d = result.design
    geo = d.geometry
    mission = mission_metrics(result) if mission is None else mission
    tc, centre = es_loiter_centre(result, mission)
    p_star = np.asarray(geo.p_star_plane)
    proj = np.asarray(geo.victim_projection_plane)
    final = centre[-1] if len(centre) else np.full(2, np.nan)
    return {
        "t_box5_s": time_inside_box(tc, centre, p_star, 5.0),
        "t_box1_s": time_inside_box(tc, centre, p_star, 1.0),
        "final_centre_plane_m": [_finite_or_none(v) for v in final],
        "final_centre_error_m": _finite_or_none(float(np.linalg.norm(final - p_star))),
        "victim_projection_error_m": _finite_or_none(float(np.linalg.norm(final - proj))),
        "p_star_offset_m": geo.p_star_offset_m,
        "max_speed_mps": max_norm(result.vel_ned),
        "max_tracking_error_m": max_norm(result.pos_ned - result.ref_ned),
        **mission,
    }


def compute_metrics(result) -> dict:
    """The metrics dictionary of a :class:`host_sim.closed_loop.SimResult` (JSON-ready).

    The ES figures (box times, final loiter centre) are taken over the extremum-seeking part
    of the mission, up to the first DIG tick (the whole run if there is none): after it the
    vehicle leaves the loiter around p* for the dig point on purpose.
    """
    d = result.design
    es = es_metrics(result)
    vel = result.vel_ned
    max_acc = max_norm(np.diff(vel, axis=0)) / result.dt if len(vel) > 1 else 0.0
    head = {"mode": result.controller, "seed": result.seed, "duration_s": result.duration_s,
            "config_hash": d.config_hash}
    figures = ("t_box5_s", "t_box1_s", "final_centre_plane_m", "final_centre_error_m", "victim_projection_error_m",
               "p_star_offset_m", "max_speed_mps")
    return {
        **head,
        **{key: es.pop(key) for key in figures},
        "max_accel_mps2": max_acc,
        "max_tracking_error_m": es.pop("max_tracking_error_m"),
        "max_tilt_deg": math.degrees(max_tilt_rad(result.true_state)),
        "steps": result.steps,
        "wall_s": result.wall_s,
        "realtime_factor": result.realtime_factor,
        **es,                                           # the mission figures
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


def tilt_rad(true_state: np.ndarray) -> np.ndarray:
    """Angle between body z and inertial z, ``arccos(cos(roll) cos(pitch))``, per tick."""
    c = np.cos(true_state[:, 6]) * np.cos(true_state[:, 7])
    return np.arccos(np.clip(c, -1.0, 1.0))


def max_tilt_rad(true_state: np.ndarray) -> float:
    """``max(tilt_rad(true_state))`` (NaN for no ticks) with one arccos instead of one per tick.

    arccos is decreasing, so the largest tilt is the arccos of the smallest
    ``cos(roll) cos(pitch)``: the same bits, a fifth of the time over a 600 s run.
    """
    if not len(true_state):
        return math.nan
    c = np.cos(true_state[:, 6]) * np.cos(true_state[:, 7])
    return float(np.arccos(np.clip(c.min(), -1.0, 1.0)))


def vehicle_lost(result) -> tuple[bool, str]:
    """The loss verdict of a run, with its reason (host_sim/plant/faults.py states the criterion).

    Lost when the true tilt exceeds 90 deg, the state is not finite, the run was aborted
    (the plant refused a command), or in a recovery window of ``result.faults`` the
    believed position (true + active position offsets) is more than 2 m from ``ref_ned_m``.

    Returns
    -------
    lost : bool
    reason : str
        ``"ok"`` or what was violated, where and by how much.

    Raises
    ------
    ValueError
        If the run ended (without being aborted) before a recovery window starts: too
        short to judge.
    """
    from arva_es.host_sim.plant.faults import MAX_TILT_RAD, RECOVERY_RADIUS_M, FaultScenario
    st = result.true_state
    if not np.all(np.isfinite(st)):
        k = int(np.nonzero(~np.all(np.isfinite(st), axis=1))[0][0])
        return True, f"state not finite at t = {k * result.dt:.2f} s"
    if len(st) and max_tilt_rad(result.true_state) > MAX_TILT_RAD:
        k = int(np.argmax(tilt_rad(st) > MAX_TILT_RAD))
        return True, f"tilt above 90 deg at t = {k * result.dt:.2f} s"
    if result.aborted is not None:
        return True, f"run aborted at t = {result.duration_s:.2f} s: {result.aborted}"
    scen = result.faults if result.faults is not None else FaultScenario()
    t = result.time_s
    end = result.steps * result.dt
    for start, stop in scen.recovery_windows(end):
        if start > end - result.dt:
            raise ValueError(f"run of {end:.1f} s ends before the recovery window at {start:.1f} s")
        sel = slice(*np.searchsorted(t, (start, stop)))   # t >= start and t < stop: t increases
        believed = result.pos_ned[sel] + scen.position_offsets(t[sel]) \
            if any(f.kind.startswith("position_") for f in scen.faults) else result.pos_ned[sel]
        dist = np.linalg.norm(believed - result.ref_ned[sel], axis=1)
        if len(dist) and dist.max() > RECOVERY_RADIUS_M:
            k = int(np.argmax(dist))
            return True, (f"{dist[k]:.2f} m from the reference at t = {t[sel][k]:.2f} s "
                          f"(recovery window {start:.1f}-{stop:.1f} s, limit {RECOVERY_RADIUS_M:g} m)")
    return False, "ok"
