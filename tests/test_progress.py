"""Progress bars: on stderr when it is a terminal, never otherwise or with --json."""

from __future__ import annotations

import io
import os
import sys

from arva_es import progress


def test_no_bar_when_stderr_is_not_a_terminal_or_quiet(monkeypatch):
    buf = io.StringIO()
    monkeypatch.setattr(sys, "stderr", buf)
    for quiet in (False, True):
        with progress.bar(5, "campaign", "run", quiet=quiet) as bar:
            bar.update(5)
            bar.set_postfix_str("failures 0")
    assert buf.getvalue() == ""


def _read_all(fd: int, quiet_s: float = 1.0) -> str:
    """Everything written to a pty so far: one read may return only its first chunk."""
    import select
    chunks = []
    while select.select([fd], [], [], quiet_s)[0]:
        data = os.read(fd, 65536)
        if not data:
            break
        chunks.append(data)
    return b"".join(chunks).decode(errors="replace")


def test_progress_bar_shows_on_an_unsized_terminal(monkeypatch):
    """A pty that reports 0 columns (``script`` without a terminal) still gets a drawn bar."""
    import pty

    master, slave = pty.openpty()                    # a fresh pty: 0 x 0 until someone sizes it
    try:
        assert os.get_terminal_size(slave).columns == 0
        with os.fdopen(os.dup(slave), "w") as tty:
            monkeypatch.setattr(sys, "stderr", tty)
            bar = progress.bar(3, "campaign", "run")
            bar.update(3)
            bar.close()
            tty.flush()
        out = _read_all(master)
    finally:
        os.close(master)
        os.close(slave)
    assert "campaign: 100%" in out and "3/3" in out, out
