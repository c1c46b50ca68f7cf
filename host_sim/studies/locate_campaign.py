"""Dig-point accuracy of the whole mission over random scenarios:
``python3 -m arva_es.host_sim.studies.locate_campaign``.

Each run flies the mission (SIL controller and, in the loop, the host build of the
localisation, as the firmware's caller runs it) of one configuration (the paper's, with
realistic estimator noise: 2 cm, 5 cm/s, 0.3 deg, 0.6 deg/s) against a transmitter at a
random depth of 1-15 m below the plane (``--depths``), 15-40 m from the start in a random direction, with a
random axis and an EMI radius drawn up to the authors' 2.397e-7 (plus a random bias up to
5e-8).  The controller never knows the victim, so only the receiver changes between runs and
one build serves them all.  Prints per-run lines and the median / p90 of the dig-point error,
next to the distance of p* (where the ES settles), and the dig-point outcome of each run
(:func:`dig_outcome`), and of the fits themselves (:func:`confident_fit`).
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from arva_es.design import compute_design, parse_config
from arva_es.design.config import PAPER_CONFIG_PATH
from arva_es.design.config_text import with_values
from arva_es.design.geometry import SearchGeometry, argmin_on_plane
from arva_es.errors import InputError
from arva_es.host_sim.judging.outcome import WRONG_M, confident_fit, dig_outcome
from arva_es.pool import cap_jobs, executor

AUTHORS_EMI = 2.397e-7
NOISE = {"noise_position_m": 0.02, "noise_velocity_mps": 0.05,
         "noise_angle_rad": 0.3 * np.pi / 180, "noise_rate_rps": 0.6 * np.pi / 180}


def noisy_design():
    text = with_values(PAPER_CONFIG_PATH.read_text(), NOISE)
    return compute_design(parse_config(text, source="paper.toml+estimator-noise"))


#: Burial depths drawn by default, m: shallow burials to the paper's 15 m.
DEPTHS_M = (1.0, 15.0)


def scenario(design, seed: int, depths_m=DEPTHS_M):
    """The receiver of run ``seed`` (victim, axis, EMI drawn from ``seed``), its victim's
    projection on the plane and its burial depth: ``(sensor, victim_xy, depth_m)``.  The
    depth is the same uniform draw mapped onto ``depths_m``, so a narrower range keeps the
    rest of each scenario."""
    from arva_es.host_sim.plant.receiver import ArvaSensor
    geo = design.geometry
    rng = np.random.default_rng(1000 + seed)
    u = rng.uniform(*DEPTHS_M)
    lo, hi = depths_m
    depth = u if (lo, hi) == DEPTHS_M else lo + (u - DEPTHS_M[0]) / (DEPTHS_M[1] - DEPTHS_M[0]) * (hi - lo)
    ang = rng.uniform(0, 2 * np.pi)
    victim_xy = geo.start_plane[:2] + rng.uniform(15.0, 40.0) * np.array([np.cos(ang), np.sin(ang)])
    victim_ned = geo.plane_to_ned(victim_xy) + geo.plane_rotation[:, 2] * depth
    axis = rng.standard_normal(3)
    axis /= np.linalg.norm(axis)
    bias = rng.standard_normal(3)
    bias *= rng.uniform(0, 5e-8) / np.linalg.norm(bias)
    sensor = ArvaSensor(design, np.random.default_rng(seed), noise_max=rng.uniform(0, AUTHORS_EMI),
                        bias=bias)
    sensor.victim_ned, sensor.moment_dir = victim_ned, axis
    return sensor, victim_xy, depth


def one_run(args) -> dict:
    """Fly run ``seed`` for ``duration`` s (``args = (seed, duration[, depths_m])``)."""
    seed, duration, *rest = args
    from arva_es.host_sim.loops.closed_loop import simulate
    from arva_es.host_sim.loops.locate_run import LocateFeed
    from arva_es.host_sim.judging.metrics import mission_metrics
    from arva_es.host_sim.controllers.sil import SILController
    design = _DESIGN or noisy_design()
    geo = design.geometry
    sensor, victim_xy, depth = scenario(design, seed, *rest)
    axis, victim_ned = sensor.moment_dir, sensor.victim_ned
    run = simulate(design, SILController(design), duration, seed=seed, sensor=sensor,
                   locate=LocateFeed(design))
    track = run.extra["locate"]
    partial = SearchGeometry(geo.plane_rotation, geo.plane_origin, axis, victim_ned,
                             np.r_[victim_xy, depth], geo.start_plane, np.zeros(2))
    p_star = argmin_on_plane(partial, victim_xy)
    out = {"seed": seed, "depth_m": depth, "estimates": int(len(track.estimates)),
           "p_star_offset_m": float(np.linalg.norm(p_star - victim_xy))}
    mm = mission_metrics(run, victim_xy)
    out.update(dig_outcome(run, victim_xy))
    out.update(t_signal_s=mm["t_signal_s"], t_dig_entry_s=mm["t_dig_entry_s"],
               phase_final=mm["phase_final"], dig_hover_error_m=mm["dig_hover_error_m"])
    out.update(confident_fit(track, victim_xy, design.config.mission.dig_radius_m))
    if len(track.estimates):
        e = track.estimates[-1]
        err = np.linalg.norm(track.estimates["dig_plane_m"].astype(float) - victim_xy, axis=1)
        out.update(dig_point_error_m=float(err[-1]), depth_error_m=float(e["depth_m"]) - depth,
                   radius_m=float(e["radius_m"]))
        if err[-1] <= 0.5:
            outside = np.nonzero(err > 0.5)[0]
            out["t_dig_s"] = float(track.time_s[0 if len(outside) == 0 else outside[-1] + 1])
    return out


#: The design of the runs, computed once in the parent; forked workers inherit it.
_DESIGN = None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--duration", type=float, default=300.0)
    ap.add_argument("--jobs", type=int, default=2,
                    help="worker processes, capped at the cores and the runs (default %(default)s)")
    ap.add_argument("--json", metavar="PATH", default=None)
    ap.add_argument("--depths", type=float, nargs=2, default=DEPTHS_M, metavar=("MIN", "MAX"),
                    help="burial depth range, m (default %(default)s; e.g. 1 5 for shallow burials)")
    a = ap.parse_args(argv)
    if not 0.0 < a.depths[0] <= a.depths[1]:
        ap.error("--depths needs 0 < MIN <= MAX")
    if a.runs < 1:
        ap.error("--runs must be >= 1")
    try:
        jobs, note = cap_jobs(a.jobs, a.runs)
    except InputError as exc:
        ap.error(str(exc))
    if note:
        print(note, file=sys.stderr)
    global _DESIGN
    from arva_es.host_sim.controllers.sil import build_library
    _DESIGN = noisy_design()
    build_library(_DESIGN)                         # build once before the workers start
    with executor(jobs, None) as map_unordered:   # the campaign's pool: workers die with this process
        runs = list(map_unordered(one_run, (((s, a.duration, tuple(a.depths)),) for s in range(a.runs))))
    runs.sort(key=lambda r: r["seed"])             # printed in run order, whichever finished first
    for r in runs:
        print(json.dumps(r, sort_keys=True))
    err = np.array([r.get("dig_point_error_m", np.inf) for r in runs])
    ok = np.isfinite(err)
    pst = np.array([r["p_star_offset_m"] for r in runs])
    tdig = np.array([r["t_dig_s"] for r in runs if "t_dig_s" in r])
    cmax = [r["confident_max_error_m"] for r in runs]
    summary = {"runs": len(runs), "duration_s": a.duration, "depths_m": list(a.depths),
               "confident_fit_wrong_runs": sum(c is not None and c > WRONG_M for c in cmax),
               "confident_fit_outside_radius_pct": round(
                   100.0 * sum(r["confident_outside"] for r in runs)
                   / max(1, sum(r["confident_fits"] for r in runs)), 1),
               "with_dig_point_pct": round(100.0 * ok.mean(), 1),
               "dig_point_error_median_m": round(float(np.median(err)), 3),
               "dig_point_error_p90_m": round(float(np.percentile(err, 90)), 3),
               "within_0p5_m_pct": round(100.0 * float(np.mean(err <= 0.5)), 1),
               "t_dig_median_s": round(float(np.median(tdig)), 1) if len(tdig) else None,
               "p_star_offset_median_m": round(float(np.median(pst)), 3),
               "p_star_offset_p90_m": round(float(np.percentile(pst, 90)), 3),
               "dig_outcomes": {k: sum(r["dig_outcome"] == k for r in runs)
                                for k in ("found", "off", "withheld", "confidently_wrong")},
               "ends_in_dig_pct": round(100.0 * float(np.mean([r["phase_final"] == "dig" for r in runs])), 1)}
    entry = np.array([r["t_dig_entry_s"] for r in runs if r["t_dig_entry_s"] is not None])
    if len(entry):
        summary.update(t_dig_entry_median_s=round(float(np.median(entry)), 1),
                       t_dig_entry_p90_s=round(float(np.percentile(entry, 90)), 1))
    print(json.dumps(summary, sort_keys=True))
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"summary": summary, "runs": runs}, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
