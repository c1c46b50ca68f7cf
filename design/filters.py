"""First-order Tustin low-pass filters: the alpha filter and the ARVA filter.

The firmware runs them in error form (``e = u - out``, see firmware/CONTROLLER.md); this
module gives the coefficients and a float64 reference recursion for the tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .discretize import first_order_tustin


@dataclass(frozen=True)
class FirstOrderTustin:
    """``1/(tau s + 1)`` by Tustin at period ``ts``: ``out_k = a out_{k-1} + b (u_k + u_{k-1})``."""

    tau_s: float
    ts: float
    a: float
    b: float

    @property
    def c(self) -> float:
        """Input-difference gain of the error form, ``1 - b``."""
        return 1.0 - self.b

    @property
    def dc_gain(self) -> float:
        return 2.0 * self.b / (1.0 - self.a)


def first_order_lowpass(tau_s: float, ts: float) -> FirstOrderTustin:
    """Design a first-order Tustin low-pass with time constant ``tau_s`` at period ``ts``."""
    a, b = first_order_tustin(tau_s, ts)
    return FirstOrderTustin(tau_s=float(tau_s), ts=float(ts), a=a, b=b)


def lowpass_from_cutoff(cutoff_hz: float, ts: float) -> FirstOrderTustin:
    """Low-pass with -3 dB at ``cutoff_hz`` in continuous time (tau = 1 / (2 pi f_c))."""
    return first_order_lowpass(1.0 / (2.0 * math.pi * cutoff_hz), ts)
