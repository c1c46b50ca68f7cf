"""Processor-in-the-loop: the generated library built for the Cortex-M4F, run in-process by
unicorn, behind the same interface as the MIL and SIL controllers of host_sim
(:class:`~arva_es.host_sim.controllers.protocol.Controller`, duck-typed: firmware does not import
host_sim).

Every tick writes the input record into the image's ``pil_input`` buffer, calls the ARM
``arva_es_tick`` on the image's ``pil_state`` and reads ``pil_output`` back, so the closed
loop (host_sim/loops/closed_loop.py) flies the very instructions the flight controller would run.
It lives next to the ARM build because the firmware metrics replay recorded inputs with it.
"""

from __future__ import annotations

import numpy as np

from arva_es.codegen.layout import INPUT_DTYPE, OUTPUT_DTYPE, STATE_DTYPE

from .build import build_design_image, build_image
from .emulator import CortexM4Emulator, EmulationError


class PILController:
    """The ARM build of the design's generated library under unicorn.

    Parameters
    ----------
    design : design.Design
    opt : {"O2", "Os"}
        Optimisation level of the ARM build.
    count_instructions : bool
        Count the instructions of every ``arva_es_tick`` call (``last_instructions``).
    real : {"float", "double"}
        ``arva_es_real_t`` of the build (double: cost comparison only, not bit-exact).
    sources : dict of str to str, optional
        The generated library to build (default: ``codegen.generator.generate_sources``
        of ``design``); pass it to build several variants from one generation.
    """

    name = "pil"

    def __init__(self, design, opt: str = "O2", count_instructions: bool = False,
                 real: str = "float", sources: dict[str, str] | None = None):
        self.image = (build_design_image(design, opt=opt, real=real) if sources is None else
                      build_image(sources, opt=opt, real=real))
        self._emu = CortexM4Emulator(self.image.elf, count_instructions=count_instructions)
        self.real = real
        # The double build keeps the float interface structs but widens the state.
        self._state = self._buffer("pil_state", STATE_DTYPE if real == "float" else None)
        self._input = self._buffer("pil_input", INPUT_DTYPE)
        self._output = self._buffer("pil_output", OUTPUT_DTYPE)
        self.last_instructions = 0
        self.reset()

    def _buffer(self, name: str, dtype: np.dtype | None) -> int:
        sym = self._emu.symbol(name)
        if dtype is not None and (sym.size % dtype.itemsize != 0 or sym.size == 0):
            raise EmulationError(f"{name} of the ARM image is {sym.size} bytes, not a multiple of "
                                 f"the {dtype.itemsize}-byte record of codegen/layout.py: "
                                 "the generated struct and the record layout disagree")
        return sym.address

    def reset(self) -> None:
        """``arva_es_init`` on the emulated state (every word zero, mode STRIP)."""
        self._emu.call("arva_es_init", self._state)

    def tick(self, inp: np.ndarray) -> np.ndarray:
        """One call of the ARM ``arva_es_tick``; returns the output record (a copy)."""
        rec = np.asarray(inp, dtype=INPUT_DTYPE)
        if rec.size != 1:
            raise ValueError(f"tick takes one input record, got {rec.size}")
        self._emu.write(self._input, rec.tobytes())
        self._emu.call("arva_es_tick", self._state, self._input, self._output)
        self.last_instructions = self._emu.last_instructions
        raw = self._emu.read(self._output, OUTPUT_DTYPE.itemsize)
        return np.frombuffer(raw, dtype=OUTPUT_DTYPE).reshape(()).copy()

    def state(self) -> np.ndarray:
        """A copy of the emulated state as a 0-d STATE_DTYPE array (float build only)."""
        if self.real != "float":
            raise TypeError("the state of a double build does not have the STATE_DTYPE layout")
        raw = self._emu.read(self._state, STATE_DTYPE.itemsize)
        return np.frombuffer(raw, dtype=STATE_DTYPE).reshape(()).copy()
