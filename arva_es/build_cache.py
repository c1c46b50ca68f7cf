"""The content-addressed cache of compiled artefacts (objects, cffi extensions, ARM images).

Nothing compiled is committed: every build lives in ``$ARVA_ES_CACHE`` (default
``~/.cache/arva-es``) under ``<kind>/<key>``, the key a digest of everything that goes into
it.  A build runs in a temporary sibling folder that is renamed into place when complete,
so concurrent processes never see half a build and a failed build leaves nothing.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import shutil
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path


def cache_root() -> Path:
    """Root of the artefact cache (``$ARVA_ES_CACHE`` or ``~/.cache/arva-es``)."""
    return Path(os.environ.get("ARVA_ES_CACHE", Path.home() / ".cache" / "arva-es"))


def digest(*parts: str | bytes, length: int = 24) -> str:
    """Hex SHA-256 of length-prefixed parts (so that ``("ab", "c")`` and ``("a", "bc")`` differ)."""
    h = hashlib.sha256()
    for p in parts:
        b = p.encode() if isinstance(p, str) else bytes(p)
        h.update(len(b).to_bytes(8, "little"))
        h.update(b)
    return h.hexdigest()[:length]


def cached_build(kind: str, key: str, build: Callable[[Path], object], *,
                 root: str | Path | None = None) -> Path:
    """The folder ``<root>/<kind>/<key>``, built by ``build(folder)`` if it is not there yet.

    Parameters
    ----------
    kind : str
        Sub-folder of the cache (``objects``, ``sil``, ``firmware``, ...).
    key : str
        Digest of every input of the build (:func:`digest`).
    build : callable
        Fills the (temporary) folder it is given; an exception discards it.
    root : path, optional
        Cache root (default :func:`cache_root`).

    Returns
    -------
    Path
        The complete folder.
    """
    base = (Path(root) if root is not None else cache_root()) / kind
    final = base / key
    if final.is_dir():
        return final
    base.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{key}-", dir=base))
    try:
        build(tmp)
        try:
            os.rename(tmp, final)          # atomic; fails if another process won the race
        except OSError:
            if not final.is_dir():
                raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return final


def compile_cffi(folder: Path, module_name: str, cdef: str, source: str, **kwargs) -> Path:
    """Compile a cffi extension ``module_name`` into ``folder`` (a :func:`cached_build` folder).

    ``kwargs`` go to ``FFI.set_source`` (``include_dirs``, ``extra_objects``, ...).  The
    wrapper sources and objects are removed; the extension file is returned.
    """
    import cffi
    ffi = cffi.FFI()
    ffi.cdef(cdef)
    ffi.set_source(module_name, source, **kwargs)
    work = folder / "cffi"
    so = Path(ffi.compile(tmpdir=str(work), verbose=False))
    final = folder / so.name
    os.replace(so, final)
    shutil.rmtree(work, ignore_errors=True)
    return final


def load_extension(folder: Path, module_name: str):
    """Import the compiled extension ``module_name`` found in ``folder`` (once per process)."""
    if module_name in sys.modules:
        return sys.modules[module_name]
    found = sorted(folder.glob(module_name + ".*so")) + sorted(folder.glob(module_name + ".*pyd"))
    if not found:
        raise FileNotFoundError(f"no extension {module_name} in {folder}")
    loader = importlib.machinery.ExtensionFileLoader(module_name, str(found[0]))
    spec = importlib.util.spec_from_file_location(module_name, str(found[0]), loader=loader)
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    sys.modules[module_name] = module
    return module
