"""What the generated firmware is specified for: its input check and its own math's domains.

Not tuning: protections against absurd inputs and the ranges over which the library's sine,
cosine and cube root are specified and tested (firmware/CONTROLLER.md, codegen/mathlib.py).
The design checks that the controller stays inside them.
"""

from __future__ import annotations

import math

#: Input plausibility limits of the low-level step: |position| m, |velocity| m/s,
#: |angle| rad, |rate| rad/s.
INPUT_LIMITS = {"position": 1e5, "velocity": 100.0, "angle": 2.0 * math.pi, "rate": 50.0}

#: Largest |x| for which the generated sine/cosine are specified and tested
#: (codegen/mathlib.py: k * PIO2_i is exact for |k| < 2^10).
TRIG_RANGE = 1024.0

#: Range over which the generated cube root is specified: outside it the binary32 Halley
#: iteration under- or overflows (below ~1e-31, above ~1e27).
CBRT_DOMAIN = (1e-30, 1e27)

#: Status bit DIG_OVER: the shaped reference counts as over the dig point within this, m.
DIG_OVER_M = 0.1
