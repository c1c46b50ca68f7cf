"""The typed errors every layer raises and the exit code each one means.

The layers (design, codegen, firmware, host_sim) raise these and never print or exit;
``arva_es.cli`` maps them to exit codes in one place: 2 for input the command cannot use
(a configuration, an argument, an output folder, a missing tool), 1 for a design that fails
its checks.
"""

from __future__ import annotations

#: Exit code of a command whose input is unusable (nothing was written).
EXIT_BAD_INPUT = 2
#: Exit code of a command refused because the design fails a check (nothing was written).
EXIT_CHECK_FAILED = 1


class ArvaEsError(Exception):
    """Base of the errors a command reports as one line (no traceback)."""

    exit_code = EXIT_BAD_INPUT


class InputError(ArvaEsError, ValueError):
    """An argument or a file the command was given cannot be used."""


class ConfigError(InputError):
    """A configuration value is missing, of the wrong type, out of range or unknown, or the
    configuration file cannot be read."""


class OutputPathError(InputError):
    """An output folder cannot be written safely (a file, read-only, the working folder, ...)."""


class LogError(InputError):
    """A flight log cannot be replayed: not a ULog file, truncated, corrupt, or without the
    module's topics (another vehicle's log, or the logger was not told to record them)."""


class ToolMissing(ArvaEsError, RuntimeError):
    """An external tool (compiler, emulator) the command needs is not installed."""


class DesignRefused(ArvaEsError):
    """The design fails a check; nothing is generated, flown or measured from it."""

    exit_code = EXIT_CHECK_FAILED

    @classmethod
    def of(cls, design, doing: str) -> "DesignRefused":
        """The refusal of ``design`` for ``doing`` (e.g. "no code generated"), listing every
        failed check with its numbers."""
        lines = "\n".join(f"  {c.name}: {c.detail}" for c in design.failed)
        return cls(f"the design fails {len(design.failed)} check(s); {doing}:\n{lines}")


def require_passing(design, doing: str) -> None:
    """The one refusal path: raise :class:`DesignRefused` unless every check of ``design`` passes.

    Parameters
    ----------
    design : arva_es.design.Design
    doing : str
        What is refused, for the message ("no code generated", "not flying it", ...).
    """
    if not design.ok:
        raise DesignRefused.of(design, doing)
