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

#: Step detector (firmware/CONTROLLER.md, "Mission frame"): the share of each tick's innovation
#: its smoothed position takes (1/64: a time constant of 64 ticks, so that the prediction's own
#: noise is a tenth of the position noise, while a velocity error or the sawtooth of a slower
#: estimator output decays within a quarter second at 250 Hz).
NAV_GAIN = 1.0 / 64.0

#: Check nav_step: the estimator noise it is judged at, as a multiple of the configured one
#: (the wide campaign spec's upper end, beyond which PX4 refuses position control).
NAV_NOISE_SCALE = 3.0

#: Check nav_step: the largest threshold (the smallest step the campaign specs draw, and the
#: dig tolerance: a step below the threshold is absorbed and stays in the mission frame), m.
NAV_STEP_MAX_M = 0.5

#: Check nav_step: at most this many false steps expected in 1000 flights of 600 s at the
#: judged noise.
NAV_FALSE_STEPS_MAX = 1.0
