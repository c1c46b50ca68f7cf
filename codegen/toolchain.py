"""The one place that says how generated C is compiled, for the host and for the Cortex-M4F.

Bit-exactness between the host build, the ARM build and the numpy reference rests on these
flags: strict C99 (GNU modes let gcc fuse ``a*b+c``), no contraction, no errno (so
``__builtin_sqrtf`` is one instruction).  Everything that compiles the generated library
(the tests, the cffi SIL build, the ARM PIL build) imports the flag sets from here.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

#: Floating-point semantics required on every target (firmware/CONTROLLER.md).
FP_FLAGS: tuple[str, ...] = ("-std=c99", "-ffp-contract=off", "-fno-math-errno")

#: The warning set the generated code is clean under (host and ARM).
WARNING_FLAGS: tuple[str, ...] = ("-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wshadow",
                                  "-Wdouble-promotion", "-Werror")

HOST_CC = "gcc"
#: Host build as used by the SIL (cffi) wrapper and the tests.
HOST_CFLAGS: tuple[str, ...] = FP_FLAGS + ("-O2",)

ARM_CC = "arm-none-eabi-gcc"
ARM_NM = "arm-none-eabi-nm"
ARM_SIZE = "arm-none-eabi-size"
#: Cortex-M4F with the single-precision FPU, hard-float ABI.
ARM_ARCH_FLAGS: tuple[str, ...] = ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16",
                                   "-mfloat-abi=hard")
#: ARM build without the optimisation level (pick one of ARM_OPT_LEVELS).
ARM_CFLAGS: tuple[str, ...] = ARM_ARCH_FLAGS + FP_FLAGS
#: Optimisation levels the ARM build is tested and measured at.
ARM_OPT_LEVELS: tuple[str, ...] = ("-O2", "-Os")

#: Undefined symbols an object of the library may have: the freestanding part of the C library.
ALLOWED_UNDEFINED: frozenset[str] = frozenset({"memcpy", "memset"})


def cache_dir() -> Path:
    """Root of the content-addressed build cache (``$ARVA_ES_CACHE`` or ``~/.cache/arva-es``)."""
    return Path(os.environ.get("ARVA_ES_CACHE", Path.home() / ".cache" / "arva-es"))


def _digest(parts: Sequence[bytes]) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(len(p).to_bytes(8, "little"))
        h.update(p)
    return h.hexdigest()[:24]


def compile_object(source: str | Path, *, target: str = "host", opt: str | None = None,
                   include_dirs: Sequence[str | Path] = (), defines: Sequence[str] = (),
                   extra_flags: Sequence[str] = (), warnings: bool = True,
                   cache: bool = True) -> Path:
    """Compile one C file to an object file, cached by the content of everything it reads.

    Parameters
    ----------
    source : str or Path
        The ``.c`` file.
    target : {"host", "arm"}
        ``host``: ``HOST_CC`` with ``HOST_CFLAGS``; ``arm``: ``ARM_CC`` with ``ARM_CFLAGS``.
    opt : str, optional
        Optimisation flag, e.g. ``"-Os"``; default ``-O2`` (already in ``HOST_CFLAGS`` for
        the host).
    include_dirs : sequence of path
        Extra ``-I`` folders; the source's own folder is always searched.
    defines : sequence of str
        ``NAME`` or ``NAME=VALUE`` for ``-D``.
    extra_flags : sequence of str
        Appended last (e.g. ``-fstack-usage``).
    warnings : bool
        Add ``WARNING_FLAGS`` (warnings are errors).
    cache : bool
        Reuse an object built from identical inputs under :func:`cache_dir`.

    Returns
    -------
    Path
        The object file (inside the cache folder).

    Raises
    ------
    FileNotFoundError
        If the compiler is not installed.
    subprocess.CalledProcessError
        If the compiler fails; ``stderr`` holds its diagnostics.
    """
    source = Path(source).resolve()
    if target == "host":
        cc, flags = HOST_CC, list(HOST_CFLAGS)
        if opt:
            flags = [f for f in flags if not f.startswith("-O")] + [opt]
    elif target == "arm":
        cc, flags = ARM_CC, list(ARM_CFLAGS) + [opt or "-O2"]
    else:
        raise ValueError(f"target must be 'host' or 'arm', got {target!r}")
    if shutil.which(cc) is None:
        raise FileNotFoundError(f"{cc} not found on PATH")
    dirs = [source.parent] + [Path(d).resolve() for d in include_dirs]
    flags += list(WARNING_FLAGS) if warnings else []
    flags += [f"-I{d}" for d in dirs] + [f"-D{d}" for d in defines] + list(extra_flags)
    # everything the compile can read: the source and every header of the include folders
    inputs = [cc.encode(), " ".join(flags).encode(), source.read_bytes()]
    for d in dirs:
        for h in sorted(d.glob("*.h")):
            inputs += [h.name.encode(), h.read_bytes()]
    out_dir = cache_dir() / "objects" / _digest(inputs)
    obj = out_dir / (source.stem + ".o")
    if cache and obj.exists():
        return obj
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out_dir) as tmp:
        tmp_obj = Path(tmp) / obj.name
        subprocess.run([cc, *flags, "-c", str(source), "-o", str(tmp_obj)], check=True,
                       capture_output=True, text=True)
        os.replace(tmp_obj, obj)
    return obj


def compile_shared_library(sources: Sequence[str | Path], name: str, *,
                           include_dirs: Sequence[str | Path] = (), defines: Sequence[str] = (),
                           warnings: bool = True) -> Path:
    """Build a host shared library (for ctypes) from C files with ``HOST_CFLAGS``, cached.

    Parameters
    ----------
    sources : sequence of path
        The ``.c`` files.
    name : str
        Library file name stem (``lib<name>.so``).
    include_dirs, defines, warnings
        As for :func:`compile_object`.

    Returns
    -------
    Path
        The shared library inside the cache folder.
    """
    objs = [compile_object(s, target="host", include_dirs=include_dirs, defines=defines,
                           extra_flags=("-fPIC",), warnings=warnings) for s in sources]
    out_dir = cache_dir() / "shared" / _digest([o.read_bytes() for o in objs] + [name.encode()])
    lib = out_dir / f"lib{name}.so"
    if lib.exists():
        return lib
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out_dir) as tmp:
        tmp_lib = Path(tmp) / lib.name
        subprocess.run([HOST_CC, "-shared", *map(str, objs), "-o", str(tmp_lib)], check=True,
                       capture_output=True, text=True)
        os.replace(tmp_lib, lib)
    return lib


def undefined_symbols(obj: str | Path, nm: str = "nm") -> list[str]:
    """Undefined symbols of an object file (``nm -u``), sorted.

    Parameters
    ----------
    obj : str or Path
        Object file.
    nm : str
        ``nm`` for host objects, ``ARM_NM`` for ARM objects.

    Returns
    -------
    list of str
    """
    res = subprocess.run([nm, "-u", str(obj)], check=True, capture_output=True, text=True)
    return sorted(line.split()[-1] for line in res.stdout.splitlines() if line.strip())
