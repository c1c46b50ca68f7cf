"""The ``arva-es`` command: one entry point, one subcommand per stage of the pipeline.

Each subcommand is a module of :mod:`arva_es.commands` (``add_arguments`` and ``run``);
:data:`arva_es.commands.NAMES` lists them once and :func:`build_parser` builds the parser
from that list.  Exit codes: 0 success, 1 a check or comparison failed, 2 bad input
(configuration, arguments, output folder, a missing tool).  The layers raise the typed
errors of :mod:`arva_es.errors`; :func:`main` is the one place that turns them into a
message and an exit code.  Progress bars (tqdm) go to stderr and are drawn only when stderr
is a terminal (:mod:`arva_es.progress`).
"""

from __future__ import annotations

import argparse
import sys

from arva_es import __version__, commands
from arva_es.commands.common import validate
from arva_es.errors import ArvaEsError


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """``--help`` shows each option's default, except where there is none to show (a flag,
    an option without a default) or the help says it already."""

    def _get_help_string(self, action):
        text = action.help or ""
        if action.default in (None, False, argparse.SUPPRESS) or "default" in text:
            return text
        return super()._get_help_string(action)


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``arva-es``: one subparser per module of :data:`arva_es.commands.NAMES`.

    Returns
    -------
    argparse.ArgumentParser
        ``args.command`` is the subcommand's name.
    """
    parser = argparse.ArgumentParser(
        prog="arva-es", formatter_class=HelpFormatter,
        description="From an extremum-seeking ARVA search design to float32 C99 flight firmware.",
        epilog="Exit status: 0 success, 1 a check or comparison failed, 2 bad input (nothing "
               "written). Progress bars go to stderr when it is a terminal. "
               "`arva-es COMMAND --help` lists a command's options and their defaults.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in commands.NAMES:
        module = commands.load(name)
        p = sub.add_parser(name, help=module.HELP, description=module.HELP, formatter_class=HelpFormatter)
        module.add_arguments(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code.

    Every typed error (:class:`arva_es.errors.ArvaEsError`) becomes one line on stderr and
    its ``exit_code``; an operating-system error while reading or writing becomes exit 2.
    """
    args = build_parser().parse_args(argv)
    try:
        validate(args)
        return int(commands.load(args.command).run(args) or 0)
    except ArvaEsError as exc:
        print(f"arva-es {args.command}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return exc.exit_code
    except OSError as exc:
        print(f"arva-es {args.command}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
