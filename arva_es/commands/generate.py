"""``arva-es generate``: write (or check) the C99 library of a configuration."""

from __future__ import annotations

import sys

from arva_es.files import check_output_dir

from .common import add_config, design_of

HELP = "generate the C99 library"


def add_arguments(parser) -> None:
    add_config(parser)
    parser.add_argument("--out", metavar="DIR", default=None,
                        help="output folder (default: firmware/generated/ of a source checkout; "
                             "required elsewhere)")
    parser.add_argument("--check", action="store_true",
                        help="exit 1 if the files in --out differ from what the config produces")


def run(args) -> int:
    """0 when written (or up to date with ``--check``), 1 if the design fails or ``--check`` differs."""
    from arva_es.codegen import generator
    out = generator.output_folder(args.out)
    if not args.check:
        check_output_dir(out)
    design = design_of(args.config)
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
