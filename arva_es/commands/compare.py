"""``arva-es compare``: fly one implementation and replay its inputs through the others, word for word."""

from __future__ import annotations

import json

from arva_es import progress
from arva_es.errors import require_passing

from .common import add_config, add_json, add_start_distance, design_of, start_of

HELP = "compare MIL, SIL and PIL bit for bit"


def add_arguments(parser) -> None:
    add_config(parser)
    parser.add_argument("--duration", type=float, default=600.0, metavar="S", help="flight length, s")
    parser.add_argument("--seed", type=int, default=1, metavar="N", help="seed of the sensor noise")
    parser.add_argument("--modes", default="mil,sil,pil",
                        help="comma-separated implementations; the first drives the loop")
    add_json(parser)
    add_start_distance(parser)


def run(args) -> int:
    """0 when no word differs, 1 otherwise."""
    from arva_es.host_sim.flights import compare
    modes = compare.parse_modes(args.modes)          # before any expensive work
    design = design_of(args.config)
    require_passing(design, "nothing compared")
    ticks = int(round(args.duration / design.rates.ts_llc))
    with progress.bar(ticks, "compare", "tick", quiet=args.json) as bar:
        result = compare.compare_modes(design, modes, args.duration, seed=args.seed,
                                       start_ned=start_of(design, args.start_distance), progress=bar.update)
    if args.json:
        print(json.dumps({"config": design.config.source, "config_hash": design.config_hash,
                          "words_per_tick": len(compare.WORD_NAMES), **result.as_dict()},
                         indent=2))
    else:
        print(compare.format_report(result, design.rates.ts_llc))
    return 0 if result.ok else 1
