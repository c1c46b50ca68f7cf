"""The ``arva-es`` command: one entry point, one subcommand per stage of the pipeline.

Exit codes: 0 success, 1 a check or comparison failed, 2 bad input (configuration,
arguments, output folder, a missing tool).  The layers raise the typed errors of
:mod:`arva_es.errors`; :func:`main` is the one place that turns them into a message and an
exit code, and :func:`validate` the one place that checks ``--duration``, ``--seed`` and
``--out`` before any work is done.  Data flows one way (config -> design -> codegen ->
firmware -> host_sim); each handler imports the stages it runs.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from arva_es.errors import ArvaEsError, InputError, require_passing
from arva_es.files import check_output_dir

#: Longest scenario a command flies, s: two hours, far beyond a multicopter's endurance
#: (the simulator keeps every tick in memory).
MAX_DURATION_S = 7200.0


def positive_duration(value: float) -> float:
    """``--duration``: a finite number of seconds in (0, MAX_DURATION_S]; else InputError."""
    d = float(value)
    if not (math.isfinite(d) and 0.0 < d <= MAX_DURATION_S):
        raise InputError(f"--duration must be a number of seconds in (0, {MAX_DURATION_S:g}], "
                         f"got {value!r}")
    return d


#: Farthest ``--start-distance`` from the victim, m (well beyond any avalanche deposit).
MAX_START_DISTANCE_M = 1000.0


def validate(args: argparse.Namespace) -> None:
    """Check the arguments every command shares, before any design work or output.

    Raises
    ------
    InputError
        A ``--duration`` that is not a finite positive time, a negative ``--seed``.
    OutputPathError
        An ``--out`` that is a file, read-only, a dangling link or the working folder.
    """
    if getattr(args, "duration", None) is not None:
        args.duration = positive_duration(args.duration)
    if getattr(args, "seed", 0) < 0:
        raise InputError(f"--seed must be a non-negative integer, got {args.seed}")
    dist = getattr(args, "start_distance", None)
    if dist is not None and not (math.isfinite(dist) and 0.0 <= dist <= MAX_START_DISTANCE_M):
        raise InputError(f"--start-distance must be a distance in [0, {MAX_START_DISTANCE_M:g}] m, got {dist!r}")
    if getattr(args, "out", None):
        check_output_dir(args.out)


def _design(args):
    """The design of ``--config`` (computed, not yet checked)."""
    from arva_es.design import compute_design, load_config
    return compute_design(load_config(args.config))


def cmd_design(args) -> int:
    """``arva-es design``: the design, its figures and checks; 1 if a check fails."""
    from arva_es.design.report import design_summary, format_report
    d = _design(args)
    print(json.dumps(design_summary(d), indent=2, allow_nan=False) if args.json else format_report(d))
    return 0 if d.ok else 1


def cmd_generate(args) -> int:
    """``arva-es generate [--out DIR] [--check]``; 1 if the design fails or --check differs."""
    from arva_es.codegen import generator
    out = generator.output_folder(args.out)
    if not args.check:
        check_output_dir(out)
    design = _design(args)
    if args.check:
        bad = generator.check_sources(design, out)
        if bad:
            print(f"arva-es generate --check: {out} is out of date with {design.config.source}: "
                  + ", ".join(bad) + " (run `arva-es generate` to update)", file=sys.stderr)
            return 1
        print(f"{out}: up to date with {design.config.source} (config hash {design.config_hash})")
        return 0
    for p in generator.write_sources(design, out):
        print(p)
    return 0


def cmd_sim(args) -> int:
    """``arva-es sim``: fly the scenario with one implementation, write metrics and figure."""
    from arva_es.host_sim.scenario import format_report, run_scenario
    if args.campaign is not None or args.run is not None:
        if args.campaign is None or args.run is None:
            raise InputError("--campaign DIR and --run ID go together")
        from arva_es.host_sim.campaign import refly
        return refly(args)
    design = _design(args)
    require_passing(design, "not flying it")
    out = Path(args.out)
    from arva_es.host_sim.scenario import start_from_victim
    start = None if args.start_distance is None else start_from_victim(design, args.start_distance)
    _, metrics = run_scenario(design, args.mode, args.duration, args.seed, out,
                              figures=not args.no_figures, start_ned=start)
    if args.json:
        print(json.dumps(metrics, sort_keys=True))
    else:
        print(format_report(metrics))
        print(f"metrics: {out / 'metrics.json'}"
              + (f"\nfigure:  {metrics['figure']}" if "figure" in metrics else ""))
    return 0


def cmd_campaign(args) -> int:
    """``arva-es campaign``: Monte Carlo runs, records, report (arva_es/host_sim/campaign.py)."""
    from arva_es.host_sim import campaign
    return campaign.main(args)


def cmd_tune(args) -> int:
    """``arva-es tune``: ES tuning search judged by campaigns (arva_es/host_sim/tune.py)."""
    from arva_es.host_sim import tune
    return tune.main(args)


def cmd_compare(args) -> int:
    """``arva-es compare``: 0 when no word differs, 1 otherwise."""
    from arva_es.host_sim import compare
    modes = compare.parse_modes(args.modes)          # before any expensive work
    design = _design(args)
    require_passing(design, "nothing compared")
    from arva_es.host_sim.scenario import start_from_victim
    start = None if args.start_distance is None else start_from_victim(design, args.start_distance)
    result = compare.compare_modes(design, modes, args.duration, seed=args.seed, start_ned=start)
    if args.json:
        print(json.dumps({"config": design.config.source, "config_hash": design.config_hash,
                          "words_per_tick": len(compare.WORD_NAMES), **result.as_dict()},
                         indent=2))
    else:
        print(compare.format_report(result, design.rates.ts_llc))
    return 0 if result.ok else 1


def cmd_firmware_metrics(args) -> int:
    """``arva-es firmware-metrics``: 0, or 1 if the ARM outputs differ from the host's or a
    budget (``firmware.metrics.TARGETS``) is exceeded at -O2 or -Os."""
    from arva_es.firmware import metrics as fm
    from arva_es.host_sim.closed_loop import simulate
    from arva_es.host_sim.sil import SILController
    design = _design(args)
    require_passing(design, "nothing measured")
    run = simulate(design, SILController(design), args.duration, seed=1)   # the host build flies
    m = fm.measure(design, run.inputs, reference_outputs=run.outputs)
    from arva_es.firmware import locate_metrics
    m["locate"] = locate_metrics.measure_locate(design, run.inputs)   # the same samples
    print(json.dumps(m, indent=2) if args.json
          else fm.format_report(m) + "\n" + locate_metrics.format_locate(m["locate"]))
    same = all(m[o].get("mismatched_words", 0) == 0 for o in fm.OPT_LEVELS)
    return 0 if same and fm.within_budget(m) else 1


def cmd_px4(args) -> int:
    """``arva-es px4``: write the PX4 module folder."""
    from arva_es.codegen import px4
    px4.validate_module_name(args.name)
    sim_out = Path(args.out).resolve().parent / (args.name + px4.SIM_SUFFIX)
    if args.sim_receiver:
        px4.validate_module_name(args.name + px4.SIM_SUFFIX)   # before anything is written
    design = _design(args)
    paths = px4.write_module(design, args.out, args.name)
    print(f"arva-es px4: wrote {len(paths)} files to {Path(args.out).resolve()} "
          f"(module {args.name}, config {design.config_hash})")
    if args.sim_receiver:
        sim_paths = px4.write_sim_receiver(design, sim_out, args.name)
        print(f"arva-es px4: wrote {len(sim_paths)} files to {sim_out} (receiver simulator "
              f"{args.name + px4.SIM_SUFFIX}, for SITL only)")
    return 0


def cmd_run(args) -> int:
    """``arva-es run``: design, generate and the SIL paper scenario (arva_es/pipeline.py)."""
    from arva_es.pipeline import run_pipeline
    return run_pipeline(args.config, Path(args.out), args.duration)


#: subcommand -> (handler, help)
COMMANDS = {
    "design": (cmd_design, "compute the design and its checks"),
    "generate": (cmd_generate, "generate the C99 library"),
    "sim": (cmd_sim, "run the paper scenario in closed loop"),
    "compare": (cmd_compare, "compare MIL, SIL and PIL bit for bit"),
    "firmware-metrics": (cmd_firmware_metrics, "Cortex-M4F cost and footprint"),
    "px4": (cmd_px4, "write a PX4 module folder"),
    "run": (cmd_run, "design, generate and the SIL paper scenario, end to end"),
    "campaign": (cmd_campaign, "Monte Carlo and fault-injection campaign (compiled SIL loop)"),
    "tune": (cmd_tune, "search the ES tuning for the fastest search a campaign flies safely"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="arva-es", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    p = {name: sub.add_parser(name, help=h, description=h) for name, (_, h) in COMMANDS.items()}
    for q in p.values():
        q.add_argument("--config", metavar="PATH", default=None,
                       help="configuration TOML (default: configs/paper.toml)")

    p["design"].add_argument("--json", action="store_true", help="print one JSON object")

    p["generate"].add_argument("--out", metavar="DIR", default=None,
                               help="output folder (default: firmware/generated/)")
    p["generate"].add_argument("--check", action="store_true",
                               help="exit 1 if the files in --out differ from what the config produces")

    p["sim"].add_argument("--mode", choices=("mil", "sil", "pil"), default="sil")
    p["sim"].add_argument("--duration", type=float, default=600.0, metavar="S")
    p["sim"].add_argument("--seed", type=int, default=1, metavar="N")
    p["sim"].add_argument("--out", metavar="DIR", default="out/sim")
    p["sim"].add_argument("--json", action="store_true")
    for name in ("sim", "compare"):
        p[name].add_argument("--start-distance", type=float, default=None, metavar="M",
                             help="start this far from the victim's projection on the search plane, along -x_p, m (beyond the receiver range the mission begins with the strip search; default: scenario.start_ned_m)")
    p["sim"].add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p["sim"].add_argument("--campaign", metavar="DIR", default=None,
                          help="fly run --run of the campaign in DIR again (same bits) instead of the paper scenario")
    p["sim"].add_argument("--run", type=int, default=None, metavar="ID", help="run id of --campaign")

    p["compare"].add_argument("--duration", type=float, default=600.0, metavar="S")
    p["compare"].add_argument("--seed", type=int, default=1, metavar="N")
    p["compare"].add_argument("--modes", default="mil,sil,pil",
                              help="comma-separated implementations; the first drives the loop")
    p["compare"].add_argument("--json", action="store_true")

    p["firmware-metrics"].add_argument("--json", action="store_true")
    p["firmware-metrics"].add_argument("--duration", type=float, default=600.0, metavar="S",
                                       help="scenario length the instruction counts are taken over")

    p["px4"].add_argument("--out", metavar="DIR", default="out/px4")
    p["px4"].add_argument("--name", default="arva_search", help="module name (a C identifier)")
    p["px4"].add_argument("--sim-receiver", action="store_true",
                          help="also write NAME_sim next to --out: a simulated ARVA receiver for SITL")

    p["run"].add_argument("--out", metavar="DIR", default="out/paper")
    p["run"].add_argument("--duration", type=float, default=600.0, metavar="S")

    c = p["campaign"]
    c.add_argument("--spec", metavar="PATH", default=None,
                   help="campaign spec TOML (default: configs/campaign-default.toml)")
    c.add_argument("--runs", type=int, default=None, metavar="N", help="number of runs (default: the spec's)")
    c.add_argument("--jobs", type=int, default=None, metavar="J", help="worker processes (default: all cores)")
    c.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="Dask scheduler tcp://host:port, or 'local' for a LocalCluster (default: local processes)")
    c.add_argument("--out", metavar="DIR", default="out/campaign")
    c.add_argument("--resume", action="store_true", help="fly only the runs missing from --out")
    c.add_argument("--json", action="store_true", help="print the report as one JSON object, no progress bar")
    c.add_argument("--no-figures", action="store_true", help="skip the PNG plots")

    t = p["tune"]
    t.add_argument("--spec", metavar="PATH", default=None, help="campaign spec each trial flies")
    t.add_argument("--trials", type=int, required=True, metavar="N", help="tunings tried (the first: --config's)")
    t.add_argument("--runs", type=int, default=200, metavar="R", help="campaign runs per trial")
    t.add_argument("--min-success", type=float, default=0.99, metavar="P", help="feasible if success >= P")
    t.add_argument("--seed", type=int, default=0, metavar="N", help="seed of the optimiser")
    t.add_argument("--jobs", type=int, default=None, metavar="J")
    t.add_argument("--scheduler", metavar="ADDRESS", default=None)
    t.add_argument("--out", metavar="DIR", default="out/tune")
    t.add_argument("--json", action="store_true")
    t.add_argument("--no-figures", action="store_true")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code.

    Every typed error (:class:`arva_es.errors.ArvaEsError`) becomes one line on stderr and
    its ``exit_code``; an operating-system error while reading or writing becomes exit 2.
    """
    args = build_parser().parse_args(argv)
    handler, _ = COMMANDS[args.command]
    try:
        validate(args)
        return int(handler(args) or 0)
    except ArvaEsError as exc:
        kind = type(exc).__name__
        print(f"arva-es {args.command}: {kind}: {exc}", file=sys.stderr)
        return exc.exit_code
    except OSError as exc:
        print(f"arva-es {args.command}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
