"""Output folders and files written so that a failure never leaves half of them.

Every command that writes goes through here: :func:`check_output_dir` validates an ``--out``
folder before any work is done, :func:`replace_folder` swaps a generated folder in whole,
:func:`atomic_file` writes one file through a temporary sibling.

Links: an ``--out`` that is a symbolic link to a folder is followed (the target is replaced,
the link stays); links inside a replaced folder that the writer does not own are carried
over as links, never turned into copies.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import stat
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path

from .errors import OutputPathError


def _writable(path: Path) -> bool:
    """Writable by this process, and not marked read-only (root passes ``os.access`` anyway)."""
    return os.access(path, os.W_OK | os.X_OK) and bool(path.stat().st_mode & stat.S_IWUSR)


def check_output_dir(path: str | Path) -> Path:
    """Validate an output folder before anything is computed or written.

    Parameters
    ----------
    path : str or Path
        The ``--out`` argument.

    Returns
    -------
    Path
        The absolute folder to write: the target when ``path`` is a link to a folder.

    Raises
    ------
    OutputPathError
        If ``path`` is empty, an existing non-folder, a dangling link, read-only (or in a
        read-only parent, where the folder is replaced by a rename), or the working folder
        or one that contains it.
    """
    if str(path) == "":
        raise OutputPathError("the output folder is an empty path")
    p = Path(path)
    if p.is_symlink() and not p.exists():
        raise OutputPathError(f"{p} is a link to {os.readlink(p)}, which does not exist")
    real = Path(os.path.realpath(p))
    if real.exists() and not real.is_dir():
        raise OutputPathError(f"{p} exists and is not a folder")
    cwd = Path.cwd().resolve()
    if real == cwd or real in cwd.parents:
        raise OutputPathError(f"{p} is the working folder or contains it; it would be replaced "
                              "as a whole: give a new or a dedicated folder")
    if real.exists() and not _writable(real):
        raise OutputPathError(f"{p} is read-only")
    ancestor = real.parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise OutputPathError(f"{p}: {ancestor} is not a folder")
    if not _writable(ancestor):
        raise OutputPathError(f"{p}: cannot write into {ancestor} (read-only)")
    return real


def _umask() -> int:
    """The process umask, read without changing it where the system says (Linux), else by
    setting and restoring it."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _default_dir_mode() -> int:
    """0o777 minus the process umask: what ``mkdir`` would have given (mkdtemp gives 0o700)."""
    return 0o777 & ~_umask()


def _default_file_mode() -> int:
    """0o666 minus the process umask: what ``open(path, "w")`` would have given (mkstemp
    gives 0o600)."""
    return 0o666 & ~_umask()


def _remove_tree(path: Path) -> None:
    """Remove a folder we created or moved aside, read-only members included."""
    def retry(func, p, _exc_info):
        os.chmod(os.path.dirname(p), 0o700)
        func(p)
    if path.is_symlink() or path.is_file():
        path.unlink()
    elif path.exists():
        shutil.rmtree(path, onerror=retry)   # onerror: Python 3.11 (onexc is 3.12+)


def _carry_over(old: Path, new: Path, owned: frozenset[str], owned_dirs: frozenset[str],
                rel: str = "") -> None:
    """Copy the entries of ``old`` the writer does not own into ``new``; links stay links."""
    for entry in sorted(old.iterdir()):
        r = rel + entry.name
        if r in owned:
            continue
        dest = new / entry.name
        if r in owned_dirs:
            if entry.is_dir() and not entry.is_symlink():
                _carry_over(entry, dest, owned, owned_dirs, r + "/")
            continue                       # a generated folder replaces whatever was there
        if entry.is_symlink():
            os.symlink(os.readlink(entry), dest)
        elif entry.is_dir():
            shutil.copytree(entry, dest, symlinks=True)
        else:
            shutil.copy2(entry, dest)


def replace_folder(out: str | Path, files: Mapping[str, str], *,
                   keep_foreign: bool = True) -> list[Path]:
    """Write ``files`` as the folder ``out``, replacing it in one rename.

    The new folder is built next to the target (the target of ``out`` when that is a link)
    and swapped in only when complete; on any failure the old folder is back in place and
    no temporary folder is left.

    Parameters
    ----------
    out : str or Path
        The folder (validated with :func:`check_output_dir`).
    files : mapping of str to str
        Relative path (``/``-separated) -> text, written with ``\\n`` line endings.
    keep_foreign : bool
        Carry over the entries of an existing folder that are not in ``files``.

    Returns
    -------
    list of Path
        The written files under ``out`` as given (through the link, if it is one).
    """
    target = check_output_dir(out)
    owned = frozenset(files)
    owned_dirs = frozenset("/".join(parts[:i]) for rel in files
                           for parts in [rel.split("/")] for i in range(1, len(parts)))
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.tmp-", dir=target.parent))
    try:
        os.chmod(staging, stat.S_IMODE(target.stat().st_mode) if target.is_dir()
                 else _default_dir_mode())
        for rel, text in files.items():
            dest = staging / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            with open(dest, "w", encoding="utf-8", newline="\n") as fh:
                fh.write(text)
        if target.is_dir():
            if keep_foreign:
                _carry_over(target, staging, owned, owned_dirs)
            aside = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
            try:
                os.replace(target, aside / target.name)
                try:
                    os.replace(staging, target)
                except BaseException:
                    os.replace(aside / target.name, target)
                    raise
            finally:
                _remove_tree(aside)
        else:
            os.replace(staging, target)
    finally:
        if staging.exists():
            _remove_tree(staging)
    return [Path(out) / rel for rel in files]


@contextlib.contextmanager
def atomic_file(path: str | Path) -> Iterator[Path]:
    """A temporary path next to ``path`` that becomes ``path`` when the block succeeds.

    The temporary file keeps ``path``'s suffix, so writers that look at it (matplotlib's
    ``savefig``) pick the right format.  The result has the mode a plain write gives: that
    of the file it replaces, else ``0o666`` minus the umask.  On failure the temporary file
    is removed and ``path`` is untouched.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        mode = stat.S_IMODE(path.stat().st_mode) if path.is_file() else _default_file_mode()
    except OSError:
        mode = _default_file_mode()
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` through :func:`atomic_file`; returns ``path``."""
    with atomic_file(path) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
    return Path(path)


def read_small_text(path, what: str, error: type[Exception], max_bytes: int) -> str:
    """The UTF-8 text of an input file, or ``error`` naming the file and what is wrong.

    Parameters
    ----------
    path : str, Path or importlib.resources.abc.Traversable
    what : str
        What the file is, for the message ("configuration", "campaign spec").
    error : exception class
        Raised (a typed error of :mod:`arva_es.errors`) when the file cannot be read, holds
        more than ``max_bytes`` (a device such as /dev/zero, or a wrong file) or is not UTF-8.
    """
    try:
        with path.open("rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise error(f"{path}: cannot read {what}: {exc.strerror or exc}") from None
    if len(data) > max_bytes:
        raise error(f"{path}: larger than {max_bytes} bytes; not a {what} file")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: {what} is not UTF-8 text (byte {exc.start}: {data[exc.start]:#04x})") from None


def write_json_atomic(path: str | Path, data: Mapping) -> Path:
    """``data`` as indented, key-sorted strict JSON (no NaN), written atomically."""
    return write_text_atomic(path, json.dumps(data, indent=2, sort_keys=True, allow_nan=False) + "\n")
