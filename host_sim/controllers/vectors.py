"""Test vectors of the generated library for checks that run where host_sim cannot: the
gtest inside the PX4 module (codegen/templates/px4/ArvaLibraryTest.cpp.j2).

The numpy references (:mod:`.mil`, :mod:`.locate_ref`; bit-exact with the C by the project's
MIL = SIL = PIL comparison) run on inputs built from the configuration's start point and
victim with additions, multiplications, divisions and square roots only (correctly rounded
everywhere, no libm, no linear algebra), so the vectors are the same bytes on every machine: the tick's input and output words over
:data:`TICKS` calls from ``arva_es_init``, and the localisation's estimate words after the
samples of a synthetic orbit have been pushed and the work step run until the first
publication.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arva_es.codegen.layout import INPUT_DTYPE, INPUT_FIELDS, OUTPUT_DTYPE
from arva_es.codegen.locate import ESTIMATE_DTYPE, STEP_BITS

#: Ticks of the controller vector: four ES steps with an ARVA sample each (every
#: ``ticks_per_es``) and the low-level steps between them.
TICKS = 100
#: Synthetic localisation samples: a level square above the victim.
LOCATE_SAMPLES = 40
#: Bound on the work calls until the first publication (a cycle of the unit is far shorter).
LOCATE_MAX_CALLS = 20000
_PUBLISHED = 1 << STEP_BITS["PUBLISHED"]


@dataclass(frozen=True)
class LibraryVectors:
    """Words of one check: ``inputs`` / ``outputs`` (``(TICKS,)`` INPUT_DTYPE / OUTPUT_DTYPE),
    the localisation's ``samples`` (``(n, 4)`` float32: NED position, field), the ``calls``
    of the work step until it published, and the ``estimate`` (0-d ESTIMATE_DTYPE)."""

    inputs: np.ndarray
    outputs: np.ndarray
    samples: np.ndarray
    calls: int
    estimate: np.ndarray


#: The synthetic transmitter's axis (NED, unit length to rounding): a fixed decimal, not the
#: design's axis, which comes from sines and cosines (libm may differ in the last bit).
AXIS_NED = (0.6, 0.0, 0.8)


def _victim(design) -> list[float]:
    """The configured victim position (NED, m): decimals of the configuration, no libm."""
    return [float(v) for v in design.config.scenario.victim_ned_m]


def _field(design, pos_ned) -> float:
    """The dipole magnitude at ``pos_ned`` with divisions and square roots only (no libm)."""
    d = [float(pos_ned[i]) - v for i, v in enumerate(_victim(design))]
    r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
    r = np.sqrt(r2)
    k = d[0] * AXIS_NED[0] + d[1] * AXIS_NED[1] + d[2] * AXIS_NED[2]
    return float(np.sqrt(1.0 + 3.0 * k * k / r2) / (4.0 * 3.141592653589793 * r2 * r))


def tick_inputs(design) -> np.ndarray:
    """:data:`TICKS` input records: the vehicle near the start point, drifting and rotating
    slowly, an ARVA sample on every ES tick; fields the C has and this list does not name are
    zero (what a caller without them writes)."""
    start = [float(v) for v in design.config.scenario.start_ned_m]
    every = int(design.rates.ticks_per_es)
    names = {f.name for f in INPUT_FIELDS}
    inp = np.zeros(TICKS, INPUT_DTYPE)
    for k in range(TICKS):
        u = k / TICKS
        pos = [start[0] + 0.5 * u, start[1] - 0.25 * u, start[2] + 0.1 * u]
        inp["pos_ned_m"][k] = pos
        inp["vel_ned_mps"][k] = [0.5, -0.25, 0.1]
        inp["euler_rad"][k] = [0.02 * u, -0.01 * u, 0.05 * u]
        inp["rates_body_rps"][k] = [0.001 * (k % 7), -0.001 * (k % 5), 0.0005 * (k % 3)]
        if k % every == 0:
            inp["field_strength"][k] = _field(design, pos)
            inp["arva_new"][k] = 1
        else:
            inp["field_strength"][k] = inp["field_strength"][k - 1]
    assert {"pos_ned_m", "vel_ned_mps", "euler_rad", "rates_body_rps", "field_strength",
            "arva_new"} <= names
    return inp


def locate_samples(design) -> np.ndarray:
    """:data:`LOCATE_SAMPLES` samples on a level square of side 24 m, 12 m above the victim,
    whose centre lies 6 m north of it (positions from the configuration by additions only)."""
    vx, vy, vz = _victim(design)
    out = np.zeros((LOCATE_SAMPLES, 4), np.float32)
    side = LOCATE_SAMPLES // 4
    for i in range(LOCATE_SAMPLES):
        edge, j = divmod(i, side)
        t = -12.0 + 24.0 * j / side
        dx, dy = [(12.0, t), (-t, 12.0), (-12.0, -t), (t, -12.0)][edge]
        pos = [vx + 6.0 + dx, vy + dy, vz - 12.0]
        out[i, :3] = pos
        out[i, 3] = _field(design, pos)
    return out


def library_vectors(design) -> LibraryVectors:
    """The vectors of ``design`` from the numpy references."""
    from .locate_ref import LocateReference
    from .mil import MILController
    ctl = MILController(design)
    ctl.reset()
    inputs = tick_inputs(design)
    outputs = np.zeros(TICKS, OUTPUT_DTYPE)
    for k in range(TICKS):
        outputs[k] = ctl.tick(inputs[k])
    unit = LocateReference(design)
    unit.init()
    samples = locate_samples(design)
    for s in samples:
        unit.push(s[:3], s[3])
    estimate = np.zeros((), ESTIMATE_DTYPE)
    for calls in range(1, LOCATE_MAX_CALLS + 1):
        if unit.step(estimate) & _PUBLISHED:
            break
    else:
        raise RuntimeError(f"the localisation published nothing in {LOCATE_MAX_CALLS} calls")
    return LibraryVectors(inputs, outputs, samples, calls, estimate)
