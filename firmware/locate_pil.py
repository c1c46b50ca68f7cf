"""The Cortex-M4F build of the localisation unit under unicorn, behind the interface of the
numpy reference (host_sim/controllers/locate_ref.py): ``init``, ``push``, ``step``, ``state``.

The harness ``firmware/target/locate_pil.c`` keeps the state, the estimate and the push
arguments in globals; the emulator writes them and calls its argument-less wrappers, counting
the instructions of every call (``last_instructions``).
"""

from __future__ import annotations

import numpy as np

from arva_es.codegen import locate as spec
from arva_es.codegen.generator import generate_sources

from .build import build_image
from .emulator import CortexM4Emulator, EmulationError

ESTIMATE_DTYPE = spec.ESTIMATE_DTYPE
#: Target harness and the functions the emulator calls (kept by the linker).
PIL_HARNESS = "locate_pil.c"
PIL_ENTRY_POINTS = ("pil_locate_init", "pil_locate_push", "pil_locate_step",
                    "pil_tracks_init", "pil_tracks_push", "pil_tracks_step")


def build_pil_image(design, opt: str = "O2", sources=None):
    """The Cortex-M4F image of the library with the localisation harness."""
    return build_image(generate_sources(design) if sources is None else sources, opt=opt,
                       harness=PIL_HARNESS, keep=PIL_ENTRY_POINTS)


class _EmulatedUnit:
    """What both harness interfaces share: the emulator over an image, the harness globals'
    addresses (the state's and the estimate's sizes checked against codegen/locate.py),
    the counted call and the state read; ``prefix`` names the harness wrappers."""

    name = "pil"
    prefix = ""

    def _bind(self, image, dtype, names, sized) -> None:
        self.image, self.dtype = image, dtype
        self._emu = CortexM4Emulator(image.elf, count_instructions=True)
        sym = {n: self._emu.symbol(n) for n in names}
        for n, dt in sized:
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

    def _write_sample(self, pos_ned, field) -> None:
        self._emu.write(self._addr["pil_locate_pos"], np.asarray(pos_ned, np.float32).tobytes())
        self._emu.write(self._addr["pil_locate_field"], np.float32(field).tobytes())

    def init(self) -> None:
        self._call(f"{self.prefix}_init")

    def state(self) -> np.ndarray:
        raw = self._emu.read(self._addr[f"{self.prefix}_state"], self.dtype.itemsize)
        return np.frombuffer(raw, dtype=self.dtype).reshape(()).copy()


class LocatePIL(_EmulatedUnit):
    """The Cortex-M4F build of the unit under unicorn; ``last_instructions`` is the cost of
    the last push or step call (including the harness wrapper's few instructions)."""

    prefix = "pil_locate"

    def __init__(self, design, opt: str = "O2", sources=None):
        dtype = spec.state_dtype(design.config)
        self._bind(build_pil_image(design, opt=opt, sources=sources), dtype,
                   ("pil_locate_state", "pil_locate_estimate", "pil_locate_pos", "pil_locate_field"),
                   (("pil_locate_state", dtype), ("pil_locate_estimate", ESTIMATE_DTYPE)))

    def push(self, pos_ned, field) -> int:
        self._write_sample(pos_ned, field)
        return self._call("pil_locate_push")

    def step(self, estimate: np.ndarray) -> int:
        addr = self._addr["pil_locate_estimate"]
        self._emu.write(addr, np.ascontiguousarray(estimate).tobytes())
        bits = self._call("pil_locate_step")
        estimate[...] = np.frombuffer(self._emu.read(addr, ESTIMATE_DTYPE.itemsize),
                                      dtype=ESTIMATE_DTYPE).reshape(())
        return bits


class LocateTracksPIL(_EmulatedUnit):
    """The Cortex-M4F build of the tracks under unicorn (interface of
    host_sim/controllers/locate_tracks_ref.py); ``last_instructions`` as :class:`LocatePIL`."""

    prefix = "pil_tracks"

    def __init__(self, design, opt: str = "O2", sources=None, image=None):
        dtype = spec.tracks_dtype(design.config)
        self._bind(build_pil_image(design, opt=opt, sources=sources) if image is None else image, dtype,
                   ("pil_tracks_state", "pil_locate_pos", "pil_locate_field", "pil_tracks_track",
                    "pil_tracks_flags"),
                   (("pil_tracks_state", dtype),))

    def push(self, pos_ned, field, track: int, flags: int) -> int:
        self._write_sample(pos_ned, field)
        self._emu.write(self._addr["pil_tracks_track"], np.int32(track).tobytes())
        self._emu.write(self._addr["pil_tracks_flags"], np.uint32(flags).tobytes())
        return self._call("pil_tracks_push")

    def step(self) -> int:
        return self._call("pil_tracks_step")
