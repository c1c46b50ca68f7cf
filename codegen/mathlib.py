"""Constants of the generated math routines (sine, cosine, cube root) and where they come from.

The generated C carries its own math (no libm) so that the host, the Cortex-M4F and the
numpy reference agree to the bit (reference-facts section 5: newlib and glibc differ).  The
algorithms are written out in firmware/CONTROLLER.md, "Math routines"; this module is the
single source of their constants.  The C templates and the numpy float32 reference
(host_sim/controllers/mil.py) both read them from here, as ``numpy.float32`` values.

Sources
-------
* ``CBRT_MAGIC = 709958130`` is fdlibm's ``B1`` of ``s_cbrtf.c``,
  ``(127 - 127/3 - 0.03306235651) * 2**23``: dividing the bit pattern of ``x`` by 3 and
  adding it gives a first guess of ``cbrt(x)`` to about 5 bits for every positive normal.
* ``S1..S3``, ``C1..C3`` are the single-precision minimax coefficients of Cephes
  (S. L. Moshier, ``sinf.c``/``cosf.c``) for ``sin r = r + r^3 P(r^2)`` and
  ``cos r = 1 - r^2/2 + r^4 Q(r^2)`` on ``[-pi/4, pi/4]``.
* ``PIO2_1..PIO2_4`` split pi/2 into pieces so that ``k * PIO2_i`` is exact in binary32 for
  ``|k| < 2**10`` (Cody-Waite reduction): ``PIO2_1 = 1.5703125`` (8 significant bits), then the
  remainder rounded to 12 significant bits twice, then the binary32 rounding of what is left.
  The remainders are taken from pi to 160 bits (``PI_HEX`` below, exact rational arithmetic),
  not from the double ``math.pi``, whose 53 bits do not reach the last piece.
* ``ONE_THIRD`` and ``TWO_OVER_PI`` are the binary32 roundings of 1/3 and 2/pi.

The stated error bounds (``*_MAX_ULP``) are design data: the generated header prints them and
tests/codegen/test_mathlib_ulp.py measures the compiled C against a correctly rounded
reference and asserts the measured maximum stays within them.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

#: pi in hexadecimal to 160 bits (40 hex digits after the point), checked against
#: ``math.pi`` on import.
PI_HEX = "3.243F6A8885A308D313198A2E03707344A4093822"


def _pi_fraction() -> Fraction:
    whole, frac = PI_HEX.split(".")
    return Fraction(int(whole + frac, 16), 16 ** len(frac))


PI_EXACT = _pi_fraction()
assert abs(float(PI_EXACT) - math.pi) == 0.0, "PI_HEX does not match math.pi"


def round_to_bits(value: Fraction, bits: int) -> Fraction:
    """``value`` rounded to ``bits`` significant bits (nearest, ties to even), exactly.

    Parameters
    ----------
    value : Fraction
        A nonzero exact number.
    bits : int
        Number of significant bits to keep.

    Returns
    -------
    Fraction
    """
    if value == 0:
        return Fraction(0)
    exp = math.floor(math.log2(abs(float(value))))
    # correct a possible off-by-one of the float log near a power of two
    while abs(value) >= Fraction(2) ** (exp + 1):
        exp += 1
    while abs(value) < Fraction(2) ** exp:
        exp -= 1
    scale = Fraction(2) ** (bits - 1 - exp)
    return Fraction(round(value * scale)) / scale


def split_pio2() -> tuple[np.float32, np.float32, np.float32, np.float32]:
    """The four-piece binary32 split of pi/2 used by the argument reduction (see module doc)."""
    half_pi = PI_EXACT / 2
    p1 = Fraction(1.5703125)
    r1 = half_pi - p1
    p2 = round_to_bits(r1, 12)
    r2 = r1 - p2
    p3 = round_to_bits(r2, 12)
    r3 = r2 - p3
    pieces = [np.float32(float(p)) for p in (p1, p2, p3)]
    for exact, f in zip((p1, p2, p3), pieces):
        assert Fraction(float(f)) == exact, "a pi/2 piece is not exact in binary32"
    # binary32 rounding of the rest, exactly (24 significant bits; r3 ~ 2^-33 is a normal)
    p4 = np.float32(float(round_to_bits(r3, 24)))
    return pieces[0], pieces[1], pieces[2], p4


PIO2_1, PIO2_2, PIO2_3, PIO2_4 = split_pio2()

#: Sine polynomial ``r + r z (S1 + z (S2 + z S3))``, z = r^2 (Cephes sinf.c).
S1 = np.float32(-1.6666654611e-1)
S2 = np.float32(8.3321608736e-3)
S3 = np.float32(-1.9515295891e-4)
#: Cosine polynomial ``(1 - z/2) + z^2 (C1 + z (C2 + z C3))`` (Cephes cosf.c).
C1 = np.float32(4.166664568298827e-2)
C2 = np.float32(-1.388731625493765e-3)
C3 = np.float32(2.443315711809948e-5)

TWO_OVER_PI = np.float32(2.0 / math.pi)
#: The angle wrap into [-pi, pi) of arva_es_wrap_pi (controller and localisation).
WRAP_PI = np.float32(math.pi)
WRAP_TWO_PI = np.float32(2.0 * math.pi)
ONE_THIRD = np.float32(1.0 / 3.0)
#: fdlibm s_cbrtf.c B1: first-guess offset added to ``bits(x) / 3``.
CBRT_MAGIC = 709958130
#: Halley iterations after the first guess (then one Newton correction with ONE_THIRD).
CBRT_HALLEY_STEPS = 2
#: Bound of ``|x * 2/pi|`` below which the quadrant fits the int32 conversion of the
#: reduction; at or beyond it (and for NaN, +-Inf) sine and cosine return ``NAN_BITS``.
TWO_POW_31 = np.float32(2.0 ** 31)
#: The quiet NaN (bit pattern) sine and cosine return where the quadrant does not fit.
NAN_BITS = 0x7FC00000

#: The domains the routines are specified on are part of the design contract (the design
#: checks that the controller stays inside them): TRIG_RANGE, the largest |x| for sine and
#: cosine (k * PIO2_i exact for |k| < 2^10), and CBRT_DOMAIN, where the Halley iteration
#: neither under- nor overflows in binary32.
from arva_es.design.design import CBRT_DOMAIN, TRIG_RANGE  # noqa: E402,F401  (re-exported)

#: Stated worst-case errors against the correctly rounded result, in units in the last place
#: of the binary32 result; printed in arva_es_math.h and asserted by the tests.
#: (Measured with numpy prototypes: cube root 0.74 ULP, sine/cosine 1.61 ULP.)
CBRT_MAX_ULP = 1.0
SIN_MAX_ULP = 2.0
COS_MAX_ULP = 2.0


def constants() -> list[tuple[str, np.float32 | int, str]]:
    """Every constant of the math routines as (name, value, what it is), in a stable order.

    Returns
    -------
    list of tuple
        Names without the ``ARVA_ES_`` prefix; values are ``numpy.float32`` except the
        integers ``CBRT_MAGIC`` and ``NAN_BITS``.
    """
    return [
        ("PIO2_1", PIO2_1, "pi/2 piece 1: 1.5703125, 8 significant bits"),
        ("PIO2_2", PIO2_2, "pi/2 piece 2: remainder rounded to 12 significant bits"),
        ("PIO2_3", PIO2_3, "pi/2 piece 3: remainder rounded to 12 significant bits"),
        ("PIO2_4", PIO2_4, "pi/2 piece 4: binary32 rounding of the rest"),
        ("TWO_OVER_PI", TWO_OVER_PI, "binary32(2/pi)"),
        ("WRAP_PI", WRAP_PI, "binary32(pi), angle wrap"),
        ("WRAP_TWO_PI", WRAP_TWO_PI, "binary32(2 pi), angle wrap"),
        ("S1", S1, "sine coefficient of r^3 (Cephes sinf)"),
        ("S2", S2, "sine coefficient of r^5 (Cephes sinf)"),
        ("S3", S3, "sine coefficient of r^7 (Cephes sinf)"),
        ("C1", C1, "cosine coefficient of r^4 (Cephes cosf)"),
        ("C2", C2, "cosine coefficient of r^6 (Cephes cosf)"),
        ("C3", C3, "cosine coefficient of r^8 (Cephes cosf)"),
        ("ONE_THIRD", ONE_THIRD, "binary32(1/3), Newton correction of the cube root"),
        ("CBRT_MAGIC", CBRT_MAGIC, "fdlibm s_cbrtf B1 = (127 - 127/3 - 0.03306235651) * 2^23"),
        ("TWO_POW_31", TWO_POW_31, "2^31: |x * 2/pi| from which the quadrant does not fit int32"),
        ("NAN_BITS", NAN_BITS, "quiet NaN 0x7fc00000: sine and cosine where the quadrant does not fit"),
    ]
