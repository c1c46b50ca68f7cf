"""ARM build of the generated controller into a content-addressed cache folder.

One image per (sources, optimisation level, real type): the generated library, the startup
code and the replay harness of ``firmware/target/``, linked for the STM32F405 of QEMU's
``netduinoplus2``.  The same ELF is run by unicorn (functions called directly, see
:mod:`firmware.emulator`) and by QEMU (from the reset vector, :mod:`firmware.qemu_replay`),
so both emulators execute identical code.  Nothing here is committed: artefacts live under
``$ARVA_ES_CACHE`` (default ``~/.cache/arva-es``), keyed by a hash of everything that goes
into them, and are built in a temporary folder that is renamed into place when complete.
"""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from arva_es.build_cache import cached_build, digest
from arva_es.codegen.generator import generate_sources
from arva_es.errors import ToolMissing
from arva_es.codegen.toolchain import (ARM_ARCH_FLAGS, ARM_CC, ARM_OPT_LEVELS, FP_FLAGS,
                               WARNING_FLAGS)

#: Where the startup code, linker script and harnesses live.
TARGET_DIR = Path(__file__).resolve().parent / "target"
LINKER_SCRIPT = "stm32f405.ld"
STARTUP = "startup.c"
REPLAY_HARNESS = "pil_replay.c"
TARGET_FILES = (LINKER_SCRIPT, STARTUP, REPLAY_HARNESS, "semihosting.h")

#: Optimisation levels the toolkit builds and measures, without the dash ("O2", "Os").
OPT_LEVELS = tuple(o.lstrip("-") for o in ARM_OPT_LEVELS)
#: Arithmetic types of the library (``-DARVA_ES_REAL=...``); float is what is flown.
REAL_TYPES = ("float", "double")

#: Flags of a build that lets gcc fuse multiply-adds (GNU C mode, contraction on).  Only
#: used to show that the bit-for-bit comparison catches a wrong build.
FUSING_STANDARD_FLAGS = ("-std=gnu99", "-ffp-contract=fast", "-fno-math-errno")


class FirmwareBuildError(RuntimeError):
    """The compiler or linker rejected the sources; the message carries its output."""


@dataclass(frozen=True)
class FirmwareImage:
    """A linked Cortex-M4F image and the per-object artefacts the metrics read."""

    directory: Path
    elf: Path
    library_objects: tuple[Path, ...]
    stack_usage: tuple[Path, ...]   # .su files of the library objects
    call_graphs: tuple[Path, ...]   # .ci files of the library objects
    opt: str
    real: str


def find_tool(name: str) -> str:
    """Absolute path of an external tool, or :class:`arva_es.errors.ToolMissing` with an install hint."""
    path = shutil.which(name)
    if path is None:
        raise ToolMissing(
            f"{name} not found on PATH; install it with: apt-get install -y "
            "--no-install-recommends gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm")
    return path


def compile_flags(opt: str, real: str, fuse_multiply_add: bool = False) -> list[str]:
    """Compiler flags of one build (the CPU flags, the C standard flags, level and real type)."""
    if opt not in OPT_LEVELS:
        raise ValueError(f"optimisation level {opt!r} is not one of {OPT_LEVELS}")
    if real not in REAL_TYPES:
        raise ValueError(f"real type {real!r} is not one of {REAL_TYPES}")
    std = FUSING_STANDARD_FLAGS if fuse_multiply_add else FP_FLAGS
    flags = [*ARM_ARCH_FLAGS, *std, f"-{opt}", "-ffunction-sections", "-fdata-sections",
             "-ffreestanding"]
    if real == "float":
        flags += WARNING_FLAGS      # the flown build is warning-free, warnings are errors
    else:                           # float <-> double conversions warn by design here
        flags += ["-Wall", "-Wextra", f"-DARVA_ES_REAL={real}"]
    return flags


def _compiler_identity(gcc: str) -> str:
    return subprocess.run([gcc, "--version"], capture_output=True, text=True, check=True).stdout


