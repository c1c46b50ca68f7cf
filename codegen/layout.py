"""Field order and types of the three C structs of the generated library.

Written once, here: the templates declare the C structs from it and host_sim/controllers/protocol.py
builds its numpy record layouts (INPUT_DTYPE, OUTPUT_DTYPE, STATE_DTYPE) from it with
:func:`numpy_dtype`.  Every field is 4 bytes wide, so there is no padding and the struct
bytes equal the record bytes (tests/codegen/test_layout.py measures the compiled offsets).

Field kinds: ``f32`` is always ``float`` (the input and output structs are the interface to
the autopilot and keep their layout in every build); ``real`` is ``arva_es_real_t`` (float in
the flown build, double in the ``-DARVA_ES_REAL=double`` cost comparison build); ``i32`` and
``u32`` are ``int32_t`` and ``uint32_t``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arva_es.design.loop_structure import LOOPS

C_TYPES = {"f32": "float", "real": "arva_es_real_t", "i32": "int32_t", "u32": "uint32_t"}


@dataclass(frozen=True)
class Field:
    """One struct member: name, kind (see module doc), element count (1: a scalar) and doc."""

    name: str
    kind: str
    count: int
    doc: str

    @property
    def c_type(self) -> str:
        return C_TYPES[self.kind]

    @property
    def declarator(self) -> str:
        return self.name if self.count == 1 else f"{self.name}[{self.count}]"


INPUT_FIELDS = (
    Field("pos_ned_m", "f32", 3, "position, inertial NED, m"),
    Field("vel_ned_mps", "f32", 3, "velocity, inertial NED, m/s"),
    Field("euler_rad", "f32", 3, "roll, pitch, yaw (ZYX), rad"),
    Field("rates_body_rps", "f32", 3, "body rates p, q, r (FRD), rad/s"),
    Field("field_strength", "f32", 1, "ARVA receiver field magnitude |h_m| (receiver units)"),
    Field("arva_new", "i32", 1, "nonzero when field_strength is a new sample"),
    Field("dig_valid", "i32", 1, "nonzero when dig_plane_m and dig_radius_m hold a published "
          "localisation estimate (arva_es_locate_step)"),
    Field("dig_plane_m", "f32", 2, "dig point of the latest localisation estimate (x_p, y_p), m"),
    Field("dig_radius_m", "f32", 1, "95 % confidence radius of that dig point, m"),
    Field("dig_depth_m", "f32", 1, "burial depth of that estimate below the search plane, m "
          "(the aperture pattern's radius follows it)"),
    # the estimator's local-frame resets, as PX4's vehicle_local_position carries them
    Field("xy_reset_counter", "u32", 1, "incremented by the estimator at each horizontal position reset"),
    Field("delta_xy_m", "f32", 2, "horizontal position change of the last reset (new - old), NED, m"),
    Field("z_reset_counter", "u32", 1, "incremented by the estimator at each vertical position reset"),
    Field("delta_z_m", "f32", 1, "vertical position change of the last reset (new - old), NED, m"),
)

OUTPUT_FIELDS = (
    Field("thrust_n", "f32", 1, "collective thrust along -z body, N"),
    Field("torque_nm", "f32", 3, "torques about the body x, y, z axes (FRD), N m"),
    Field("ref_ned_m", "f32", 3, "position reference, inertial NED, m"),
    Field("ref_plane_m", "f32", 2, "position reference on the search plane (x_p, y_p), m"),
    Field("status", "u32", 1, "status bits ARVA_ES_STATUS_*, rebuilt every tick"),
    Field("dig_plane_m", "f32", 2, "dig point the mission holds above in DIG (x_p, y_p), m; "
          "the last one held outside DIG (0 before the first)"),
    Field("nav_shift_ned_m", "f32", 3, "the estimator frame's offset from the ground-anchored mission "
          "frame (signalled resets plus detected steps), NED, m: mission = estimator - shift"),
)

STATE_FIELDS = (
    Field("started", "i32", 1, "nonzero once the ES start point was taken from the position"),
    Field("tick", "i32", 1, "250 Hz tick counter modulo ARVA_ES_TICKS_PER_ES"),
    Field("mode", "i32", 1, "mission phase: ARVA_ES_MODE_STRIP, _SEEK, _HOLD or _DIG"),
    Field("have_y", "i32", 1, "nonzero once a valid ARVA sample was taken"),
    Field("since_y", "i32", 1, "ES steps since the last valid sample, saturated at SINCE_MAX"),
    Field("shaping", "i32", 1, "nonzero while the reference shaper follows the ES target"),
    Field("stale", "i32", 1, "blind ticks in a row (the same nonzero rate triple, bit for bit), "
          "saturated at BLIND_TICKS + 1"),
    Field("ref_plane", "real", 2, "ES reference at the start of the ES interval (x_p, y_p), m"),
    Field("delta", "real", 2, "ES reference increment over the interval, interpolated per tick, m"),
    Field("phase", "real", 1, "dither phase omega t, wrapped to [-pi, pi), rad"),
    Field("alpha_e", "real", 1, "alpha filter error state (alpha_max - alpha), m^2/s"),
    Field("alpha_u_prev", "real", 1, "alpha filter previous input, m^2/s"),
    Field("speed", "real", 1, "reference speed sqrt(alpha omega), m/s"),
    Field("arg", "real", 1, "last ES argument phase + theta, rad"),
    Field("theta", "real", 1, "ES heading offset, the sum of gain(y) * (change of y_f) over the "
          "samples, wrapped to [-pi, pi), rad"),
    Field("hold", "real", 2, "loiter centre estimate held on signal loss (x_p, y_p), m"),
    Field("centre", "real", 2, "orbit schedule: loiter centre estimate at the last orbit's end "
          "(x_p, y_p), m"),
    Field("settled", "i32", 1, "orbit schedule: settled orbits counted, saturated at SETTLE_ORBITS "
          "(the small orbit while it is there)"),
    Field("strip_wp", "i32", 1, "strip search: index into the back-and-forth waypoint cycle"),
    Field("detect", "i32", 1, "strip search: samples above the detection threshold counted, each "
          "within the wait of the last (from 1 when none runs; the first signal at DETECT_SAMPLES)"),
    Field("dwell", "i32", 1, "strip search: ES steps the strips still wait for the next sample above "
          "the detection threshold (0: flying them)"),
    Field("faint", "i32", 1, "ES steps in SEEK and HOLD since the last accepted sample above the "
          "detection threshold, saturated at RESUME_STEPS (the strip search resumes there)"),
    Field("dig_target", "real", 2, "dig point the reference holds above in DIG (x_p, y_p), m"),
    Field("aperture", "i32", 1, "aperture pattern: ES steps left of it (> 0), minus the hold-off "
          "steps left after it (< 0), 0 when it may start"),
    Field("ap_centre", "real", 2, "aperture pattern: the orbit's centre, the fit's dig point at "
          "its start (x_p, y_p), m"),
    Field("ap_radius", "real", 1, "aperture pattern: orbit radius, m"),
    Field("ap_dir", "real", 2, "aperture pattern: unit vector from the centre to the orbit's "
          "current point"),
    Field("ap_rot", "real", 2, "aperture pattern: cosine and sine of the turn per ES step"),
    Field("lp_e", "real", 1, "ARVA low-pass error state"),
    Field("lp_u_prev", "real", 1, "ARVA low-pass previous input"),
    Field("y_f", "real", 1, "filtered conditioned signal 1/cbrt(|h_m|)"),
    Field("y_raw", "real", 1, "last unfiltered conditioned signal"),
    Field("sh_pos", "real", 3, "shaped reference on the plane (x_p, y_p, z_p), m"),
    Field("sh_vel", "real", 3, "shaped reference velocity, plane axes, m/s"),
    Field("sh_acc", "real", 3, "shaped reference acceleration, plane axes, m/s^2"),
    Field("last_rates", "real", 3, "body rates of the last tick, for the blind-tick check"),
    Field("nav_shift", "real", 3, "estimator frame minus mission frame, NED, m (0: the two are one)"),
    Field("nav_pred", "real", 3, "step detector: the smoothed mission-frame position of the last tick, NED, m"),
    Field("nav_track", "i32", 1, "step detector: nonzero while nav_pred follows the position"),
    Field("xy_count", "u32", 1, "xy_reset_counter of the last tick (latched when the ES starts)"),
    Field("z_count", "u32", 1, "z_reset_counter of the last tick (latched when the ES starts)"),
    Field("att", "f32", 6, "the attitude predicted over a blind stretch (euler angles, body rates), "
          "which the law flies on while blind"),
    Field("rotor", "real", 4, "the rotor thrusts the commands make (inverse mixer, clipped, rotor "
          "lag; every tick), N"),
    # one internal-model state per loop that has one, then one saturation word per loop
    # (design/loop_structure.py)
    *(Field(f"xi_{lp.name}", "real", lp.im_order, f"{lp.name} loop internal-model state")
      for lp in LOOPS if lp.has_internal_model),
    Field("sat", "i32", len(LOOPS), f"saturations of {', '.join(lp.name for lp in LOOPS)} on the "
          "last tick: bit 0 speed command, bit 1 tilt command, bit 2 actuator"),
)

STRUCTS = {"input": INPUT_FIELDS, "output": OUTPUT_FIELDS, "state": STATE_FIELDS}

#: numpy scalar type of each field kind in the flown (binary32) build.
NUMPY_TYPES = {"f32": "<f4", "real": "<f4", "i32": "<i4", "u32": "<u4"}


def numpy_dtype(fields) -> np.dtype:
    """The numpy structured dtype whose bytes equal the C struct of ``fields`` (float build)."""
    return np.dtype([(f.name, NUMPY_TYPES[f.kind]) if f.count == 1
                     else (f.name, NUMPY_TYPES[f.kind], (f.count,)) for f in fields])


#: The numpy records of the three structs (float build), shared by every implementation.
INPUT_DTYPE = numpy_dtype(INPUT_FIELDS)
OUTPUT_DTYPE = numpy_dtype(OUTPUT_FIELDS)
STATE_DTYPE = numpy_dtype(STATE_FIELDS)

@dataclass(frozen=True)
class StatusField:
    """One field of the status word: a flag (``width`` 1) or a shifted field of ``width`` bits."""

    name: str
    first: int
    width: int
    doc: str

    @property
    def c_name(self) -> str:
        return self.name if self.width == 1 else self.name + "_SHIFT"

    @property
    def c_value(self) -> str:
        return f"((uint32_t)1u << {self.first})" if self.width == 1 else str(self.first)

    @property
    def c_doc(self) -> str:
        if self.width == 1:
            return self.doc
        return f"bits {self.first}..{self.first + self.width - 1}: {self.doc}"


@dataclass(frozen=True)
class Mode:
    """One mission phase (state field ``mode``, status field MODE)."""

    name: str
    value: int
    doc: str


#: The status word of ``arva_es_output_t`` (arva_es.h, firmware/CONTROLLER.md "Status bits"),
#: field by field in bit order; the Python constants below and the C defines come from it.
STATUS_FIELDS: list[StatusField] = []
#: The mission phases in value order (firmware/CONTROLLER.md "Mission").
MODES: list[Mode] = []


def _status(name: str, first: int, width: int, doc: str) -> int:
    """Declare a status field; its Python value: the bit of a flag, the shift of a field."""
    assert not STATUS_FIELDS or first >= STATUS_FIELDS[-1].first + STATUS_FIELDS[-1].width, name
    STATUS_FIELDS.append(StatusField(name, first, width, doc))
    return 1 << first if width == 1 else first


def _mode(name: str, doc: str) -> int:
    MODES.append(Mode(name, len(MODES), doc))
    return MODES[-1].value


MODE_STRIP = _mode("STRIP", "no first signal yet, or it stayed lost: strip search over the area")
MODE_SEEK = _mode("SEEK", "extremum seeking")
MODE_HOLD = _mode("HOLD", "signal lost while seeking: the reference goes to the loiter centre")
MODE_DIG = _mode("DIG", "confident dig point: the reference goes there and holds above it")
MODE_NAMES = {m.value: m.name for m in MODES}
STATUS_MODE_BITS = max(1, (len(MODES) - 1).bit_length())

STATUS_INPUT_INVALID = _status("INPUT_INVALID", 0, 1,
                               "an input group or the reference invalid: fallback sent")
STATUS_ARVA_REJECTED = _status("ARVA_REJECTED", 1, 1, "a flagged sample was invalid")
STATUS_ARVA_ACCEPTED = _status("ARVA_ACCEPTED", 2, 1, "a flagged sample was used")
STATUS_ES_RAN = _status("ES_RAN", 3, 1, "the ES step was called on this tick")
STATUS_SAT_SHIFT = _status("SAT", 4, len(LOOPS),
                           ", ".join(loop.name for loop in LOOPS) + " saturated")
STATUS_MODE_SHIFT = _status("MODE", 8, STATUS_MODE_BITS, "ES mode after this tick")
STATUS_GROUP_SHIFT = _status("GROUP", 10, 4, "position, velocity, angles, rates invalid")
STATUS_REF_INVALID = _status("REF_INVALID", 14, 1,
                             "the reference into the low-level step was invalid")
STATUS_ARVA_GATED = _status("ARVA_GATED", 15, 1, "a flagged sample was outside the gate")
STATUS_DIG_OVER = _status("DIG_OVER", 16, 1, "DIG and the shaped reference is over the dig point")
STATUS_DIG_REFUSED = _status("DIG_REFUSED", 17, 1, "an offered dig estimate was not confident: not\n"
                             "entered, or DIG left")
STATUS_APERTURE = _status("APERTURE", 18, 1, "SEEK flies the aperture pattern around the fit's\n"
                          "dig point")
STATUS_ARVA_FAINT = _status("ARVA_FAINT", 19, 1, "STRIP: a flagged sample was valid but below the\n"
                              "detection threshold (within the EMI floor): not used")
STATUS_ARVA_PENDING = _status("ARVA_PENDING", 20, 1, "STRIP: a flagged sample above the detection\n"
                                "threshold was counted, not yet used (fewer than DETECT_SAMPLES)")
STATUS_NAV_RESET = _status("NAV_RESET", 21, 1, "a signalled estimator reset moved the mission frame's shift")
STATUS_NAV_STEP = _status("NAV_STEP", 22, 1, "an unsignalled position step was taken into the shift")
STATUS_BLIND = _status("BLIND", 23, 1, "the estimator output repeated: the law levelled the\n"
                       "attitude it predicts itself")
STATUS_MODE_MASK = ((1 << STATUS_MODE_BITS) - 1) << STATUS_MODE_SHIFT
#: The single-bit flags by name (the shifted fields are decoded by :func:`decode_status`).
STATUS_FLAGS = {f.name.lower(): 1 << f.first for f in STATUS_FIELDS if f.width == 1}


def c_defines(prefix: str, entries, column: int) -> str:
    """``#define`` lines with their doc comments aligned at ``column`` (the header's layout);
    ``entries``: (name, C value, doc or None); a doc's further lines continue under its text."""
    lines = []
    for name, value, doc in entries:
        head = f"#define {prefix}{name} {value}"
        if doc is None:
            lines.append(head)
            continue
        first, *rest = doc.split("\n")
        lines.append(f"{head.ljust(column - 1)} /**< {first}" + ("" if rest else " */"))
        for i, more in enumerate(rest):
            lines.append(" " * (column + 5) + more + (" */" if i == len(rest) - 1 else ""))
    return "\n".join(lines)


