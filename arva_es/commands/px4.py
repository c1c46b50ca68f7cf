"""``arva-es px4``: write the PX4 module folder (and, if asked, the SITL receiver simulator)."""

from __future__ import annotations

from pathlib import Path

from .common import add_config, design_of

HELP = "write a PX4 module folder"


def add_arguments(parser) -> None:
    add_config(parser)
    parser.add_argument("--out", metavar="DIR", default="out/px4", help="module folder")
    parser.add_argument("--name", default="arva_search", help="module name (a C identifier)")
    parser.add_argument("--sim-receiver", action="store_true",
                        help="also write NAME_sim next to --out: a simulated ARVA receiver for SITL")


def run(args) -> int:
    from arva_es.codegen import px4
    px4.validate_module_name(args.name)
    sim_out = Path(args.out).resolve().parent / (args.name + px4.SIM_SUFFIX)
    if args.sim_receiver:
        px4.validate_module_name(args.name + px4.SIM_SUFFIX)   # before anything is written
    from arva_es.host_sim.controllers.vectors import library_vectors
    design = design_of(args.config)
    # the module's gtest checks the library against these host words (ArvaLibraryTest.cpp)
    paths = px4.write_module(design, args.out, args.name, library_vectors(design))
    print(f"arva-es px4: wrote {len(paths)} files to {Path(args.out).resolve()} "
          f"(module {args.name}, config {design.config_hash})")
    if args.sim_receiver:
        sim_paths = px4.write_sim_receiver(design, sim_out, args.name)
        print(f"arva-es px4: wrote {len(sim_paths)} files to {sim_out} (receiver simulator "
              f"{args.name + px4.SIM_SUFFIX}, for SITL only)")
    return 0
