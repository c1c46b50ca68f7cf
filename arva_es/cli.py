"""The ``arva-es`` command: one entry point, one subcommand per stage of the pipeline.

Exit codes: 0 success, 1 a check or comparison failed, 2 bad input (configuration or
arguments).  Each subcommand's work lives in its own package; this module only parses
arguments and imports the stage it runs (config -> design -> codegen -> firmware -> host_sim).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from arva_es.design.config import ConfigError

#: subcommand -> (module, function, help)
COMMANDS = {
    "design": ("arva_es.design.report", "main", "compute the design and its checks"),
    "generate": ("arva_es.codegen.generator", "main", "generate the C99 library"),
    "sim": ("arva_es.host_sim.scenario", "main", "run the paper scenario in closed loop"),
    "compare": ("arva_es.host_sim.compare", "main", "compare MIL, SIL and PIL bit for bit"),
    "firmware-metrics": ("arva_es.host_sim.firmware_metrics", "main", "Cortex-M4F cost and footprint"),
    "px4": ("arva_es.codegen.px4", "main", "write a PX4 module folder"),
    "run": ("arva_es.pipeline", "main", "design, generate and the SIL paper scenario, end to end"),
}


def _config_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="PATH", default=None,
                   help="configuration TOML (default: configs/paper.toml)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="arva-es", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    p = {name: sub.add_parser(name, help=h, description=h) for name, (_, _, h) in COMMANDS.items()}
    for q in p.values():
        _config_arg(q)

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
    p["sim"].add_argument("--no-figures", action="store_true", help="skip the PNG figures")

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

    p["run"].add_argument("--out", metavar="DIR", default="out/paper")
    p["run"].add_argument("--duration", type=float, default=600.0, metavar="S")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    args = build_parser().parse_args(argv)
    module, func, _ = COMMANDS[args.command]
    handler = getattr(importlib.import_module(module), func)
    try:
        return int(handler(args) or 0)
    except ConfigError as exc:
        print(f"arva-es {args.command}: configuration error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
