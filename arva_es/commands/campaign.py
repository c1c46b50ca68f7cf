"""``arva-es campaign``: a Monte Carlo and fault-injection campaign on the compiled SIL loop."""

from __future__ import annotations

HELP = "Monte Carlo and fault-injection campaign (compiled SIL loop)"


def add_arguments(parser) -> None:
    parser.add_argument("--config", metavar="NAME|PATH", default=None,
                        help="configuration TOML, a file or a packaged name (default: default, the "
                             "recommended configuration; with --resume, the campaign's; paper: "
                             "the paper's)")
    parser.add_argument("--spec", metavar="PATH", default=None,
                        help="campaign spec TOML (default: the packaged campaign-default.toml; "
                             "with --resume, the campaign's)")
    parser.add_argument("--runs", type=int, default=None, metavar="N",
                        help="number of runs, at most 1000000 (default: the spec's)")
    parser.add_argument("--jobs", type=int, default=None, metavar="J",
                        help="worker processes (default: all cores; at most the cores and the runs left)")
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None,
                        help="Dask scheduler tcp://host:port, or 'local' for a LocalCluster "
                             "(default: local processes)")
    parser.add_argument("--out", metavar="DIR", default="out/campaign", help="campaign folder")
    parser.add_argument("--resume", action="store_true", help="fly only the runs missing from --out")
    parser.add_argument("--json", action="store_true", help="print the report as one JSON object, no progress bar")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG plots")


def run(args) -> int:
    """0 when every run is recorded and the report written, 1 if the design fails its checks."""
    from pathlib import Path

    from arva_es.host_sim.campaigns.runner import run_campaign
    return run_campaign(Path(args.out), config=args.config, spec=args.spec, runs=args.runs, jobs=args.jobs,
                        scheduler=args.scheduler, resume=args.resume, as_json=args.json,
                        figures=not args.no_figures)
