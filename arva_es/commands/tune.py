"""``arva-es tune``: search the ES tuning and the mission for the fastest search a campaign still flies safely."""

from __future__ import annotations

from .common import DEFAULT_CONFIG

HELP = ("search the ES tuning and the mission for the fastest find (median time to find) a campaign "
        "flies safely; writes an overlay of --config")


def add_arguments(parser) -> None:
    parser.add_argument("--config", metavar="NAME|PATH", default=DEFAULT_CONFIG,
                        help="configuration whose tuning is trial 0 (a file or a packaged name; "
                             "default: default, the recommended configuration; paper: the paper's)")
    parser.add_argument("--spec", metavar="PATH", default=None,
                        help="campaign spec each trial flies (default: the packaged campaign-default.toml)")
    parser.add_argument("--trials", type=int, required=True, metavar="N", help="tunings tried, at most 10000 (the first: --config's)")
    parser.add_argument("--runs", type=int, default=200, metavar="R", help="campaign runs per trial")
    parser.add_argument("--min-success", type=float, default=0.99, metavar="P", help="feasible if found >= P and no run confidently wrong")
    parser.add_argument("--seed", type=int, default=0, metavar="N", help="seed of the optimiser")
    parser.add_argument("--jobs", type=int, default=None, metavar="J", help="worker processes (default: all cores)")
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None,
                        help="Dask scheduler, as for campaign (default: local processes)")
    parser.add_argument("--max-minutes", type=float, default=None, metavar="M",
                        help="start no trial after M minutes (the one under way completes; default: no limit)")
    parser.add_argument("--out", metavar="DIR", default="out/tune", help="tuning folder")
    parser.add_argument("--json", action="store_true",
                        help="print the result as one JSON object (the line per trial still goes to stderr)")
    parser.add_argument("--no-figures", action="store_true", help="skip the best trial's PNG plots")


def run(args) -> int:
    """0 if a feasible tuning was found, 1 if none was."""
    from pathlib import Path

    from arva_es.host_sim.campaigns.tune import tune
    return tune(Path(args.out), trials=args.trials, config=args.config, spec=args.spec, runs=args.runs,
                min_success=args.min_success, seed=args.seed, jobs=args.jobs, scheduler=args.scheduler,
                max_minutes=args.max_minutes, as_json=args.json, figures=not args.no_figures)
