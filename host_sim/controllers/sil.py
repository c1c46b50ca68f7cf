"""Software-in-the-loop: the generated C library compiled for the host, as a Controller.

The library is generated from the design (``codegen.generator.generate_sources``), compiled with
the project's host flags (``codegen.toolchain``: strict C99, no contraction, no errno) and
wrapped with cffi.  The build is cached under ``$ARVA_ES_CACHE/sil/<key>``, the key hashing
the configuration, the generated sources, the flags and the Python/cffi ABI; it is built in
a temporary folder and renamed into place, so concurrent processes never see half a build.
The C structs live in numpy records (``ffi.from_buffer``), so a tick costs one C call plus
two pointer casts.
"""

from __future__ import annotations

import re
import sys
import sysconfig
from pathlib import Path

import cffi
import numpy as np

from arva_es.build_cache import cached_build, compile_cffi, digest, load_extension
from arva_es.codegen import toolchain
from arva_es.codegen.layout import C_TYPES, INPUT_FIELDS, OUTPUT_FIELDS, STATE_FIELDS
from arva_es.codegen.generator import generate_sources

from .protocol import INPUT_DTYPE, OUTPUT_DTYPE, STATE_DTYPE

#: The float build's C type of each field kind (``real`` is float there).
_C_TYPES = {**C_TYPES, "real": "float"}


def _struct_cdef(c_name: str, fields) -> str:
    """cffi declaration of one library struct, from the one layout the templates also use."""
    lines = [f"    {_C_TYPES[f.kind]} {f.declarator};" for f in fields]
    return "typedef struct {\n" + "\n".join(lines) + f"\n}} {c_name};\n"


#: A function declaration of the generated headers (return type, name, parameters).
_PROTOTYPE = re.compile(r"^(?:void|float|int32_t|uint32_t|arva_es_real_t) arva_es_\w+\([^;{]*\);",
                        re.M)


def cdef(sources: dict[str, str]) -> str:
    """The cffi declarations of the library: the structs from codegen/layout.py and every
    function as the generated headers declare it (float build), so that nothing is
    declared twice."""
    structs = (_struct_cdef("arva_es_input_t", INPUT_FIELDS)
               + _struct_cdef("arva_es_output_t", OUTPUT_FIELDS)
               + _struct_cdef("arva_es_state_t", STATE_FIELDS))
    functions = [" ".join(m.group(0).split()).replace("arva_es_real_t", "float")
                 for header in ("arva_es_math.h", "arva_es.h")
                 for m in _PROTOTYPE.finditer(sources[header])]
    return structs + "\n".join(functions) + "\n"


def locate_cdef(sources: dict[str, str]) -> str:
    """The cffi declarations of the localisation unit (arva_es_locate.h): its structs opaque
    (cffi takes their size from the compiler; host_sim/controllers/locate_sil.py checks it against
    codegen/locate.py), its functions as the header declares them."""
    functions = [" ".join(m.group(0).split())
                 for m in _PROTOTYPE.finditer(sources["arva_es_locate.h"])]
    return ("typedef struct { ...; } arva_es_locate_state_t;\n"
            "typedef struct { ...; } arva_es_locate_estimate_t;\n"
            "typedef struct { ...; } arva_es_locate_tracks_t;\n" + "\n".join(functions) + "\n")


#: The C files of the library that are compiled (headers are found through the include path).
_C_FILES = ("arva_es.c", "arva_es_math.c", "arva_es_locate.c")


def _build_key(design, sources: dict[str, str]) -> str:
    parts = [design.config_hash, toolchain.HOST_CC, " ".join(toolchain.HOST_CFLAGS),
             cdef(sources) + locate_cdef(sources),
             cffi.__version__, sys.version, sysconfig.get_config_var("EXT_SUFFIX") or ""]
    return digest(*parts, *(f"{name}\0{text}" for name, text in sorted(sources.items())),
                  length=20)


def _module_name(key: str) -> str:
    return f"_arva_es_sil_{key}"


def compile_library_objects(sources: dict[str, str], build_dir: Path) -> tuple[Path, list[str]]:
    """Write the generated ``sources`` to ``build_dir/src`` and compile the library's objects
    with the host flags (position independent); returns ``(include folder, object paths)``."""
    src = build_dir / "src"
    src.mkdir()
    for name, text in sources.items():
        (src / name).write_text(text, encoding="utf-8")
    objects = []
    for c_file in _C_FILES:
        obj = toolchain.compile_object(src / c_file, target="host", extra_flags=("-fPIC",),
                                       out_dir=build_dir)
        objects.append(str(obj))
    return src, objects


def _compile(sources: dict[str, str], build_dir: Path, module_name: str) -> Path:
    """Compile and link the extension of the generated ``sources`` in ``build_dir``."""
    src, objects = compile_library_objects(sources, build_dir)
    return compile_cffi(build_dir, module_name, cdef(sources) + locate_cdef(sources),
                        '#include "arva_es.h"\n#include "arva_es_locate.h"\n',
                        include_dirs=[str(src)], extra_objects=objects)


