"""Measured cost of the host simulation (printed, not asserted): ``python -m arva_es.host_sim.benchmark``.

Targets: the compiled 600 s SIL closed loop (campaigns) in <= 0.25 s wall on one core, i.e.
>= 240 runs per core-minute; the Python-driven SIL loop in <= 10 s wall.  The per-run figure
includes what a campaign run pays besides the C loop: drawing the noise and the metrics.
The compiled loop is measured without and with the onboard localisation in the loop (a
campaign's default, ``campaign.localisation``): its price per run is printed.
"""

from __future__ import annotations

import argparse
import statistics
import time

from arva_es.design import compute_design, load_config

from .closed_loop import simulate
from .compiled_loop import draw_noise, simulate_compiled
from .faults import FaultScenario
from .metrics import compute_metrics
from .quadrotor import Quadrotor


def plant_cost_us(design, ticks: int = 50_000) -> float:
    """Wall microseconds per plant tick (allocation + RK4 substeps + measurement), hovering."""
    plant = Quadrotor(design)
    plant.reset(design.config.scenario.start_ned_m)
    hover = design.limits.hover_thrust_n
    t0 = time.perf_counter()
    for _ in range(ticks):
        plant.step(hover, (0.0, 0.0, 0.0))
    return (time.perf_counter() - t0) / ticks * 1e6


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", default=None)
    p.add_argument("--duration", type=float, default=600.0)
    p.add_argument("--sil-runs", type=int, default=3)
    p.add_argument("--compiled-runs", type=int, default=10)
    a = p.parse_args(argv)
    design = compute_design(load_config(a.config))
    from .mil import MILController
    from .sil import SILController
    print(f"plant only: {plant_cost_us(design):.2f} us per 4 ms tick "
          f"({design.config.sim.rk4_substeps} RK4 substeps)")
    simulate_compiled(design, 1.0)                       # build or load the extension
    n = int(round(a.duration / design.rates.ts_llc))
    per_run = {}
    for locate in (False, True):
        loop, run, cpu, noise, metrics = [], [], [], [], []
        for seed in range(a.compiled_runs):
            t0, c0 = time.perf_counter(), time.process_time()
            res = simulate_compiled(design, a.duration, seed=seed, locate=locate)
            t1 = time.perf_counter()
            compute_metrics(res)
            run.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            loop.append(res.wall_s)
            metrics.append(time.perf_counter() - t1)
            t2 = time.perf_counter()
            draw_noise(design, n, seed, FaultScenario())     # the draw simulate_compiled made, again
            noise.append(time.perf_counter() - t2)
        w_loop, w_run, c_run = statistics.median(loop), statistics.median(run), statistics.median(cpu)
        per_run[locate] = w_run
        what = "with the localisation in the loop" if locate else "without the localisation"
        print(f"compiled SIL {a.duration:.0f} s closed loop {what}: median {w_loop:.3f} s wall in C, "
              f"{w_run:.3f} s wall ({c_run:.3f} s CPU) per run with noise draw and metrics, of "
              f"{a.compiled_runs} runs; {60.0 / w_run:.0f} runs per core-minute by wall time, "
              f"{60.0 / c_run:.0f} by CPU time (target <= 0.25 s, >= 240 per core-minute; wall time "
              "counts what other processes take)")
        w_noise, w_metrics = statistics.median(noise), statistics.median(metrics)
        print(f"  per run: C loop {w_loop:.3f} s, noise draw {w_noise:.3f} s, metrics {w_metrics:.3f} s, "
              f"the rest (buffers, run set-up) {max(0.0, w_run - w_loop - w_noise - w_metrics):.3f} s (wall medians)")
    print(f"localisation in the loop: +{per_run[True] - per_run[False]:.3f} s wall per run "
          f"(x{per_run[True] / per_run[False]:.2f})")
    walls = [simulate(design, SILController(design), a.duration).wall_s for _ in range(a.sil_runs)]
    w = statistics.median(walls)
    print(f"SIL {a.duration:.0f} s closed loop: median {w:.2f} s wall of {a.sil_runs} "
          f"(real-time factor {a.duration / w:.0f}; target <= 10 s, RTF >= 60)")
    w = simulate(design, MILController(design), a.duration).wall_s
    print(f"MIL {a.duration:.0f} s closed loop: {w:.2f} s wall (real-time factor {a.duration / w:.0f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
