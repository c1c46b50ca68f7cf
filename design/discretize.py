"""Discretisation by the methods the paper names: ZOH for plants, Tustin for the rest.

Thin wrappers over python-control so that every caller states the method explicitly.
"""

from __future__ import annotations

import control
import numpy as np


def zoh(a: np.ndarray, b: np.ndarray, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation of ``x' = A x + B u`` with period ``ts``."""
    sys = control.ss(a, b, np.eye(a.shape[0]), np.zeros((a.shape[0], b.shape[1])))
    d = control.sample_system(sys, ts, method="zoh")
    return np.asarray(d.A), np.asarray(d.B)


def tustin(a: np.ndarray, b: np.ndarray, ts: float, prewarp_rad_s: float | None = None
           ) -> tuple[np.ndarray, np.ndarray]:
    """Tustin (bilinear) discretisation, optionally prewarped so that ``prewarp_rad_s`` maps exactly.

    Only the state recursion ``x+ = Ad x + Bd u`` is returned: the internal model's state is
    the controller state itself, so its output map is not needed.
    """
    n = a.shape[0]
    sys = control.ss(a, b, np.eye(n), np.zeros((n, b.shape[1])))
    d = control.sample_system(sys, ts, method="tustin", prewarp_frequency=prewarp_rad_s)
    return np.asarray(d.A), np.asarray(d.B)


def first_order_tustin(tau_s: float, ts: float) -> tuple[float, float]:
    """Tustin discretisation of ``1/(tau s + 1)``: ``out_k = a out_{k-1} + b (u_k + u_{k-1})``.

    In closed form, ``a = (2 tau - T) / (2 tau + T)`` and ``b = T / (2 tau + T)``: with
    s = (2/T)(z - 1)/(z + 1) the lag becomes T (z + 1) / ((2 tau + T) z - (2 tau - T)).  Read
    off python-control's transfer function instead, b carried a relative error of up to
    2e-11 for a long time constant (lambda = 1000 s at 100 Hz) - noise in a printed constant.

    Returns
    -------
    a, b : float
        Pole and input coefficient.
    """
    den = 2.0 * tau_s + ts
    return (2.0 * tau_s - ts) / den, ts / den
