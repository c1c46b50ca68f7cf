"""Measured cost of the host simulation (printed, not asserted): ``python -m arva_es.host_sim.studies.benchmark``.

Targets: the compiled 600 s SIL closed loop (campaigns) in <= 0.25 s wall on one core, i.e.
>= 240 runs per core-minute; the Python-driven SIL loop in <= 10 s wall.  The per-run figure
includes what a campaign run pays besides the C loop: drawing the noise and the metrics.
The compiled loop is measured without and with the onboard localisation in the loop (a
campaign's default, ``campaign.localisation``): its price per run is printed.

A campaign run costs more than one flight: with the localisation in the loop a run whose
mission enters DIG before the 1x1 m box is judged on the run flown without it, which the
mission's C call flies alongside (one vehicle up to DIG entry, two through the 2-lane plant
tick after it), and the worker also searches p*, draws the noise, judges the flights and
hashes them.  ``--campaign-runs N`` flies the first N runs of the default campaign
(configs/campaign-default.toml) as ``arva-es campaign`` does and prints how many are judged
on the ES-only flight, the CPU seconds per run in the worker and all included (worker
process, IPC, records), runs per core-minute, and the report's cost.  CPU time, not wall:
the machine may be shared.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import tempfile
import time
from pathlib import Path

from arva_es.design import compute_design, load_config

from arva_es.host_sim.loops.closed_loop import simulate
from arva_es.host_sim.loops.compiled_loop import draw_noise, simulate_compiled
from arva_es.host_sim.plant.faults import FaultScenario
from arva_es.host_sim.judging.metrics import compute_metrics
from arva_es.host_sim.plant.quadrotor import Quadrotor


def plant_cost_us(design, ticks: int = 50_000) -> float:
    """Wall microseconds per plant tick (allocation + RK4 substeps + measurement), hovering."""
    plant = Quadrotor(design)
    plant.reset(design.config.scenario.start_ned_m)
    hover = design.limits.hover_thrust_n
    t0 = time.perf_counter()
    for _ in range(ticks):
        plant.step(hover, (0.0, 0.0, 0.0))
    return (time.perf_counter() - t0) / ticks * 1e6


def _cpu_s(who) -> float:
    r = resource.getrusage(who)
    return r.ru_utime + r.ru_stime


def campaign_cost(config_text: str, runs: int) -> dict:
    """Measured cost of the first ``runs`` runs of the default campaign with this configuration.

    The runs are flown twice: in this process, split into the C calls and the rest, and as
    ``arva-es campaign --jobs 1`` flies them (a forked worker, results over IPC, records
    appended and fsync'ed), whose CPU time is the parent's and the worker's together.  Both
    must give the same records.  Then the report with its figures is written once.
    """
    from arva_es.host_sim.campaigns.report import write_report
    from arva_es.host_sim.campaigns.run import design_of, fly_and_judge
    from arva_es.host_sim.campaigns.runner import fly_campaign
    from arva_es.host_sim.campaigns.spec import DEFAULT_SPEC_PATH, parse_spec, sample_run
    from arva_es.host_sim.loops.compiled_loop import load_module
    from arva_es.pool import executor
    spec_text = DEFAULT_SPEC_PATH.read_text(encoding="utf-8")
    spec = parse_spec(spec_text)
    c0 = time.process_time()
    design = design_of(config_text)
    load_module(design)
    set_up = time.process_time() - c0
    cpu, c_loop, splits, records = [], [], [], {}
    for i in range(runs):
        c0 = time.process_time()
        scenario = sample_run(spec, design, i)
        verdict, mission, es_only = fly_and_judge(design, spec, scenario)
        records[i] = {"run": i, "scenario": scenario.to_json(), **verdict}       # run_record's record
        cpu.append(time.process_time() - c0)
        c_loop.append(mission.extra["loop_cpu_s"])
        if es_only is not None:
            splits.append(es_only.extra["split_tick"] * mission.dt)
    with tempfile.TemporaryDirectory(prefix="arva-es-bench-") as tmp:
        out = Path(tmp)
        self0, kids0 = _cpu_s(resource.RUSAGE_SELF), _cpu_s(resource.RUSAGE_CHILDREN)
        with executor(1, None) as map_unordered:
            flown = fly_campaign(out, config_text, spec_text, runs, map_unordered, quiet=True)
        whole = _cpu_s(resource.RUSAGE_SELF) - self0 + _cpu_s(resource.RUSAGE_CHILDREN) - kids0
        c0 = time.process_time()
        write_report(out, flown, design, config_text, spec_text, wall_s=0.0, jobs=1, scheduler="benchmark")
        report = time.process_time() - c0
    same = json.dumps(flown, sort_keys=True) == json.dumps(records, sort_keys=True)
    return {"runs": runs, "es_only_judged": len(splits), "split_s": statistics.median(splits) if splits else None,
            "set_up_s": set_up, "worker_s": sum(cpu) / runs, "loop_c_s": sum(c_loop) / runs,
            "all_included_s": whole / runs, "report_s": report, "same_records": same}


def print_campaign_cost(config_label: str, cost: dict) -> None:
    n, k = cost["runs"], cost["es_only_judged"]
    rest = cost["worker_s"] - cost["loop_c_s"]
    split = "" if cost["split_s"] is None else f"; they part from the mission at {cost['split_s']:.1f} s (median)"
    print(f"default campaign (configs/campaign-default.toml, localisation in the loop) with {config_label}, "
          f"runs 0-{n - 1}: {k} of {n} runs ({100.0 * k / n:.0f} %) judged on the ES-only flight{split}")
    print(f"  CPU-s per run in the worker: {cost['worker_s']:.3f} (C loop, the mission with the ES-only flight "
          f"alongside: {cost['loop_c_s']:.3f}; the rest {rest:.3f}: p* search, noise draw, judging, digest)")
    per = cost["all_included_s"]
    print(f"  CPU-s per run all included (worker process, IPC, records; --jobs 1): {per:.3f}, "
          f"{60.0 / per:.0f} runs per core-minute; 1000 runs on 2 cores: {1000 * per / 2:.0f} s + the report "
          f"(same records as in-process: {'yes' if cost['same_records'] else 'NO'})")
    print(f"  once per campaign: design and build {cost['set_up_s']:.1f} s CPU, report with its figures "
          f"{cost['report_s']:.1f} s CPU")


def _count(text: str) -> int:
    """A number of runs: an integer >= 0 (0 skips that measurement)."""
    n = int(text)
    if n < 0:
        raise argparse.ArgumentTypeError(f"expected a number of runs >= 0, got {n}")
    return n


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--config", default="paper", help="configuration (a file or a packaged name; default: paper)")
    p.add_argument("--duration", type=float, default=600.0, help="flight length, s")
    p.add_argument("--sil-runs", type=_count, default=3, help="Python-driven SIL flights (0: skip)")
    p.add_argument("--compiled-runs", type=_count, default=10, help="compiled-loop flights of each kind (0: skip)")
    p.add_argument("--campaign-runs", type=_count, default=20,
                   help="runs of the default campaign to measure the per-run cost on (0: skip)")
    a = p.parse_args(argv)
    design = compute_design(load_config(a.config))
    from arva_es.host_sim.controllers.mil import MILController
    from arva_es.host_sim.controllers.sil import SILController
    print(f"plant only: {plant_cost_us(design):.2f} us per 4 ms tick "
          f"({design.config.sim.rk4_substeps} RK4 substeps)")
    n = int(round(a.duration / design.rates.ts_llc))
    per_run = {}
    if a.compiled_runs == 0:
        print("compiled SIL loop: skipped (--compiled-runs 0)")
    else:
        simulate_compiled(design, 1.0)                   # build or load the extension
    for locate in ((False, True) if a.compiled_runs else ()):
        loop, run, cpu, noise, metrics = [], [], [], [], []
        for seed in range(a.compiled_runs):
            t0, c0 = time.perf_counter(), time.process_time()
            res = simulate_compiled(design, a.duration, seed=seed, locate=locate, reuse_buffers=True)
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
              "counts what other processes take; record buffers reused from run to run, as a campaign worker does)")
        w_noise, w_metrics = statistics.median(noise), statistics.median(metrics)
        print(f"  per run: C loop {w_loop:.3f} s, noise draw {w_noise:.3f} s, metrics {w_metrics:.3f} s, "
              f"the rest (buffers, run set-up) {max(0.0, w_run - w_loop - w_noise - w_metrics):.3f} s (wall medians)")
    if per_run:
        print(f"localisation in the loop: +{per_run[True] - per_run[False]:.3f} s wall per run "
              f"(x{per_run[True] / per_run[False]:.2f})")
    if a.sil_runs == 0:
        print("SIL (Python-driven) loop: skipped (--sil-runs 0)")
    else:
        walls = [simulate(design, SILController(design), a.duration).wall_s for _ in range(a.sil_runs)]
        w = statistics.median(walls)
        print(f"SIL {a.duration:.0f} s closed loop: median {w:.2f} s wall of {a.sil_runs} "
              f"(real-time factor {a.duration / w:.0f}; target <= 10 s, RTF >= 60)")
    w = simulate(design, MILController(design), a.duration).wall_s
    print(f"MIL {a.duration:.0f} s closed loop: {w:.2f} s wall (real-time factor {a.duration / w:.0f})")
    if a.campaign_runs > 0:
        from arva_es.design.config import read_config_text
        print_campaign_cost(str(a.config),
                            campaign_cost(read_config_text(a.config)[0], a.campaign_runs))
    print(f"(load average {os.getloadavg()[0]:.1f} at the end, {os.cpu_count()} cores)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
