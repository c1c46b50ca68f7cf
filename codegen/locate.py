"""The localisation unit's sizes, constants and record layouts (arva_es_locate.{h,c}).

Written once, here: the templates declare the C structs and the constants from it, and the
numpy reference (host_sim/controllers/locate_ref.py) and the cffi wrapper build their records from it.
The sizes come from the ``[locate]`` section of the configuration; the fit's fixed tuning
(damping schedule, step limits, convergence tolerance) is defined below, next to its reason.
The operation-by-operation contract is firmware/LOCATE.md.
"""

from __future__ import annotations

import math

import numpy as np

from arva_es.design.config import values_hash
from arva_es.design.design import INPUT_LIMITS

from .constants import Constant
from .layout import Field, numpy_dtype

#: Parameters of the fit, in this order: transmitter position (plane frame, relative to the
#: anchor) x, y, z; dipole axis azimuth and elevation in the plane frame; scale c of the
#: conditioned model y = c r g^(-1/6).
N_PARAMS = 6
#: Start axes (azimuth, elevation) tried at every start depth: x_p, y_p and the plane normal.
START_AXES = ((0.0, 0.0), (math.pi / 2.0, 0.0), (0.0, math.pi / 2.0))

#: Largest |grad y| of the conditioned sample y = 1/cbrt(|h|) with respect to the receiver
#: position, for the model's unit dipole: c g^(-1/6) sqrt(1 + (cos sin / g)^2) (angle between
#: d and the axis) lies in [0.79 c, c], c = (4 pi)^(1/3), at any range; so the position noise
#: enters the weights as an error of POSITION_GAIN * position_noise_m on y (firmware/LOCATE.md).
POSITION_GAIN = (4.0 * math.pi) ** (1.0 / 3.0)

