"""Options several commands share, and the checks of their values.

The checks run before any design work or output (``arva_es.cli`` calls :func:`validate`
first), so a bad value is one named line and exit 2 with nothing written.
"""

from __future__ import annotations

import argparse
import math

from arva_es.errors import InputError
from arva_es.files import check_output_dir

#: Longest scenario a command flies, s: two hours, far beyond a multicopter's endurance
#: (the simulator keeps every tick in memory).
MAX_DURATION_S = 7200.0
#: Farthest ``--start-distance`` from the victim, m (well beyond any avalanche deposit).
MAX_START_DISTANCE_M = 1000.0
#: Largest ``--seed`` (numpy's seeds are unbounded; a seed is a record's key, keep it a 63-bit int).
MAX_SEED = 2**63 - 1


def positive_duration(value: float) -> float:
    """``--duration``: a finite number of seconds in (0, MAX_DURATION_S]; else InputError."""
    d = float(value)
    if not (math.isfinite(d) and 0.0 < d <= MAX_DURATION_S):
        raise InputError(f"--duration must be a number of seconds in (0, {MAX_DURATION_S:g}], "
                         f"got {value!r}")
    return d


def validate(args: argparse.Namespace) -> None:
    """Check the options every command shares, before any design work or output.

    Raises
    ------
    InputError
        A ``--duration`` that is not a finite positive time, a ``--seed`` out of
        [0, MAX_SEED], a ``--start-distance`` out of [0, MAX_START_DISTANCE_M].
    OutputPathError
        An ``--out`` that is a file, read-only, a dangling link or the working folder.
    """
    if getattr(args, "duration", None) is not None:
        args.duration = positive_duration(args.duration)
    seed = getattr(args, "seed", None)
    if seed is not None and not 0 <= seed <= MAX_SEED:
        raise InputError(f"--seed must be an integer in [0, 2**63 - 1], got {seed}")
    dist = getattr(args, "start_distance", None)
    if dist is not None and not (math.isfinite(dist) and 0.0 <= dist <= MAX_START_DISTANCE_M):
        raise InputError(f"--start-distance must be a distance in [0, {MAX_START_DISTANCE_M:g}] m, got {dist!r}")
    if getattr(args, "out", None):
        check_output_dir(args.out)


#: The configuration a command uses without ``--config``: the recommended one,
#: configs/default.toml.  ``--config paper`` reproduces the paper.
DEFAULT_CONFIG = "default"
#: ``--config``'s help, shared so that every command says the same.
CONFIG_HELP = ("configuration TOML: a file, or the name of a packaged one (default: default, the "
               "recommended configuration; paper: the paper's reproduction; tuned)")


def add_config(parser: argparse.ArgumentParser) -> None:
    """``--config NAME|PATH``: a TOML file, or a configuration shipped with the package."""
    parser.add_argument("--config", metavar="NAME|PATH", default=DEFAULT_CONFIG, help=CONFIG_HELP)


def add_json(parser: argparse.ArgumentParser, what: str = "print one JSON object") -> None:
    parser.add_argument("--json", action="store_true", help=what)


def add_start_distance(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--start-distance", type=float, default=None, metavar="M",
                        help="start this far from the victim's projection on the search plane, "
                             "along -x_p, m (beyond the receiver range the mission begins with the "
                             "strip search; default: scenario.start_ned_m)")


def design_of(config: str | None):
    """The design of configuration ``config`` (a path or a packaged name; computed, not checked)."""
    from arva_es.design import compute_design, load_config
    return compute_design(load_config(config))


def start_of(design, start_distance: float | None):
    """The start point ``--start-distance`` asks for, or None (the configuration's)."""
    if start_distance is None:
        return None
    from arva_es.host_sim.flights.scenario import start_from_victim
    return start_from_victim(design, start_distance)
