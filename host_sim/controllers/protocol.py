"""The one interface every controller implementation offers the simulator: MIL, SIL and PIL.

Inputs, outputs and state are numpy structured records whose byte layout equals the C
structs of the generated library (built from codegen/layout.py, all fields 4 bytes wide, no
padding), so that the state of any implementation can be compared word for word
(firmware/CONTROLLER.md, "State layout").
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

# The records and status bits are the C interface, declared with the structs (re-exported).
from arva_es.codegen.layout import (  # noqa: F401
    INPUT_DTYPE, MODE_DIG, MODE_HOLD, MODE_SEEK, MODE_STRIP, OUTPUT_DTYPE, STATE_DTYPE, STATUS_ARVA_ACCEPTED,
    STATUS_ARVA_FAINT, STATUS_ARVA_PENDING, STATUS_ARVA_REJECTED, STATUS_ES_RAN, STATUS_INPUT_INVALID,
    STATUS_MODE_SHIFT, STATUS_SAT_SHIFT, STATUS_GROUP_SHIFT, STATUS_REF_INVALID, STATUS_ARVA_GATED,
    STATUS_DIG_OVER, STATUS_DIG_REFUSED, STATUS_APERTURE, STATUS_NAV_RESET, STATUS_NAV_STEP, STATUS_BLIND,
    GROUP_POSITION, GROUP_VELOCITY,
    GROUP_ANGLE, GROUP_RATE, GROUP_NAV, GROUP_ALL)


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
