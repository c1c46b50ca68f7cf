"""The ARVA transmitter's dipole field (paper eqs. ARVAMagnField, Hmodideal, output).

Vectorised numpy; used by the design (to locate p*) and by the host simulator (to make the
receiver's measurement), so the map the ES minimises is defined once.
"""

from __future__ import annotations

import numpy as np


def dipole_field(p: np.ndarray, moment_dir: np.ndarray) -> np.ndarray:
    """Field h at offset ``p`` (receiver minus transmitter, any frame, ... x 3) of a unit dipole.

    ``h = A(p) m / (4 pi |p|^5)`` with ``A(p) = 3 p p^T - |p|^2 I`` and ``m`` the dipole
    direction (``R_t e1``) in the same frame as ``p``.
    """
    p = np.asarray(p, dtype=float)
    m = np.asarray(moment_dir, dtype=float)
    r2 = np.sum(p * p, axis=-1, keepdims=True)
    pm = np.sum(p * m, axis=-1, keepdims=True)
    return (3.0 * pm * p - r2 * m) / (4.0 * np.pi * r2**2.5)


def field_magnitude(p: np.ndarray, moment_dir: np.ndarray) -> np.ndarray:
    """Closed-form ``|h|`` (eq. Hmodideal): ``sqrt(1 + 3 (p.m)^2/|p|^2) / (4 pi |p|^3)``."""
    p = np.asarray(p, dtype=float)
    r2 = np.sum(p * p, axis=-1)
    pm = p @ np.asarray(moment_dir, dtype=float)
    return np.sqrt(1.0 + 3.0 * pm**2 / r2) / (4.0 * np.pi * r2**1.5)


def conditioned(h_abs: np.ndarray) -> np.ndarray:
    """The measurement conditioning of the paper, ``y = 1 / cbrt(|h|)``."""
    return 1.0 / np.cbrt(np.asarray(h_abs, dtype=float))
