"""A frozen estimator in every phase of a flight: the worst tilt, speed and flips it causes.

The estimator output freezes (fault ``frozen_measurements``: every navigation word repeats)
for 0.1, 0.5 or 1 s at 1x, 2x or 3x the configured estimator noise, in one of five phases:
**strip** (the victim 200 m off, beyond the receiver's range), **start** (the transient of an
off-nominal start, 2 m and 1 m vertical off at 2 m/s and 0.6 m/s), **seek** (20 s to the DIG
entry, at most 90 s), **hold** (30 s to the DIG entry, at most 80 s, inside a 20 s receiver
silence that began 9 s before) and **dig** (15-40 s into the DIG hover).  The DIG entry is the
seed-1 mission's (200 s, localisation on).  Each cell flies ``--seeds`` flights in the
compiled loop, each with its own onset in the phase's window and its own wind (0-10 m/s, any
heading, +-0.3 m/s vertical), from the onset to 8 s after the freeze; a cell reports the
largest true tilt, the largest speed (per v_max) and the flights that flipped.  The bounds a
flight keeps: tilt <= 45 deg, speed <= 1.25 v_max, no flip.

``python3 -m arva_es.host_sim.studies.freeze_sweep [--config paper] [--seeds 6] [--json]``
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from arva_es.host_sim.plant.faults import Fault, FaultScenario

PHASES = ("strip", "start", "seek", "hold", "dig")
FREEZES_S = (0.1, 0.5, 1.0)
NOISE_SCALES = (1.0, 2.0, 3.0)
#: The bounds of a flight through a freeze.
TILT_MAX_DEG = 45.0
SPEED_MAX_VMAX = 1.25


def dig_entry_s(design) -> float:
    """When the seed-1 mission (200 s, localisation on) enters DIG."""
    from arva_es.codegen.layout import MODE_DIG, status_mode
    from arva_es.host_sim.loops.compiled_loop import simulate_compiled
    run = simulate_compiled(design, 200.0, seed=1, locate=True)
    in_dig = np.flatnonzero(status_mode(run.outputs["status"]) == MODE_DIG)
    if not in_dig.size:
        raise ValueError("the seed-1 mission never enters DIG: no DIG phase to freeze in")
    return float(run.time_s[in_dig[0]])


def flight(design, phase: str, freeze_s: float, noise_scale: float, seed: int, t_dig: float) -> tuple[float, float, bool]:
    """One flight: (largest tilt in deg, largest speed per v_max, flipped) from the onset on."""
    from arva_es.host_sim.judging.metrics import tilt_rad
    from arva_es.host_sim.loops.compiled_loop import simulate_compiled
    if phase not in PHASES:
        raise ValueError(f"unknown phase {phase!r}; one of {PHASES}")
    rng = np.random.default_rng([seed, PHASES.index(phase), int(round(10 * freeze_s)), int(noise_scale)])
    speed, heading = rng.uniform(0.0, 10.0), rng.uniform(-math.pi, math.pi)
    wind = (speed * math.cos(heading), speed * math.sin(heading), rng.uniform(-0.3, 0.3))
    start = np.asarray(design.config.scenario.start_ned_m, dtype=float)
    extra, victim, off, vel = [], None, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    if phase == "strip":
        onset, victim = rng.uniform(5.0, 25.0), start + np.array([0.0, 200.0, 15.0])
    elif phase == "start":
        onset, off, vel = rng.uniform(0.5, 5.0), (2.0, 0.0, 1.0), (2.0, 0.0, 0.6)
    elif phase == "seek":
        onset = rng.uniform(20.0, min(t_dig, 90.0))
    elif phase == "hold":
        onset = rng.uniform(30.0, min(t_dig, 80.0))
        extra = [Fault("arva_silence", onset - 9.0, 20.0)]
    else:
        onset = t_dig + rng.uniform(15.0, 40.0)
    fs = FaultScenario(faults=(*extra, Fault("frozen_measurements", onset, freeze_s)), noise_scale=noise_scale,
                       wind_ned_mps=wind, start_offset_ned_m=off, start_velocity_ned_mps=vel)
    run = simulate_compiled(design, onset + freeze_s + 8.0, seed=seed, faults=fs, locate=True,
                            victim_ned=victim, stop_when_flipped=True)
    after = run.time_s >= onset
    return (math.degrees(float(tilt_rad(run.true_state[after]).max())),
            float(np.linalg.norm(run.vel_ned[after], axis=1).max()) / design.config.vehicle.v_max_mps,
            run.aborted is not None)


def sweep(design, seeds: int = 6, phases=PHASES, freezes=FREEZES_S, noises=NOISE_SCALES) -> dict[tuple, dict]:
    """Per cell ``(phase, freeze_s, noise_scale)``: ``tilt_deg`` and ``speed_vmax`` (the largest
    over its flights) and ``flips``."""
    t_dig = dig_entry_s(design)
    out = {}
    for phase in phases:
        for freeze_s in freezes:
            for noise in noises:
                rows = [flight(design, phase, freeze_s, noise, seed, t_dig) for seed in range(1, seeds + 1)]
                out[(phase, freeze_s, noise)] = {"tilt_deg": max(r[0] for r in rows),
                                                 "speed_vmax": max(r[1] for r in rows),
                                                 "flips": sum(r[2] for r in rows)}
    return out


def over_a_bound(cell: dict) -> bool:
    """The cell broke a bound: a flip, tilt beyond TILT_MAX_DEG or speed beyond SPEED_MAX_VMAX."""
    return cell["flips"] > 0 or cell["tilt_deg"] > TILT_MAX_DEG or cell["speed_vmax"] > SPEED_MAX_VMAX


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="paper", help="configuration name or path (default: the paper's)")
    ap.add_argument("--seeds", type=int, default=6, help="flights per cell")
    ap.add_argument("--json", action="store_true", help="print the cells as one JSON object")
    args = ap.parse_args(argv)
    if args.seeds < 1:
        ap.error("--seeds must be >= 1")
    from arva_es.design import compute_design, load_config
    cells = sweep(compute_design(load_config(args.config)), args.seeds)
    if args.json:
        print(json.dumps({"/".join(map(str, k)): v for k, v in cells.items()}))
        return
    print(f"{args.config}: {args.seeds} flights per cell; tilt max deg, speed max per v_max, flips")
    for (phase, freeze_s, noise), c in cells.items():
        flag = "  OVER" if over_a_bound(c) else ""
        print(f"{phase:5s} {freeze_s:3.1f} s  {noise:g}x noise  {c['tilt_deg']:5.1f}  {c['speed_vmax']:4.2f}  {c['flips']}{flag}")
    print(f"cells over a bound: {sum(over_a_bound(c) for c in cells.values())} of {len(cells)}")


if __name__ == "__main__":
    main()