def status_defines(prefix: str = "ARVA_ES_STATUS_") -> str:
    """The C defines of the status word, with the mode field's mask after its shift."""
    entries = []
    for f in STATUS_FIELDS:
        entries.append((f.c_name, f.c_value, f.c_doc))
        if f.name == "MODE":
            mask = (1 << f.width) - 1
            entries.append(("MODE_MASK", f"((uint32_t){mask}u << {prefix}MODE_SHIFT)", None))
    return c_defines(prefix, entries, 57)


def mode_defines(prefix: str = "ARVA_ES_MODE_") -> str:
    """The C defines of the mission phases."""
    return c_defines(prefix, [(m.name, str(m.value), m.doc) for m in MODES], 29)


#: Input groups (``arva_es_input_groups``; an invalid group is NaN in the input struct).
GROUP_POSITION, GROUP_VELOCITY, GROUP_ANGLE, GROUP_RATE = 1, 2, 4, 8
GROUP_NAV = GROUP_POSITION | GROUP_VELOCITY
GROUP_ALL = 15
GROUP_NAMES = {"position": GROUP_POSITION, "velocity": GROUP_VELOCITY, "angle": GROUP_ANGLE,
               "rate": GROUP_RATE}
assert STATUS_SAT_SHIFT + len(LOOPS) <= STATUS_MODE_SHIFT, "one saturation bit per loop"


def status_mode(status):
    """The mission phase (``MODE_*``) of a status word or of an array of them."""
    return (np.asarray(status).astype(np.int64) >> STATUS_MODE_SHIFT) & ((1 << STATUS_MODE_BITS) - 1)


def decode_status(status: int) -> dict:
    """One status word in words: its mode's name, the flags set, the saturated loops and the
    invalid input groups (the Python reading of the bits the C library sets)."""
    status = int(status)
    flags = [name for name, bit in STATUS_FLAGS.items() if status & bit]
    sat = [loop.name for i, loop in enumerate(LOOPS) if status >> (STATUS_SAT_SHIFT + i) & 1]
    groups = [name for name, bit in GROUP_NAMES.items() if (status >> STATUS_GROUP_SHIFT) & bit]
    return {"mode": MODE_NAMES[int(status_mode(status))], "flags": flags, "saturated": sat,
            "invalid_groups": groups}
