"""Progress bars of the long commands: tqdm on stderr, shown only when stderr is a terminal.

A command that can take more than about ten seconds (``campaign``, ``tune``,
``firmware-metrics``, ``compare`` over long flights) draws one; redirected to a file or a
pipe, or with ``--json``, stderr stays free of bar updates (a log reads the final lines only).
"""

from __future__ import annotations

import os
import sys


class _NoBar:
    """What :func:`bar` gives when no bar is drawn: every call does nothing."""

    def update(self, n: int = 1) -> None:
        pass

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        pass

    def set_description_str(self, s: str = "", refresh: bool = True) -> None:
        pass

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def shown(quiet: bool = False) -> bool:
    """Whether a bar is drawn: not ``quiet`` (``--json``) and stderr is a terminal."""
    return not quiet and sys.stderr.isatty()


def bar(total: int, desc: str, unit: str, *, initial: int = 0, quiet: bool = False):
    """A tqdm bar on stderr of ``total`` ``unit`` s, or an object that ignores every call.

    Parameters
    ----------
    total, initial : int
        Work in all and already done (a resumed campaign).
    desc, unit : str
        Label and unit of the bar ("campaign", "run").
    quiet : bool
        No bar whatever stderr is (``--json``).
    """
    if not shown(quiet):
        return _NoBar()
    from tqdm import tqdm
    try:
        size = os.get_terminal_size(sys.stderr.fileno())
    except (OSError, ValueError, AttributeError):
        size = os.terminal_size((0, 0))
    # A terminal that reports 0 x 0 (a pty nobody sized: `script` without a terminal, some CI
    # runners) hides tqdm's bar (0 columns, 0 rows to draw in): draw 80 x 24 there instead.
    width = {"dynamic_ncols": True} if size.columns > 0 and size.lines > 0 else {"ncols": 80, "nrows": 24}
    return tqdm(total=total, initial=initial, unit=unit, desc=desc, file=sys.stderr,
                smoothing=0.1, **width)
