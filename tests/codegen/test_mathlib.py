"""The math constants (codegen/mathlib.py) and the measured accuracy of the compiled C routines
against a correctly rounded reference, within the bounds the header states."""

from __future__ import annotations

import ctypes
import math
from fractions import Fraction

import numpy as np
import pytest

from arva_es.codegen import mathlib, toolchain
from tests.conftest import require_tool

from .helpers import GENERATED

HARNESS = """
#include <stdint.h>
#include "arva_es_math.h"
void map_sin(const float *x, float *y, int32_t n) { int32_t i; for (i = 0; i < n; ++i) y[i] = arva_es_sinf(x[i]); }
void map_cos(const float *x, float *y, int32_t n) { int32_t i; for (i = 0; i < n; ++i) y[i] = arva_es_cosf(x[i]); }
void map_cbrt(const float *x, float *y, int32_t n) { int32_t i; for (i = 0; i < n; ++i) y[i] = arva_es_cbrtf(x[i]); }
"""


@pytest.fixture(scope="module")
def cmath(tmp_path_factory):
    require_tool(toolchain.HOST_CC)
    src = tmp_path_factory.mktemp("harness") / "math_harness.c"
    src.write_text(HARNESS)
    lib = ctypes.CDLL(str(toolchain.compile_shared_library(
        [GENERATED / "arva_es_math.c", src], "arva_es_math_harness", include_dirs=[GENERATED])))

    def run(name, x):
        x = np.ascontiguousarray(x, dtype=np.float32)
        y = np.empty_like(x)
        getattr(lib, f"map_{name}")(x.ctypes.data_as(ctypes.c_void_p),
                                    y.ctypes.data_as(ctypes.c_void_p), ctypes.c_int32(x.size))
        return y
    return run


def ulp_error(approx: np.ndarray, exact: np.ndarray) -> np.ndarray:
    """|approx - exact| in units of the binary32 spacing at the exact value (exact in double,
    2^-29 of a float ulp: a correctly rounded reference for this purpose)."""
    spacing = np.spacing(np.abs(exact).astype(np.float32)).astype(np.float64)
    return np.abs(approx.astype(np.float64) - exact) / spacing


def test_pio2_split_exact_products_and_sum():
    pieces = [mathlib.PIO2_1, mathlib.PIO2_2, mathlib.PIO2_3]
    assert mathlib.PIO2_1 == np.float32(1.5703125)
    for p, bits in zip(pieces, (8, 12, 12)):
        m, _ = math.frexp(float(p))
        assert float(m * 2**bits).is_integer(), f"{p} has more than {bits} significant bits"
    # k * PIO2_i exact in binary32 for |k| < 2^10
    k = np.arange(-1023, 1024, dtype=np.float32)
    for p in pieces:
        assert np.array_equal((k * p).astype(np.float64), k.astype(np.float64) * float(p))
    total = sum(Fraction(float(p)) for p in pieces + [mathlib.PIO2_4])
    assert abs(float(total - mathlib.PI_EXACT / 2)) < 2.0**-60
    # the split is taken from pi to 160 bits, not the double math.pi
    assert abs(float(mathlib.PI_EXACT - Fraction(math.pi))) < 2.0**-52


def test_pi_digits_against_mpmath():
    from tests.conftest import require_module
    require_module("mpmath")  # independent cross-check of the stored digits of pi
    import mpmath
    mpmath.mp.prec = 200
    exact = Fraction(int(mpmath.floor(mpmath.pi * 2**160)), 2**160)
    assert abs(exact - mathlib.PI_EXACT) < Fraction(1, 2**156)


def test_constants_are_binary32_roundings():
    assert mathlib.TWO_OVER_PI == np.float32(2 / math.pi)
    assert mathlib.ONE_THIRD == np.float32(1 / 3)
    assert mathlib.CBRT_MAGIC == 709958130
    names = [n for n, _, _ in mathlib.constants()]
    assert len(names) == len(set(names))


def test_sin_cos_within_stated_ulp(cmath):
    rng = np.random.default_rng(20240101)
    x = rng.uniform(-mathlib.TRIG_RANGE, mathlib.TRIG_RANGE, 2_000_000).astype(np.float32)
    # the hard cases of the reduction: the floats nearest to every multiple of pi/2 in range
    k = np.arange(-652, 653)
    c = (k * (np.pi / 2)).astype(np.float32)
    near = np.concatenate([c, np.nextafter(c, np.float32(np.inf)), np.nextafter(c, np.float32(-np.inf)),
                           np.float32([0.0, 1e-30, -1e-30, 0.785398, mathlib.TRIG_RANGE,
                                       -mathlib.TRIG_RANGE])])
    x = np.concatenate([x, near, rng.uniform(-4, 4, 500_000).astype(np.float32)])
    xd = x.astype(np.float64)
    err_sin = ulp_error(cmath("sin", x), np.sin(xd)).max()
    err_cos = ulp_error(cmath("cos", x), np.cos(xd)).max()
    print(f"max error: sin {err_sin:.3f} ULP, cos {err_cos:.3f} ULP over |x| <= {mathlib.TRIG_RANGE}")
    assert err_sin <= mathlib.SIN_MAX_ULP
    assert err_cos <= mathlib.COS_MAX_ULP
    assert err_sin > 0.5 and err_cos > 0.5   # the measurement sees rounding: not vacuous


def _cbrt_error(cmath, lo, hi, n, seed):
    rng = np.random.default_rng(seed)
    x = (10.0 ** rng.uniform(math.log10(lo), math.log10(hi), n)).astype(np.float32)
    x = np.concatenate([x, np.float32([lo, hi, 1.0, 0.125, 8.0, 27.0])])
    return ulp_error(cmath("cbrt", x), np.cbrt(x.astype(np.float64))).max()


def test_cbrt_within_stated_ulp_over_field_range(cmath, paper_design):
    lo, hi = paper_design.arva.min_field, paper_design.arva.max_field
    err = _cbrt_error(cmath, lo, hi, 1_000_000, 1)
    print(f"max error: cbrt {err:.3f} ULP over [{lo:g}, {hi:g}]")
    assert err <= mathlib.CBRT_MAX_ULP


def test_cbrt_within_stated_ulp_over_domain(cmath):
    err = _cbrt_error(cmath, *mathlib.CBRT_DOMAIN, 2_000_000, 2)
    print(f"max error: cbrt {err:.3f} ULP over {mathlib.CBRT_DOMAIN}")
    assert err <= mathlib.CBRT_MAX_ULP


def test_cbrt_exact_cubes(cmath):
    x = np.float32([1.0, 8.0, 27.0, 64.0, 0.125, 1.0 / 64])
    assert np.array_equal(cmath("cbrt", x), np.float32([1, 2, 3, 4, 0.5, 0.25]))
