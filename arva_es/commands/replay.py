"""``arva-es replay LOG.ulg``: a PX4 flight log run through the library again, word for word."""

from __future__ import annotations

import json
from pathlib import Path

from arva_es import progress
from arva_es.errors import InputError, require_passing
from arva_es.files import write_text_atomic

from .common import add_json, design_of

HELP = "replay a PX4 flight log through the library, word for word"


def add_arguments(parser) -> None:
    parser.add_argument("log", metavar="LOG.ulg", help="ULog of a flight of the generated PX4 module")
    parser.add_argument("--flown", metavar="NAME|PATH", default=None,
                        help="configuration the module was generated from (default: the packaged "
                             "one whose config hash the log names)")
    parser.add_argument("--config", metavar="NAME|PATH", default=None,
                        help="also re-run the localisation and the ES (open loop) with this "
                             "configuration on the logged samples and say what would have changed")
    parser.add_argument("--out", metavar="DIR", default="out/replay",
                        help="output folder (replay.json, replay_figure.png)")
    parser.add_argument("--no-figure", action="store_true", help="skip the mission figure")
    add_json(parser)


def flown_design(log, name: str | None):
    """The design named by ``--flown``, else the packaged configuration the log's
    ``config_id`` names."""
    from arva_es.codegen.px4 import config_id
    from arva_es.design.config import packaged_configs

    if name is not None:
        return design_of(name)
    ids = {int(v) for v in set(log.config_id.tolist())}
    for packaged in packaged_configs():
        design = design_of(packaged)
        if {config_id(design)} == ids:
            return design
    raise InputError(f"{log.path} was flown with config {', '.join(f'0x{v:08x}' for v in sorted(ids))}, "
                     f"none of the packaged ones ({', '.join(packaged_configs())}): name it with --flown")


def run(args) -> int:
    """0 when every logged tick replays with no word different, 1 otherwise."""
    from arva_es.host_sim.flights import replay
    from arva_es.host_sim.flights.ulog import read_flight_log

    log = read_flight_log(args.log)
    design = flown_design(log, args.flown)
    require_passing(design, "nothing replayed")
    other = None
    if args.config is not None:
        other = design_of(args.config)
        require_passing(other, "nothing re-run")
    with progress.bar(len(log.tick), "replay", "tick", quiet=args.json) as bar:
        result = replay.replay_ticks(design, log, progress=bar.update)
    report = {"log": str(log.path), "config": design.config.source, "config_hash": design.config_hash,
              "logger_dropouts": log.dropouts, **result.as_dict()}
    if other is not None:
        report["what_if"] = replay.what_if(design, other, log)
    out = Path(args.out)
    if not args.no_figure:
        report["figure"] = str(replay.save_log_figure(
            design, log, out / "replay_figure.png",
            title=f"{log.path.name}: the logged flight, config {design.config_hash}"))
    write_text_atomic(out / "replay.json", json.dumps(report, indent=2, sort_keys=True) + "\n")
    if args.json:
        print(json.dumps(report, sort_keys=True))
    else:
        print(replay.format_replay(result))
        if other is not None:
            print(replay.format_what_if(report["what_if"]))
        print(f"report: {out / 'replay.json'}" + (f"\nfigure: {report['figure']}" if "figure" in report else ""))
    return 0 if result.ok else 1
