"""``arva-es design``: the design of a configuration, its figures and checks."""

from __future__ import annotations

import json

from .common import add_config, add_json, design_of

HELP = "compute the design and its checks"


def add_arguments(parser) -> None:
    add_config(parser)
    add_json(parser)


def run(args) -> int:
    """0 if every check passes, 1 if one fails."""
    from arva_es.design.report import design_summary, format_report
    d = design_of(args.config)
    print(json.dumps(design_summary(d), indent=2, allow_nan=False) if args.json else format_report(d))
    return 0 if d.ok else 1
