"""The one place that says how generated C is compiled, for the host and for the Cortex-M4F.

Bit-exactness between the host build, the ARM build and the numpy reference rests on these
flags: strict C99 (GNU modes let gcc fuse ``a*b+c``), no contraction, no errno (so
``__builtin_sqrtf`` is one instruction).  Everything that compiles the generated library
(the tests, the cffi SIL build, the ARM PIL build) imports the flag sets from here.
"""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Sequence
from pathlib import Path

from arva_es.build_cache import cached_build, digest
from arva_es.errors import ToolMissing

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
ARM_LD = "arm-none-eabi-ld"
#: Cortex-M4F with the single-precision FPU, hard-float ABI.
ARM_ARCH_FLAGS: tuple[str, ...] = ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16",
                                   "-mfloat-abi=hard")
#: ARM build without the optimisation level (pick one of ARM_OPT_LEVELS).
ARM_CFLAGS: tuple[str, ...] = ARM_ARCH_FLAGS + FP_FLAGS
#: Optimisation levels the ARM build is tested and measured at.
ARM_OPT_LEVELS: tuple[str, ...] = ("-O2", "-Os")

#: Undefined symbols an object of the library may have: the freestanding part of the C library.
ALLOWED_UNDEFINED: frozenset[str] = frozenset({"memcpy", "memset"})


def compile_object(source: str | Path, *, target: str = "host", opt: str | None = None,
                   include_dirs: Sequence[str | Path] = (), defines: Sequence[str] = (),
                   extra_flags: Sequence[str] = (), warnings: bool = True,
                   out_dir: str | Path | None = None) -> Path:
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
    out_dir : path, optional
        Write the object into this folder, uncached (a build that is itself cached);
        by default it is kept in the ``objects`` folder of :mod:`arva_es.build_cache`.

    Returns
    -------
    Path
        The object file.

    Raises
    ------
    ToolMissing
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
        raise ToolMissing(f"{cc} not found on PATH")
    dirs = [source.parent] + [Path(d).resolve() for d in include_dirs]
    flags += list(WARNING_FLAGS) if warnings else []
    flags += [f"-I{d}" for d in dirs] + [f"-D{d}" for d in defines] + list(extra_flags)
    name = source.stem + ".o"

    def run(folder: Path) -> None:
        subprocess.run([cc, *flags, "-c", str(source), "-o", str(Path(folder) / name)],
                       check=True, capture_output=True, text=True)

    if out_dir is not None:
        run(Path(out_dir))
        return Path(out_dir) / name
    # everything the compile can read: the source and every header of the include folders
    inputs = [cc, " ".join(flags), source.read_bytes()]
    for d in dirs:
        for h in sorted(d.glob("*.h")):
            inputs += [h.name, h.read_bytes()]
    return cached_build("objects", digest(*inputs), run) / name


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
    lib = f"lib{name}.so"

    def link(folder: Path) -> None:
        subprocess.run([HOST_CC, "-shared", *map(str, objs), "-o", str(folder / lib)],
                       check=True, capture_output=True, text=True)

    return cached_build("shared", digest(*[o.read_bytes() for o in objs], name), link) / lib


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