def build_library(design, cache_dir: str | Path | None = None) -> Path:
    """Build (or find in the cache) the cffi extension of the design's generated library.

    Parameters
    ----------
    design : design.Design
        Must pass its checks (the generator refuses an invalid design).
    cache_dir : path, optional
        Root of the cache (default :func:`arva_es.build_cache.cache_root`).

    Returns
    -------
    Path
        The extension module file.
    """
    sources = generate_sources(design)
    key = _build_key(design, sources)
    name = _module_name(key)
    folder = cached_build("sil", key, lambda d: _compile(sources, d, name), root=cache_dir)
    return sorted(folder.glob(name + "*"))[0]


def load_library(design, cache_dir: str | Path | None = None):
    """The compiled extension module (``.ffi``, ``.lib``) of the design, built if needed."""
    path = build_library(design, cache_dir)
    return load_extension(path.parent, path.name.split(".")[0])


class SILController:
    """The generated C library on the host, called through cffi.

    Parameters
    ----------
    design : design.Design
    cache_dir : path, optional
        Build cache root (default ``$ARVA_ES_CACHE`` or ``~/.cache/arva-es``).
    module : module, optional
        An extension built from the same :data:`CDEF` by other means (e.g. the library
        compiled with PX4's flags); default: this design's host build.
    """

    name = "sil"

    def __init__(self, design, cache_dir: str | Path | None = None, module=None):
        if module is None:
            module = load_library(design, cache_dir)
        self.ffi, self.lib = module.ffi, module.lib
        self._state = np.zeros(1, STATE_DTYPE)
        self._sp = self.ffi.from_buffer("arva_es_state_t *", self._state, require_writable=True)
        self._in = np.zeros(1, INPUT_DTYPE)
        self._inp = self.ffi.from_buffer("arva_es_input_t *", self._in)
        self._in_view = self._in.reshape(())
        self._ref = np.zeros(3, np.float32)
        self._refp = self.ffi.from_buffer("float *", self._ref)
        self._xy = np.zeros(2, np.float32)
        self._xyp = self.ffi.from_buffer("float *", self._xy)
        self._tick = self.lib.arva_es_tick
        self._out_cast = "arva_es_output_t *"
        self.lib.arva_es_init(self._sp)

    # ------------------------------------------------------------------ Controller protocol

    def reset(self) -> None:
        """``arva_es_reset``: every state word zero."""
        self.lib.arva_es_reset(self._sp)

    def tick(self, inp: np.ndarray) -> np.ndarray:
        """One ``arva_es_tick``; returns a fresh 0-d OUTPUT_DTYPE array."""
        self._in_view[...] = inp
        out = np.zeros((), OUTPUT_DTYPE)
        self._tick(self._sp, self._inp, self.ffi.from_buffer(self._out_cast, out))
        return out

    def state(self) -> np.ndarray:
        """A copy of the C state as a 0-d STATE_DTYPE array."""
        return self._state.reshape(()).copy()

    def set_state(self, state: np.ndarray) -> None:
        """Overwrite the C state with a STATE_DTYPE record (tests drive single steps with it)."""
        self._state[...] = np.asarray(state, dtype=STATE_DTYPE).reshape(1)

    # ------------------------------------------------------------------ individual steps

    def arva_sample(self, h) -> int:
        """``arva_es_arva_sample``; returns the status bits it set."""
        return int(self.lib.arva_es_arva_sample(self._sp, float(np.float32(h))))

    def es_step(self) -> int:
        """``arva_es_es_step``; returns the status bits it set."""
        return int(self.lib.arva_es_es_step(self._sp))

    def llc_step(self, inp: np.ndarray, ref_ned) -> tuple[int, np.ndarray]:
        """``arva_es_llc_step`` with an explicit reference; returns (status, 0-d output)."""
        self._in_view[...] = inp
        self._ref[:] = np.asarray(ref_ned, dtype=np.float32)
        out = np.zeros((), OUTPUT_DTYPE)
        st = self.lib.arva_es_llc_step(self._sp, self._inp, self._refp,
                                       self.ffi.from_buffer(self._out_cast, out))
        return int(st), out

    def plane_to_ned(self, xy) -> tuple[np.float32, ...]:
        """``arva_es_plane_to_ned``."""
        self._xy[:] = np.asarray(xy, dtype=np.float32)
        self.lib.arva_es_plane_to_ned(self._xyp, self._refp)
        return tuple(self._ref.copy())

    def ned_to_plane(self, ned) -> tuple[np.float32, ...]:
        """``arva_es_ned_to_plane``."""
        self._ref[:] = np.asarray(ned, dtype=np.float32)
        self.lib.arva_es_ned_to_plane(self._refp, self._xyp)
        return tuple(self._xy.copy())

    def sinf(self, x) -> np.float32:
        return np.float32(self.lib.arva_es_sinf(float(np.float32(x))))

    def cosf(self, x) -> np.float32:
        return np.float32(self.lib.arva_es_cosf(float(np.float32(x))))

    def cbrtf(self, x) -> np.float32:
        return np.float32(self.lib.arva_es_cbrtf(float(np.float32(x))))


__all__ = ["SILController", "build_library", "cdef", "compile_library_objects", "load_library"]
