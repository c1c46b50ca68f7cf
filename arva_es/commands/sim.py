"""``arva-es sim``: fly the paper scenario (or one run of a campaign again) in closed loop."""

from __future__ import annotations

import json
from pathlib import Path

from arva_es import progress
from arva_es.errors import InputError, require_passing

from .common import add_config, add_json, add_start_distance, design_of, start_of

HELP = "run the paper scenario in closed loop"


def add_arguments(parser) -> None:
    add_config(parser)
    parser.add_argument("--mode", choices=("mil", "sil", "pil"), default="sil",
                        help="implementation flown: numpy reference, host C build, ARM build under emulation")
    parser.add_argument("--duration", type=float, default=600.0, metavar="S", help="flight length, s")
    parser.add_argument("--seed", type=int, default=1, metavar="N", help="seed of the sensor noise")
    parser.add_argument("--out", metavar="DIR", default="out/sim", help="output folder")
    add_json(parser)
    add_start_distance(parser)
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument("--campaign", metavar="DIR", default=None,
                        help="fly run --run of the campaign in DIR again (same bits) instead of the paper scenario")
    parser.add_argument("--run", type=int, default=None, metavar="ID", help="run id of --campaign")


def run(args) -> int:
    """0 after the flight; with ``--campaign``, 1 if the run's bits differ from its record."""
    from arva_es.host_sim.flights.scenario import format_report, run_scenario
    if args.campaign is not None or args.run is not None:
        if args.campaign is None or args.run is None:
            raise InputError("--campaign DIR and --run ID go together")
        from arva_es.host_sim.campaigns.runner import refly
        return refly(Path(args.campaign), args.run, Path(args.out), figures=not args.no_figures,
                     as_json=args.json)
    design = design_of(args.config)
    require_passing(design, "not flying it")
    out = Path(args.out)
    ticks = int(round(args.duration / design.rates.ts_llc))
    with progress.bar(ticks, f"sim {args.mode}", "tick", quiet=args.json) as bar:
        _, metrics = run_scenario(design, args.mode, args.duration, args.seed, out, figures=not args.no_figures,
                                  start_ned=start_of(design, args.start_distance),
                                  progress=bar.update if progress.shown(args.json) else None)
    if args.json:
        print(json.dumps(metrics, sort_keys=True))
    else:
        print(format_report(metrics))
        print(f"metrics: {out / 'metrics.json'}"
              + (f"\nfigure:  {metrics['figure']}" if "figure" in metrics else ""))
    return 0
