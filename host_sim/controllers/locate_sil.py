"""The host build of the localisation unit (arva_es_locate.c, through the SIL extension that
host_sim/controllers/sil.py builds for the whole library) behind the interface the numpy reference
(host_sim/controllers/locate_ref.py) and the Cortex-M4F build (firmware/locate_pil.py) share:
``init``, ``push``, ``step``, ``state``.
"""

from __future__ import annotations

import numpy as np

from arva_es.codegen import locate as spec
from .sil import load_library

ESTIMATE_DTYPE = spec.ESTIMATE_DTYPE


class LocateSIL:
    """The host build of the unit (cffi); the state lives in a numpy record."""

    name = "sil"

    def __init__(self, design, cache_dir=None, module=None):
        if module is None:      # else an extension of the same cdef built by other means
            module = load_library(design, cache_dir)   # (e.g. with PX4's flags)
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


class LocateTracksSIL:
    """The host build of the tracks (cffi); the state lives in a numpy record."""

    name = "sil"

    def __init__(self, design, cache_dir=None, module=None):
        if module is None:
            module = load_library(design, cache_dir)
        self.ffi, self.lib = module.ffi, module.lib
        self.dtype = spec.tracks_dtype(design.config)
        if self.ffi.sizeof("arva_es_locate_tracks_t") != self.dtype.itemsize:
            raise RuntimeError(f"arva_es_locate_tracks_t is {self.ffi.sizeof('arva_es_locate_tracks_t')} "
                               f"bytes in C, {self.dtype.itemsize} in codegen/locate.py")
        self._state = np.zeros(1, self.dtype)
        self._tp = self.ffi.from_buffer("arva_es_locate_tracks_t *", self._state, require_writable=True)
        self._pos = np.zeros(3, np.float32)
        self._posp = self.ffi.from_buffer("float *", self._pos)
        self.init()

    def init(self) -> None:
        self.lib.arva_es_locate_tracks_init(self._tp)

    def state(self) -> np.ndarray:
        return self._state.reshape(()).copy()

    def push(self, pos_ned, field, track: int, flags: int) -> int:
        self._pos[:] = np.asarray(pos_ned, dtype=np.float32)
        return int(self.lib.arva_es_locate_tracks_push(self._tp, self._posp, float(np.float32(field)),
                                                       int(track), int(flags)))

    def step(self) -> int:
        return int(self.lib.arva_es_locate_tracks_step(self._tp))
