"""``arva-es run``: design, generate and fly the SIL paper scenario, end to end."""

from __future__ import annotations

from pathlib import Path

from .common import add_config

HELP = ("design, generate and the SIL paper scenario, end to end; exit 1 if the mission does not "
        "find the victim")


def add_arguments(parser) -> None:
    add_config(parser)
    parser.add_argument("--out", metavar="DIR", default="out/paper", help="output folder")
    parser.add_argument("--duration", type=float, default=600.0, metavar="S", help="flight length, s")


def run(args) -> int:
    """0 if the mission finds the victim, 1 if not (arva_es/pipeline.py)."""
    from arva_es.pipeline import run_pipeline
    return run_pipeline(args.config, Path(args.out), args.duration)