def _run(cmd: Sequence[str], cwd: Path) -> None:
    proc = subprocess.run(list(cmd), cwd=cwd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise FirmwareBuildError(f"{' '.join(cmd)}\n{proc.stdout}{proc.stderr}")


def build_image(sources: Mapping[str, str], *, opt: str = "O2", real: str = "float",
                harness: str | None = REPLAY_HARNESS,
                fuse_multiply_add: bool = False,
                keep: Sequence[str] = ()) -> FirmwareImage:
    """Compile and link a Cortex-M4F image, or return the cached one.

    Parameters
    ----------
    sources : mapping of str to str
        File name -> text of the library (``.c`` files are compiled, the rest are headers),
        e.g. :func:`codegen.generator.generate_sources`.
    opt : {"O2", "Os"}
        Optimisation level.
    real : {"float", "double"}
        ``arva_es_real_t`` of the build; ``double`` is for the cost comparison only.
    harness : str or None
        Target-side harness of ``firmware/target/`` that provides ``main``; None when
        ``sources`` brings its own.
    fuse_multiply_add : bool
        Build in GNU C mode with contraction on (a deliberately wrong build, for tests).
    keep : sequence of str
        Functions to keep in the image although nothing in it calls them (GC roots), so
        that the emulator can call them directly.

    Returns
    -------
    FirmwareImage
    """
    gcc = find_tool(ARM_CC)
    cflags = compile_flags(opt, real, fuse_multiply_add)
    target = [STARTUP] + ([harness] if harness else [])
    target_texts = {name: (TARGET_DIR / name).read_text() for name in TARGET_FILES}
    if harness and harness not in target_texts:
        target_texts[harness] = (TARGET_DIR / harness).read_text()

    key = digest(_compiler_identity(gcc), repr(cflags), repr(target), repr(sorted(keep)),
                 *[part for name, text in sorted({**{f"lib/{k}": v for k, v in sources.items()},
                                                   **{f"target/{k}": v for k, v in target_texts.items()}}.items())
                   for part in (name, text)])
    library = sorted(n for n in sources if n.endswith(".c"))

    def build(work: Path) -> None:
        for name, text in {**sources, **target_texts}.items():
            (work / name).write_text(text)
        objects = []
        for name in library:
            obj = f"{Path(name).stem}.o"
            _run([gcc, *cflags, "-fstack-usage", "-fcallgraph-info=su", "-c", name, "-o", obj],
                 work)
            objects.append(obj)
        for name in target:
            obj = f"target_{Path(name).stem}.o"
            _run([gcc, *cflags, "-I.", "-c", name, "-o", obj], work)
            objects.append(obj)
        _run([gcc, *ARM_ARCH_FLAGS, "-nostartfiles", "-T", LINKER_SCRIPT,
              "-Wl,--gc-sections", "-Wl,-Map=image.map",
              *[f"-Wl,--undefined={name}" for name in sorted(keep)], *objects,
              # the double build's sqrt is newlib's (no double FPU); the float build uses none
              *(["-lm"] if real != "float" else []), "-lgcc",
              "-o", "image.elf"], work)

    d = cached_build("firmware", f"{opt}-{real}-{key}", build)
    stems = [Path(n).stem for n in library]
    return FirmwareImage(directory=d, elf=d / "image.elf",
                         library_objects=tuple(d / f"{s}.o" for s in stems),
                         stack_usage=tuple(d / f"{s}.su" for s in stems),
                         call_graphs=tuple(d / f"{s}.ci" for s in stems),
                         opt=opt, real=real)


def build_design_image(design, opt: str = "O2", real: str = "float",
                       fuse_multiply_add: bool = False) -> FirmwareImage:
    """:func:`build_image` of the design's generated library with the replay harness."""
    return build_image(generate_sources(design), opt=opt, real=real,
                       fuse_multiply_add=fuse_multiply_add)
