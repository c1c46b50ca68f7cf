"""The float32 math routines of the generated library, in numpy binary32 (CONTROLLER.md, "Math routines").

The generated C carries its own sine, cosine and cube root (no libm); the numpy references
of the controller (:mod:`.mil`) and of the localisation (:mod:`.locate_ref`) both call these,
written operation by operation from the same text, with the constants of
:mod:`arva_es.codegen.mathlib`.
"""

from __future__ import annotations

import numpy as np

from arva_es.codegen import mathlib

f32 = np.float32

_PIO2 = tuple(f32(getattr(mathlib, f"PIO2_{i}")) for i in range(1, 5))
_S1, _S2, _S3 = (f32(mathlib.S1), f32(mathlib.S2), f32(mathlib.S3))
_C1, _C2, _C3 = (f32(mathlib.C1), f32(mathlib.C2), f32(mathlib.C3))
_TWO_OVER_PI = f32(mathlib.TWO_OVER_PI)
_ONE_THIRD = f32(mathlib.ONE_THIRD)
_CBRT_MAGIC = int(mathlib.CBRT_MAGIC)
_CBRT_HALLEY_STEPS = int(mathlib.CBRT_HALLEY_STEPS)
_TWO_POW_31 = f32(mathlib.TWO_POW_31)
_NAN = np.uint32(mathlib.NAN_BITS).view(np.float32)
ZERO, HALF, ONE = f32(0.0), f32(0.5), f32(1.0)
_EXP_MASK = 0x7F800000


def u32(x: np.float32) -> int:
    """Bit pattern of a binary32 value (``memcpy`` into a ``uint32_t``)."""
    return int(f32(x).view(np.uint32))


def from_u32(i: int) -> np.float32:
    """The binary32 value of a bit pattern."""
    return np.uint32(i).view(np.float32)


def isfinite32(x: np.float32) -> bool:
    """Exponent bits not all ones (CONTROLLER.md, "Finite")."""
    return (u32(x) & _EXP_MASK) != _EXP_MASK


def cbrtf(x: np.float32) -> np.float32:
    """Cube root of a positive normal binary32: bit-trick seed, two Halley steps, one Newton.

    Parameters
    ----------
    x : np.float32
        Positive, normal (the ARVA validity window guarantees it).

    Returns
    -------
    np.float32
    """
    x = f32(x)
    y = from_u32(u32(x) // 3 + _CBRT_MAGIC)
    for _ in range(_CBRT_HALLEY_STEPS):
        t = (y * y) * y
        y = (y * ((x + x) + t)) / ((x + t) + t)
    return y + (x / (y * y) - y) * _ONE_THIRD


def _reduce(x: np.float32) -> tuple[np.float32, np.float32, int]:
    """``(S, C, k & 3)``: the polynomials of the reduced argument and the quadrant."""
    kr = x * _TWO_OVER_PI
    if not (kr >= -_TWO_POW_31 and kr < _TWO_POW_31):  # NaN, Inf, no int32 quadrant
        return _NAN, _NAN, 0
    k = int(kr + (HALF if kr >= ZERO else -HALF))  # int() truncates towards zero, as C
    kf = f32(k)
    r = (((x - kf * _PIO2[0]) - kf * _PIO2[1]) - kf * _PIO2[2]) - kf * _PIO2[3]
    z = r * r
    s = r + (r * z) * (_S1 + z * (_S2 + z * _S3))
    c = (ONE - HALF * z) + (z * z) * (_C1 + z * (_C2 + z * _C3))
    return s, c, k & 3


def sinf(x: np.float32) -> np.float32:
    """Sine of a binary32, accurate for ``|x| <= 1024``, NaN where the quadrant does not fit
    int32 (CONTROLLER.md, "Sine and cosine")."""
    s, c, q = _reduce(f32(x))
    return (s, c, -s, -c)[q]


def cosf(x: np.float32) -> np.float32:
    """Cosine of a binary32, as :func:`sinf`."""
    s, c, q = _reduce(f32(x))
    return (c, -s, -c, s)[q]


_WRAP_PI, _WRAP_TWO_PI = f32(mathlib.WRAP_PI), f32(mathlib.WRAP_TWO_PI)


def wrap_pi(x: np.float32) -> np.float32:
    """``x`` wrapped into [-pi, pi) by at most one turn; NaN unchanged (``arva_es_wrap_pi``)."""
    if x >= _WRAP_PI:
        return x - _WRAP_TWO_PI
    if x < -_WRAP_PI:
        return x + _WRAP_TWO_PI
    return x
