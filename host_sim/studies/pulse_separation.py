"""How well the pulse-separating receiver tells 2-4 transmitters apart, from random timings.

For each scene the drone hovers 8 m above 2-4 transmitters lying within 15 m of the point
below it (every one in range), each with a random EN 300 718 timing: period 0.7-1.3 s, pulse
70-150 ms (from the standard's minimum to twice it), a random phase and a drift of up to
0.02 ms per pulse.  The receiver (host_sim/plant/pulse_receiver.py) runs for the scene's
duration; the study counts, by number of transmitters, how many were tracked at all, the
share of clean pulses attributed to a track, the share of bursts that were overlaps, the
time to a transmitter's first attributed pulse (median and p90 over the tracked ones), how
many identifiers a transmitter needed (a reopened track), and the identifiers that carried
two transmitters' pulses (merges; the receiver's promise is none).  The numbers say how long
a mission for several victims waits for a track and how much of the signal it cannot use.

``python3 -m arva_es.host_sim.studies.pulse_separation [--scenes 50] [--duration 60] [--seed 0]``
"""

from __future__ import annotations

import argparse

import numpy as np

from arva_es.host_sim.plant.pulse_receiver import OVERLAP, PulseReceiver
from arva_es.host_sim.plant.pulse_tracks import NO_TRACK
from arva_es.host_sim.plant.transmitter import Transmitter

DRONE_NED = np.array([0.0, 0.0, -8.0])


def random_scene(rng: np.random.Generator, count: int) -> list[Transmitter]:
    """``count`` transmitters within 15 m of the point below the drone, 0.5-3 m deep, random timing."""
    out = []
    for _ in range(count):
        period = rng.uniform(0.7, 1.3)
        pos = np.r_[rng.uniform(-15.0, 15.0, 2), rng.uniform(0.5, 3.0)]
        out.append(Transmitter(tuple(pos), tuple(rng.standard_normal(3)), period_s=period,
                               pulse_s=rng.uniform(0.07, 0.15), phase_s=rng.uniform(0.0, period),
                               drift_s=rng.uniform(-2e-5, 2e-5)))
    return out


def scene_outcome(design, transmitters, duration_s: float, seed: int) -> dict:
    """One scene's counts (see the module docstring)."""
    dt = design.rates.ts_llc
    t = np.arange(int(round(duration_s / dt))) * dt
    reports = PulseReceiver(design, transmitters, np.random.default_rng(seed)).run(t, np.tile(DRONE_NED, (len(t), 1)))
    clean = [r for r in reports if not r.flags & OVERLAP]
    by_source: dict[int, set[int]] = {}
    first: dict[int, float] = {}
    by_ident: dict[int, set[int]] = {}
    for r in clean:
        if r.track != NO_TRACK:
            by_source.setdefault(r.sources[0], set()).add(r.track)
            by_ident.setdefault(r.track, set()).add(r.sources[0])
            first.setdefault(r.sources[0], r.t_s)
    return {"transmitters": len(transmitters), "tracked": len(by_source), "clean": len(clean),
            "attributed": sum(r.track != NO_TRACK for r in clean), "bursts": len(reports),
            "overlaps": len(reports) - len(clean), "first_s": list(first.values()),
            "identifiers": [len(v) for v in by_source.values()],
            "merges": sum(len(v) > 1 for v in by_ident.values())}


def study(design, scenes: int, duration_s: float, seed: int) -> dict[int, dict]:
    """Every count summed by number of transmitters (2, 3, 4), ``scenes`` scenes each."""
    rng = np.random.default_rng(seed)
    out = {}
    for count in (2, 3, 4):
        rows = [scene_outcome(design, random_scene(rng, count), duration_s, seed=k) for k in range(scenes)]
        total = {key: sum(r[key] for r in rows) for key in ("transmitters", "tracked", "clean", "attributed",
                                                              "bursts", "overlaps", "merges")}
        total["first_s"] = [x for r in rows for x in r["first_s"]]
        total["identifiers"] = [x for r in rows for x in r["identifiers"]]
        out[count] = total
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=50, help="scenes per number of transmitters")
    ap.add_argument("--duration", type=float, default=60.0, help="length of a scene, s")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--config", default="paper", help="configuration name or path (default: the paper's)")
    args = ap.parse_args(argv)
    if args.scenes < 1 or not args.duration > 0:
        ap.error("--scenes must be >= 1 and --duration > 0")
    from arva_es.design import compute_design, load_config
    design = compute_design(load_config(args.config))
    print(f"{args.scenes} scenes of {args.duration:g} s per count, seed {args.seed}")
    print("count  tracked        attributed       overlaps         first attributed (s)  ids/transmitter  merges")
    for count, t in study(design, args.scenes, args.duration, args.seed).items():
        first = np.array(t["first_s"]) if t["first_s"] else np.array([np.nan])
        print(f"{count:5d}  {t['tracked']:3d}/{t['transmitters']:<3d} {100 * t['tracked'] / t['transmitters']:5.1f} %"
              f"  {100 * t['attributed'] / max(t['clean'], 1):5.1f} % of clean"
              f"  {100 * t['overlaps'] / max(t['bursts'], 1):5.1f} % of bursts"
              f"  median {np.median(first):5.2f} p90 {np.percentile(first, 90):5.2f}"
              f"  mean {np.mean(t['identifiers']) if t['identifiers'] else float('nan'):4.2f}"
              f"  max {max(t['identifiers'], default=0)}      {t['merges']}")


if __name__ == "__main__":
    main()
