"""The one interface every controller implementation offers the simulator: MIL, SIL and PIL.

Inputs, outputs and state are numpy structured records whose byte layout equals the C
structs of the generated library (built from codegen/layout.py, all fields 4 bytes wide, no
padding), so that the state of any implementation can be compared word for word
(firmware/CONTROLLER.md, "State layout").
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from arva_es.codegen.layout import INPUT_FIELDS, OUTPUT_FIELDS, STATE_FIELDS, numpy_dtype

INPUT_DTYPE = numpy_dtype(INPUT_FIELDS)
OUTPUT_DTYPE = numpy_dtype(OUTPUT_FIELDS)
STATE_DTYPE = numpy_dtype(STATE_FIELDS)

#: Status bits of the output (firmware/CONTROLLER.md, "Status bits").
STATUS_INPUT_INVALID = 1 << 0
STATUS_ARVA_REJECTED = 1 << 1
STATUS_ARVA_ACCEPTED = 1 << 2
STATUS_ES_RAN = 1 << 3
STATUS_SAT_SHIFT = 4
STATUS_MODE_SHIFT = 8
MODE_WAIT, MODE_SEEK, MODE_HOLD = 0, 1, 2


def word_names(dtype: np.dtype) -> list[str]:
    """Name of every 4-byte word of a record layout, e.g. ``xi_roll[2]``."""
    names = []
    for name in dtype.names:
        sub = dtype.fields[name][0]
        n = int(np.prod(sub.shape)) if sub.shape else 1
        names += [name] if not sub.shape else [f"{name}[{i}]" for i in range(n)]
    return names


class Controller(Protocol):
    """What the closed loop needs from an implementation of the flight controller."""

    name: str

    def reset(self) -> None:
        """Back to the state after ``arva_es_init`` (every state word zero)."""

    def tick(self, inp: np.ndarray) -> np.ndarray:
        """One 250 Hz call of ``arva_es_tick``; ``inp`` is a 0-d INPUT_DTYPE array, returns a
        0-d OUTPUT_DTYPE array (a copy)."""

    def state(self) -> np.ndarray:
        """A copy of the state as a 0-d STATE_DTYPE array."""
