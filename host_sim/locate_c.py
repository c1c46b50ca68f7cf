"""The generated localisation unit (arva_es_locate.c) behind the same small interface as the
numpy reference (host_sim/locate_ref.py): ``init``, ``push``, ``step``, ``state``.

:class:`LocateSIL` calls the host build through the SIL extension (host_sim/sil.py builds
the whole library); :class:`LocatePIL` runs the Cortex-M4F build under unicorn through the
harness ``firmware/target/locate_pil.c`` and counts the instructions of every call.
"""

from __future__ import annotations

import numpy as np

from arva_es.codegen import locate as spec
from arva_es.codegen.generator import generate_sources
from arva_es.firmware.build import build_image
from arva_es.firmware.emulator import CortexM4Emulator, EmulationError

from .sil import load_library

ESTIMATE_DTYPE = spec.ESTIMATE_DTYPE
#: Target harness and the functions the emulator calls (kept by the linker).
PIL_HARNESS = "locate_pil.c"
PIL_ENTRY_POINTS = ("pil_locate_init", "pil_locate_push", "pil_locate_step")


class LocateSIL:
    """The host build of the unit (cffi); the state lives in a numpy record."""

    name = "sil"

    def __init__(self, design, cache_dir=None):
        module = load_library(design, cache_dir)
        self.ffi, self.lib = module.ffi, module.lib
        self.dtype = spec.state_dtype(design.config)
        for c_name, dtype in (("arva_es_locate_state_t", self.dtype),
                              ("arva_es_locate_estimate_t", ESTIMATE_DTYPE)):
            if self.ffi.sizeof(c_name) != dtype.itemsize:
                raise RuntimeError(f"{c_name} is {self.ffi.sizeof(c_name)} bytes in C, "
                                   f"{dtype.itemsize} in codegen/locate.py")
        self._state = np.zeros(1, self.dtype)
        self._sp = self.ffi.from_buffer("arva_es_locate_state_t *", self._state,
                                        require_writable=True)
        self._pos = np.zeros(3, np.float32)
        self._posp = self.ffi.from_buffer("float *", self._pos)
        self.init()

    def init(self) -> None:
        self.lib.arva_es_locate_init(self._sp)

    def state(self) -> np.ndarray:
        return self._state.reshape(()).copy()

    def push(self, pos_ned, field) -> int:
        self._pos[:] = np.asarray(pos_ned, dtype=np.float32)
        return int(self.lib.arva_es_locate_push(self._sp, self._posp, float(np.float32(field))))

    def step(self, estimate: np.ndarray) -> int:
        """One work call; ``estimate`` is a 0-d ESTIMATE_DTYPE array written in place."""
        buf = estimate.reshape(1)
        return int(self.lib.arva_es_locate_step(
            self._sp, self.ffi.from_buffer("arva_es_locate_estimate_t *", buf,
                                           require_writable=True)))


def build_pil_image(design, opt: str = "O2", sources=None):
    """The Cortex-M4F image of the library with the localisation harness."""
    return build_image(generate_sources(design) if sources is None else sources, opt=opt,
                       harness=PIL_HARNESS, keep=PIL_ENTRY_POINTS)


class LocatePIL:
    """The Cortex-M4F build of the unit under unicorn; ``last_instructions`` is the cost of
    the last push or step call (including the harness wrapper's few instructions)."""

    name = "pil"

    def __init__(self, design, opt: str = "O2", sources=None):
        self.image = build_pil_image(design, opt=opt, sources=sources)
        self._emu = CortexM4Emulator(self.image.elf, count_instructions=True)
        self.dtype = spec.state_dtype(design.config)
        sym = {n: self._emu.symbol(n) for n in ("pil_locate_state", "pil_locate_estimate",
                                                "pil_locate_pos", "pil_locate_field")}
        for n, dt in (("pil_locate_state", self.dtype), ("pil_locate_estimate", ESTIMATE_DTYPE)):
            if sym[n].size != dt.itemsize:
                raise EmulationError(f"{n} is {sym[n].size} bytes in the ARM image, "
                                     f"{dt.itemsize} in codegen/locate.py")
        self._addr = {n: s.address for n, s in sym.items()}
        self.last_instructions = 0
        self.init()

    def _call(self, fn: str) -> int:
        r = self._emu.call(fn)
        self.last_instructions = self._emu.last_instructions
        return int(r)

    def init(self) -> None:
        self._call("pil_locate_init")

    def state(self) -> np.ndarray:
        raw = self._emu.read(self._addr["pil_locate_state"], self.dtype.itemsize)
        return np.frombuffer(raw, dtype=self.dtype).reshape(()).copy()

    def push(self, pos_ned, field) -> int:
        self._emu.write(self._addr["pil_locate_pos"], np.asarray(pos_ned, np.float32).tobytes())
        self._emu.write(self._addr["pil_locate_field"], np.float32(field).tobytes())
        return self._call("pil_locate_push")

    def step(self, estimate: np.ndarray) -> int:
        addr = self._addr["pil_locate_estimate"]
        self._emu.write(addr, np.ascontiguousarray(estimate).tobytes())
        bits = self._call("pil_locate_step")
        estimate[...] = np.frombuffer(self._emu.read(addr, ESTIMATE_DTYPE.itemsize),
                                      dtype=ESTIMATE_DTYPE).reshape(())
        return bits
