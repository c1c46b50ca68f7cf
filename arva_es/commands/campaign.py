"""``arva-es campaign``: a Monte Carlo and fault-injection campaign on the compiled SIL loop."""

from __future__ import annotations

HELP = "Monte Carlo and fault-injection campaign (compiled SIL loop)"


def add_arguments(parser) -> None:
    parser.add_argument("--config", metavar="NAME|PATH", default=None,
                        help="configuration TOML, a file or a packaged name (default: paper; "
                             "with --resume, the campaign's)")
    parser.add_argument("--spec", metavar="PATH", default=None,
                        help="campaign spec TOML (default: the packaged campaign-default.toml; "
                             "with --resume, the campaign's)")
    parser.add_argument("--runs", type=int, default=None, metavar="N",
                        help="number of runs (default: the spec's)")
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
    from arva_es.host_sim.campaigns import runner as campaign
    return campaign.main(args)
