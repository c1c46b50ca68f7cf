"""The subcommands of ``arva-es``, one module each.

Every module has a one-line docstring-style :data:`HELP`, ``add_arguments(parser)`` (its
options, with their defaults) and ``run(args) -> int`` (the exit code).  ``run`` turns the
parsed arguments into typed values and calls the stages with them; the stages never see an
:class:`argparse.Namespace`.  :data:`NAMES` is the one list of commands: ``arva_es.cli``
builds its parser from it.
"""

from __future__ import annotations

import importlib
from types import ModuleType

#: The commands, in the order ``arva-es --help`` lists them.
NAMES = ("design", "generate", "sim", "compare", "firmware-metrics", "px4", "replay", "run", "campaign",
         "tune")


def load(name: str) -> ModuleType:
    """The module of command ``name`` (``firmware-metrics`` -> ``arva_es.commands.firmware_metrics``)."""
    return importlib.import_module(f"{__name__}.{name.replace('-', '_')}")