def chi2_quantile_even_dof(p: float, dof: int) -> float:
    """The ``p`` quantile of chi-square with an even ``dof`` (closed-form CDF, bisection).

    ``P(X <= x) = 1 - exp(-x/2) sum_{k < dof/2} (x/2)^k / k!``; no scipy in the generator.
    """
    if dof < 2 or dof % 2 or not 0.0 < p < 1.0:
        raise ValueError("chi2_quantile_even_dof: even dof >= 2 and 0 < p < 1")

    def cdf(x: float) -> float:
        h, term, acc = x / 2.0, 1.0, 1.0
        for k in range(1, dof // 2):
            term *= h / k
            acc += term
        return 1.0 - math.exp(-h) * acc

    lo, hi = 0.0, 1.0
    while cdf(hi) < p:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if cdf(mid) < p else (lo, mid)
    return 0.5 * (lo + hi)


#: Fixed choices of the Levenberg-Marquardt iteration (not tuning a user needs to touch).
LM = {
    "LAMBDA_START": (1e-2, "initial damping (relative to the column norms of the weighted Jacobian)"),
    "LAMBDA_DOWN": (0.1, "damping factor after an accepted step"),
    "LAMBDA_UP": (10.0, "damping factor after a rejected step"),
    "LAMBDA_MIN": (1e-6, "smallest damping"),
    "LAMBDA_MAX": (1e4, "a start whose damping exceeds this is stuck and ends"),
    "COLUMN_FLOOR": (1e-6, "smallest column norm used for the damping rows (degenerate columns)"),
    "CONVERGED_REL": (1e-4, "a start ends when an accepted step lowers the cost by less than this fraction"),
    "MAX_STEP_M": (5.0, "largest change of a position parameter per iteration, m"),
    "MAX_STEP_RAD": (1.0, "largest change of an axis angle per iteration, rad"),
    "MAX_STEP_SCALE": (0.5, "largest relative change of the scale c per iteration"),
    "CHI2_95_2DOF_SQRT": (math.sqrt(-2.0 * math.log(0.05)),
                          "sqrt of the 95 % quantile of chi-square with 2 dof (confidence radius)"),
    "CHI2_99_6DOF": (chi2_quantile_even_dof(0.99, N_PARAMS),
                     "99 % quantile of chi-square with 6 dof (joint likelihood region of all parameters)"),
    "ROT_SUM_MIN": (2.0 ** -100, "smallest a*a + b*b a Givens rotation uses unscaled (2^-100)"),
    "ROT_SUM_MAX": ((2.0 - 2.0 ** -23) * 2.0 ** 127, "largest a*a + b*b a Givens rotation uses unscaled (largest binary32)"),
    "ROT_UP": (2.0 ** 100, "power of two scaling up a Givens pair whose squares underflow (2^100)"),
    "ROT_DOWN": (2.0 ** -100, "power of two scaling down a Givens pair whose squares overflow (2^-100)"),
    "RADIUS_UNKNOWN": (1e30, "confidence radius published when the covariance is not finite, m"),
    "FOUR_PI": (4.0 * math.pi, "dipole strength s = 4 pi / c^3"),
}

#: Fixed choices of the tracks (several transmitters, firmware/LOCATE.md "Tracks").
TRACKS = {
    "GATE2": (25.0, "a gated fit explains a sample if its weighted residual squared is at most this "
                    "times the fit's variance factor (5 sigma)"),
    "DEPTH_K": (1.96, "two fits' depths agree within this many times the sum of their standard deviations (95 %)"),
}
#: A fit that refuses this many samples of its identifier in a row loses the identifier: one
#: EMI outlier is refused, a swapped identifier (every pulse another dipole's) moves on.
GATE_STRIKES = 3
#: The receiver's "no track" identifier and its overlap flag (host_sim/plant/pulse_receiver.py).
NO_TRACK = -1
FLAG_OVERLAP = 1

#: Return bits of arva_es_locate_push and arva_es_locate_tracks_push (OVERLAP to REBOUND: tracks only).
PUSH_BITS = {"ACCEPTED": 0, "REJECTED_FIELD": 1, "REJECTED_POSITION": 2, "ARCHIVED": 3, "THINNED": 4,
             "REJECTED_OVERLAP": 5, "REJECTED_TRACK": 6, "REJECTED_FULL": 7, "REJECTED_RESIDUAL": 8,
             "OPENED": 9, "REBOUND": 10}
#: Return bits of arva_es_locate_step and arva_es_locate_tracks_step (MERGED: tracks only).
STEP_BITS = {"WAITING": 0, "CYCLE_STARTED": 1, "ROWS": 2, "ITERATION": 3, "START_DONE": 4,
             "PUBLISHED": 5, "FIT_FAILED": 6, "MERGED": 7}
#: Values of the state field ``phase``.
PHASES = {"IDLE": 0, "PASS": 1}


def sizes(config) -> dict[str, int]:
    """Array sizes of the unit (structural: the C state layout depends on them)."""
    loc = config.locate
    return {"recent": loc.recent_samples, "archive": loc.archive_samples,
            "fit": loc.recent_samples + loc.archive_samples, "depths": len(loc.start_depths_m),
            "starts": 1 + len(START_AXES) * len(loc.start_depths_m)}


def state_fields(config) -> tuple[Field, ...]:
    """Fields of ``arva_es_locate_state_t`` (all 4-byte words, no padding)."""
    s = sizes(config)
    nr, na, nf, n = s["recent"], s["archive"], s["fit"], N_PARAMS
    return (
        Field("anchor_set", "i32", 1, "nonzero once the anchor (first accepted sample) is set"),
        Field("anchor", "real", 3, "plane coordinates of the first accepted sample, m"),
        Field("ring_count", "i32", 1, "samples in the recent ring"),
        Field("ring_head", "i32", 1, "oldest ring entry once the ring is full"),
        Field("ring_p", "real", 3 * nr, "ring: receiver position, plane frame minus anchor, m"),
        Field("ring_y", "real", nr, "ring: conditioned sample 1/cbrt(|h|)"),
        Field("ring_w", "real", nr, "ring: residual weight 1/sigma_y"),
        Field("ring_last", "real", 3, "position of the last sample stored in the ring, m"),
        Field("ring_thinned", "i32", 1, "accepted samples not stored since the last stored one"),
        Field("arch_count", "i32", 1, "samples in the archive"),
        Field("arch_p", "real", 3 * na, "archive: receiver position, m"),
        Field("arch_y", "real", na, "archive: conditioned sample"),
        Field("arch_w", "real", na, "archive: residual weight"),
        Field("phase", "i32", 1, "ARVA_ES_LOCATE_PHASE_IDLE or _PASS"),
        Field("n_fit", "i32", 1, "samples in the snapshot of the running cycle"),
        Field("start", "i32", 1, "start being iterated (0: warm start)"),
        Field("iter", "i32", 1, "LM iterations of this start"),
        Field("row", "i32", 1, "next snapshot row of the running pass"),
        Field("have_acc", "i32", 1, "nonzero once this start has an accepted point"),
        Field("have_best", "i32", 1, "nonzero once this cycle has a valid fit"),
        Field("have_warm", "i32", 1, "nonzero once a fit was published (warm start available)"),
        Field("cycles", "i32", 1, "completed cycles"),
        Field("fit_p", "real", 3 * nf, "snapshot: receiver positions, m"),
        Field("fit_y", "real", nf, "snapshot: conditioned samples"),
        Field("fit_w", "real", nf, "snapshot: weights"),
        Field("seed", "real", 4, "strongest snapshot sample: position (3) and y"),
        Field("theta", "real", n, "accepted parameters of this start"),
        Field("cand", "real", n, "candidate parameters evaluated by the running pass"),
        Field("lam", "real", 1, "LM damping"),
        Field("cost", "real", 1, "weighted cost at theta"),
        Field("rmat", "real", n * n, "R of the QR factor of the weighted Jacobian at theta"),
        Field("rz", "real", n, "Q^T r at theta"),
        Field("cand_cost", "real", 1, "running cost sum of the candidate pass"),
        Field("cand_rmat", "real", n * n, "running R of the candidate pass"),
        Field("cand_rz", "real", n, "running Q^T r of the candidate pass"),
        Field("best", "real", n, "best valid parameters of this cycle"),
        Field("best_cost", "real", 1, "cost of best"),
        Field("best_rmat", "real", n * n, "R at best"),
        Field("warm", "real", n, "parameters of the last published fit"),
        Field("mirrored", "i32", 1, "nonzero once this start was mirrored below the plane"),
        Field("start_ok", "i32", s["starts"], "this cycle: nonzero if the start ended on a valid fit"),
        Field("start_xy", "real", 2 * s["starts"], "this cycle: dig point of each start's fit, m"),
        Field("start_cost", "real", s["starts"], "this cycle: cost of each start's fit"),
    )


ESTIMATE_FIELDS = (
    Field("cycle", "i32", 1, "fit cycle that produced this estimate (1, 2, ...)"),
    Field("samples", "i32", 1, "samples the fit used"),
    Field("transmitter_plane_m", "f32", 3, "transmitter position, plane frame (x_p, y_p, z_p), m"),
    Field("transmitter_ned_m", "f32", 3, "transmitter position, inertial NED, m"),
    Field("dig_plane_m", "f32", 2, "dig point: the transmitter's projection on the plane, m"),
    Field("dig_ned_m", "f32", 3, "dig point, inertial NED, m"),
    Field("depth_m", "f32", 1, "burial depth below the search plane, m"),
    Field("axis_plane", "f32", 3, "unit dipole axis, plane frame (sign is not observable)"),
    Field("strength", "f32", 1, "dipole strength relative to the model's unit dipole, 4 pi / c^3"),
    Field("cost", "f32", 1, "weighted residual sum of squares"),
    Field("variance_factor", "f32", 1, "max(1, cost / (samples - 6)), scales the covariance"),
    Field("radius_m", "f32", 1, "95 % confidence radius of the dig point, m"),
    Field("depth_sigma_m", "f32", 1, "standard deviation of the depth, m"),
)


def state_dtype(config):
    """numpy record of ``arva_es_locate_state_t`` (float build)."""
    return numpy_dtype(state_fields(config))


#: Per-slot words of ``arva_es_locate_tracks_t`` (one ``int32_t`` each per slot).
TRACK_SLOT_FIELDS = (
    ("used", "nonzero: the slot holds a transmitter's fit"),
    ("ident", "receiver track identifier the slot listens to (NO_TRACK: none)"),
    ("heard", "clock of the last sample stored in the slot"),
    ("strikes", "samples of its identifier the slot's fit refused in a row"),
    ("have_est", "nonzero once the slot's fit published an estimate"),
)
#: Scalar words of ``arva_es_locate_tracks_t``.
TRACK_WORDS = (
    ("clock", "samples accepted by arva_es_locate_tracks_push (saturates)"),
    ("current", "slot whose fit cycle is running (-1: none)"),
    ("next", "first slot tried for the next cycle (round robin)"),
    ("merges", "slots freed because their fit was another slot's transmitter"),
)


def tracks_dtype(config):
    """numpy record of ``arva_es_locate_tracks_t`` (float build): the per-slot words, the
    scalar words, then one fit state and one estimate per slot (all 4-byte words)."""
    n = config.locate.max_transmitters
    return np.dtype([(name, "<i4", (n,)) for name, _ in TRACK_SLOT_FIELDS]
                    + [(name, "<i4") for name, _ in TRACK_WORDS]
                    + [("fit", state_dtype(config), (n,)), ("est", ESTIMATE_DTYPE, (n,))])


ESTIMATE_DTYPE = numpy_dtype(ESTIMATE_FIELDS)


def _real(name, value, doc):
    return Constant(f"LOCATE_{name}", float(value), "real", doc, "locate")


def _int(name, value, doc):
    return Constant(f"LOCATE_{name}", int(value), "int", doc, "locate")


def constants(design) -> list[Constant]:
    """Every ``#define ARVA_ES_LOCATE_*`` value of arva_es_locate.h, in print order."""
    loc, arva, geo = design.config.locate, design.config.arva, design.geometry
    s = sizes(design.config)
    out = [
        _int("RECENT", s["recent"], "ring buffer of recent samples"),
        _int("ARCHIVE", s["archive"], "archive of spread-out older samples"),
        _int("FIT", s["fit"], "snapshot size (recent + archive)"),
        _int("MIN_SAMPLES", loc.fit_min_samples, "samples needed before a cycle starts"),
        _int("ROWS_PER_STEP", loc.rows_per_step, "snapshot rows processed per work call"),
        _int("MAX_ITER", loc.max_iterations, "LM iterations per start"),
        _int("N_DEPTHS", s["depths"], "start depths"),
        _int("N_STARTS", s["starts"], "starts per cycle: warm start + 3 axes per depth"),
        _int("WORK_HZ", loc.work_hz, "rate the caller runs arva_es_locate_step at, Hz"),
        _int("MAX_TRANSMITTERS", loc.max_transmitters, "tracks localised at once (slots of arva_es_locate_tracks_t)"),
        _int("GATE_STRIKES", GATE_STRIKES, "refused samples in a row after which a fit loses its identifier"),
        _real("MERGE_RADIUS", loc.merge_radius_m, "largest confidence radius of a fit that can be merged, m"),
        _real("SPACING2", loc.archive_spacing_m ** 2, "squared archive spacing, m^2"),
        _real("RING_SPACING2", loc.ring_spacing_m ** 2,
              "squared distance to the last stored sample below which a sample is not stored, m^2"),
        _int("RING_HOLD", loc.ring_hold_samples, "at least one sample in this many is stored"),
        _real("MAX_VF", loc.max_variance_factor, "largest variance factor of a fit published with a radius"),
        _real("FIELD_NOISE", loc.field_noise, "EMI standard deviation on |h|"),
        _real("REL2", loc.relative_noise ** 2, "squared relative model-error floor"),
        _real("POS_VAR9", 9.0 * (POSITION_GAIN * loc.position_noise_m) ** 2,
              "9 x variance of y from the receiver position noise"),
        _real("MIN_FIELD", arva.min_field, "smallest accepted field (as arva.min_field)"),
        _real("MAX_FIELD", arva.max_field, "largest accepted field (as arva.max_field)"),
        _real("POS_LIMIT", INPUT_LIMITS["position"], "largest accepted |position component|, m"),
    ]
    for name, (value, doc) in {**LM, **TRACKS}.items():
        out.append(_real(name, value, doc))
    for i, depth in enumerate(loc.start_depths_m):
        out.append(_real(f"DEPTH_{i}", depth, f"start depth {i} below the strongest sample, m"))
    for i, (az, el) in enumerate(START_AXES):
        out.append(_real(f"AXIS_AZ_{i}", az, f"start axis {i} azimuth, rad"))
        out.append(_real(f"AXIS_EL_{i}", el, f"start axis {i} elevation, rad"))
    for i in range(3):
        for j in range(3):
            out.append(_real(f"R_P_{i}_{j}", geo.plane_rotation[i, j], f"plane-to-NED rotation [{i}][{j}]"))
    for i, axis in enumerate("NED"):
        out.append(_real(f"O_P_{i}", geo.plane_origin[i], f"plane origin, {axis}, m"))
    return out


def file_hash(design) -> str:
    """Hash of exactly the values arva_es_locate.{h,c} are generated from."""
    cfg = design.config
    return values_hash({"locate": values_hash(cfg.locate), "min_field": cfg.arva.min_field,
                        "max_field": cfg.arva.max_field,
                        "plane": [list(map(float, design.geometry.plane_rotation.ravel())),
                                  list(map(float, design.geometry.plane_origin))]})[:16]


def context(design) -> dict:
    """What the two locate templates see, merged into the generator's context."""
    return {"locate": {
        "constants": constants(design), "sizes": sizes(design.config),
        "state_fields": state_fields(design.config), "estimate_fields": ESTIMATE_FIELDS,
        "push_bits": PUSH_BITS, "step_bits": STEP_BITS, "phases": PHASES,
        "n_axes": len(START_AXES),
        "track_slot_fields": TRACK_SLOT_FIELDS, "track_words": TRACK_WORDS, "flag_overlap": FLAG_OVERLAP,
        "rot_window_bits": rot_window_bits(),
    }}


def rot_window_bits() -> tuple[int, int]:
    """``(u32(ROT_SUM_MIN), u32(ROT_SUM_MAX) - u32(ROT_SUM_MIN))``: the Givens window as one
    unsigned comparison of the bit pattern (binary32 order is bit order for x >= 0 and NaN)."""
    lo, hi = (int(np.float32(LM[n][0]).view(np.uint32)) for n in ("ROT_SUM_MIN", "ROT_SUM_MAX"))
    return lo, hi - lo
