"""The design values the firmware uses, named as in arva_es_config.h and firmware/CONTROLLER.md.

One function turns a :class:`design.Design` into an ordered list of :class:`Constant`; the
configuration-header template prints them and nothing else puts a number into the C.  Each
real constant is printed as the binary32 rounding of its double-precision design value, and
nothing else of that double: its last digits depend on the machine's BLAS (design/binary32.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from arva_es.design.aperture import entry_radius, pattern_steps
from arva_es.design.config import strip_lines
from arva_es.design.design import INPUT_LIMITS
from arva_es.design.firmware_spec import DIG_OVER_M, NAV_GAIN
from arva_es.design.loop_structure import LOOP_ORDER, LOOPS
from arva_es.design.vehicle import rotor_lag_gains


def c_float(value: float) -> str:
    """C literal of the binary32 rounding of ``value`` (9 significant digits round-trip)."""
    v = float(np.float32(value))
    if not math.isfinite(v):
        raise ValueError(f"value {value!r} is not finite in binary32")
    return f"{v:.8e}f"


def f32_decimal(value: float) -> str:
    """The shortest decimal that reads back as the binary32 rounding of ``value``: how a
    design value is shown in comments and text.  A function of the binary32 value only: the
    double's last digits depend on the machine's BLAS (design/binary32.py)."""
    v = np.float32(value)
    if not np.isfinite(v):
        raise ValueError(f"value {value!r} is not finite in binary32")
    return str(v)


@dataclass(frozen=True)
class Constant:
    """One ``#define ARVA_ES_<name>``: ``kind`` is ``real`` (binary32 literal) or ``int``."""

    name: str
    value: float | int
    kind: str
    doc: str
    group: str

    @property
    def macro(self) -> str:
        return f"ARVA_ES_{self.name}"

    @property
    def float32(self) -> np.float32:
        """The binary32 value the firmware uses."""
        return np.float32(self.value)

    @property
    def literal(self) -> str:
        """C literal of the binary32 value: 9 significant digits (round-trips), ``f`` suffix."""
        if self.kind == "int":
            return str(int(self.value))
        return c_float(self.value)

    @property
    def decimal(self) -> str:
        """The shortest decimal that reads back as the binary32 value, for the comment.

        A function of the literal only: the double-precision design value carries
        linear-algebra noise in its last digits (design/binary32.py), so it is not printed.
        """
        return f32_decimal(self.value) if self.kind == "real" else str(int(self.value))




def _real(group, name, value, doc):
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"design value {name} = {v!r} is not finite")
    if v != 0.0 and not np.isfinite(np.float32(v)):
        raise ValueError(f"design value {name} = {v!r} overflows binary32")
    return Constant(name, v, "real", doc, group)


def _int(group, name, value, doc):
    v = int(value)
    if not -2**31 <= v < 2**31:
        raise ValueError(f"design value {name} = {v} does not fit int32")
    return Constant(name, v, "int", doc, group)


def loop_has_internal_model(design) -> dict[str, bool]:
    """Which loops carry an internal model, in loop order (structural, not tuning)."""
    return {name: design.loops[name].has_internal_model for name in LOOP_ORDER}


def loop_sizes(design) -> dict[str, int]:
    """Length of each loop's state vector z, in loop order (structural, not tuning)."""
    return {name: int(design.loops[name].gain.shape[1]) for name in LOOP_ORDER}


def mission_constants(design) -> list[Constant]:
    """The strip pattern and the dig thresholds (firmware/CONTROLLER.md, "Mission")."""
    mis = design.config.mission
    n, dy = strip_lines(mis)
    return [
        _real("mission", "STRIP_X0", mis.area_min_m[0], "strip lines start/end at x_p = X0 or X1, m"),
        _real("mission", "STRIP_X1", mis.area_max_m[0], "far end of the strip lines, m"),
        _real("mission", "STRIP_Y0", mis.area_min_m[1], "y_p of the first strip line, m"),
        _real("mission", "STRIP_DY", dy, "distance between strip lines (<= strip_spacing_m), m"),
        _int("mission", "STRIP_WAYPOINTS", 2 * n, "strip waypoints: two per line"),
        _int("mission", "STRIP_CYCLE", 4 * n - 2, "waypoint index cycle: there and back"),
        _real("mission", "STRIP_STEP", mis.strip_speed_mps * design.es.ts,
              "strip reference move per ES step, m"),
        _real("mission", "DETECT_FIELD", design.arva.detect_field,
              "first-signal threshold on the field strength (0: any valid sample)"),
        _int("mission", "DETECT_SAMPLES", mis.detect_samples,
             "samples above DETECT_FIELD, each within DWELL_STEPS of the last, that end the strip search"),
        _int("mission", "DWELL_STEPS", design.es.dwell_steps,
             "ES steps the strips wait after a sample above DETECT_FIELD for the next"),
        _int("mission", "RESUME_STEPS", design.es.resume_steps,
             "ES steps in SEEK and HOLD without a sample above DETECT_FIELD: the strip search resumes"),
        _real("mission", "DIG_RADIUS", mis.dig_radius_m, "enter DIG at a confidence radius <= this, m"),
        _real("mission", "DIG_RELEASE_RADIUS", mis.dig_release_radius_m,
              "leave DIG at a confidence radius above this, m"),
        _real("mission", "DIG_MAX_OFFSET2", mis.dig_max_offset_m ** 2,
              "squared largest distance of a dig point from the ES reference, m^2"),
        _real("mission", "DIG_OVER2", DIG_OVER_M ** 2,
              "status DIG_OVER: shaped reference within sqrt(this) of the dig point, m^2"),
        _int("mission", "APERTURE_STEPS", pattern_steps(mis, design.es.ts),
             "ES steps of one aperture pattern and of the SEEK hold-off after it (0: none)"),
        _real("mission", "APERTURE_ENTRY_RADIUS", entry_radius(mis),
              "an unconfident fit with a radius <= this starts the pattern (-1: no pattern), m"),
        _real("mission", "APERTURE_GAIN", mis.aperture_radius_gain,
              "pattern orbit radius per metre of the fit's depth"),
        _real("mission", "APERTURE_R_MIN", mis.aperture_radius_min_m, "smallest pattern orbit radius, m"),
        _real("mission", "APERTURE_R_MAX", mis.aperture_radius_max_m, "largest pattern orbit radius, m"),
        _real("mission", "APERTURE_STEP", mis.aperture_speed_mps * design.es.ts,
              "pattern orbit arc per ES step, m"),
        _real("mission", "APERTURE_CATCH", design.shaper.v_max * design.es.ts,
              "largest reference move per ES step towards the pattern's orbit point, m"),
        _real("mission", "NAV_STEP2", mis.nav_step_m ** 2,
              "squared innovation above which a position is a frame step, m^2"),
        _real("mission", "NAV_GAIN", NAV_GAIN, "share of the innovation the step detector's prediction takes"),
        _real("mission", "NAV_LIMIT2", INPUT_LIMITS["position"] ** 2,
              "squared innovation beyond which the step detector starts again (absurd), m^2"),
    ]


#: The mixer's rows: collective thrust, then the torques about body x, y, z.
MIXER_ROWS = ("T", "tau_x", "tau_y", "tau_z")


def rotor_products(design) -> tuple[list[tuple[int, int, float]], list[list[tuple[int, int]]]]:
    """The inverse mixer as the rotor step forms it: one product per column and distinct
    binary32 magnitude, ``(column, k, magnitude)``, and per rotor its column terms
    ``(sign, product index)``.  A negative entry's product is the positive one's negation
    exactly, so ``a - p`` is ``a + m w`` bit for bit and a row costs additions only."""
    m = np.asarray(design.mixer, dtype=float)
    if m.shape != (4, 4):
        raise ValueError(f"the blind-tick rotor model needs a 4 x 4 mixer, got {m.shape}")
    m_inv = np.linalg.inv(m)
    products: list[tuple[int, int, float]] = []
    rows: list[list[tuple[int, int]]] = []
    for r in range(4):
        row = []
        for c in range(4):
            v = float(m_inv[r, c])
            if np.float32(v) == 0.0:
                raise ValueError(f"inverse mixer [{r}][{c}] is zero: every rotor must take part in every axis")
            # one product per binary32 magnitude (the design value of its first entry)
            mags = [p for p in products if p[0] == c and np.float32(p[2]) == np.float32(abs(v))]
            if not mags:
                mags = [(c, sum(p[0] == c for p in products), abs(v))]
                products.append(mags[0])
            row.append((1 if v > 0.0 else -1, products.index(mags[0])))
        rows.append(row)
    return products, rows


def rotor_constants(design) -> list[Constant]:
    """The inverse mixer's magnitudes (:func:`rotor_products`), the mixer's torque rows, the
    rotor thrust limit and the per-tick lag gains ``1 - exp(-Ts / tau)`` spinning up and down:
    the controller's model of the torques its rotors deliver of its commands (CONTROLLER.md,
    "Blind ticks")."""
    m = np.asarray(design.mixer, dtype=float)
    products, _ = rotor_products(design)
    lag_up, lag_down = rotor_lag_gains(design.config.vehicle, design.rates.ts_llc)
    out = [_real("rotors", f"MIX_INV_{c}_{k}", v, f"|inverse mixer| in column {c} ({MIXER_ROWS[c]}): "
                 f"rotor thrust per unit of {MIXER_ROWS[c]}") for c, k, v in products]
    out += [_real("rotors", f"MIX_{r}_{c}", m[r, c], f"mixer [{r}][{c}]: {MIXER_ROWS[r]} per N of rotor {c}")
            for r in range(1, 4) for c in range(4)]
    out += [_real("rotors", "ROTOR_MAX", design.limits.rotor_max_n, "largest rotor thrust, N"),
            _real("rotors", "LAG_UP", lag_up, "rotor lag per tick spinning up, 1 - exp(-Ts / tau_up)"),
            _real("rotors", "LAG_DOWN", lag_down, "rotor lag per tick spinning down, 1 - exp(-Ts / tau_down)")]
    return out


def attitude_model(lp, loop, ts: float) -> tuple[float, float]:
    """``(B_d[angle], B_d[rate])`` of a torque loop's discrete hover model (ZOH, the model its
    gain is designed on): the blind-tick predictor's attitude update.  The angle and rate rows
    must be the end of a chain of integrators (unit diagonal, nothing from the other states)
    with ``A_d[angle][rate]`` the tick ``ts`` in binary32 (the predictor multiplies by
    TS_LLC), which the hover linearisation without drag is."""
    a, b = np.asarray(loop.a_d, dtype=float), np.asarray(loop.b_d, dtype=float)[:, 0]
    i, j = lp.role_index["angle"], lp.role_index["rate"]
    rows = a[[i, j]].copy()
    rows[0, i] -= 1.0
    rows[0, j] = 0.0
    rows[1, j] -= 1.0
    if np.any(rows != 0.0):
        raise ValueError(f"{lp.name} loop: the hover model's angle and rate rows are not a double "
                         "integrator (angle' = rate, rate' = b u); the blind-tick predictor assumes one")
    if np.float32(a[i, j]) != np.float32(ts):
        raise ValueError(f"{lp.name} loop: the hover model's A_d[angle][rate] {a[i, j]!r} is not the tick {ts!r}")
    return float(b[i]), float(b[j])


def attitude_loops():
    """The torque loops by the attitude axis they hold (roll, pitch, yaw: euler_rad[k] and
    rates_body_rps[k], driven by the mixer's row k + 1), as the predictor's tables need them."""
    by_axis = {}
    for lp in LOOPS:
        if lp.actuator != "torque":
            continue
        words = {s.role: (s.field, s.axis) for s in lp.states}
        k = words["angle"][1]
        if (words["angle"] != ("euler_rad", k) or words["rate"] != ("rates_body_rps", k)
                or lp.input != MIXER_ROWS[k + 1]):
            raise ValueError(f"{lp.name} loop: angle, rate and torque must share one body axis")
        by_axis[k] = lp
    if sorted(by_axis) != [0, 1, 2]:
        raise ValueError("every attitude axis needs one torque loop")
    return [by_axis[k] for k in range(3)]


def design_constants(design) -> list[Constant]:
    """Every constant of arva_es_config.h, in the order it is printed.

    Parameters
    ----------
    design : design.Design
        A computed design.

    Returns
    -------
    list of Constant

    Raises
    ------
    ValueError
        If a value is not finite, overflows binary32 or an integer does not fit int32.
    """
    es, arva, rates, geo, lim = design.es, design.arva, design.rates, design.geometry, design.limits
    sh = design.shaper
    out = [
        _int("rates", "LLC_HZ", rates.llc_hz, "low-level (tick) rate, Hz"),
        _int("rates", "TICKS_PER_ES", rates.ticks_per_es, "ticks per ES step (llc_hz / es_hz)"),
        _real("rates", "INV_TICKS_PER_ES", 1.0 / rates.ticks_per_es,
              "fraction of an ES interval per tick, for the reference interpolation"),
        _real("es", "ALPHA_MAX", es.alpha_max, "final value of alpha, m^2/s"),
        _real("es", "KAPPA", es.kappa, "ES gain on the conditioned signal, rad"),
        _real("es", "OMEGA", es.omega, "dither (orbit) frequency, rad/s"),
        _real("es", "TS_ES", es.ts, "ES step period, s"),
        _real("es", "OMEGA_TS", es.omega_ts, "phase advance per ES step omega*Ts, rad"),
        _real("es", "ALPHA_A", es.alpha_filter.a, "alpha filter (Tustin 1/(lambda s+1)) pole a"),
        _real("es", "ALPHA_C", es.alpha_filter.c, "alpha filter error-form input gain 1-b"),
        _int("es", "TIMEOUT_STEPS", es.timeout_steps,
             "ES steps without a valid sample after which the ES holds the loiter centre"),
        _int("es", "SINCE_MAX", es.timeout_steps, "saturation of the since_y counter (= TIMEOUT_STEPS)"),
        _real("es", "HOLD_STEP", es.hold_step_m,
              "largest reference move per ES step towards the hold point, m"),
        _real("es", "PI", math.pi, "binary32(pi), phase wrap"),
        _real("es", "TWO_PI", 2.0 * math.pi, "binary32(2 pi), phase wrap"),
        _real("es", "INV_TWO_PI", 1.0 / (2.0 * math.pi), "binary32(1/(2 pi)), first heading reduced by turns"),
        _real("es", "Y4_KNEE", es.y4_knee,
              "y^4 above which the qualified EMI would exceed the heading-noise bound at KAPPA"),
        _real("es", "KAPPA_Y4", es.kappa_y4, "KAPPA * Y4_KNEE: heading gain beyond the knee times y^4"),
        _real("es", "KAPPA_ALPHA", es.kappa_alpha,
              "KAPPA * ALPHA_MAX: the heading gain is KAPPA_ALPHA / max(alpha, ALPHA_NEAR), m^2/s"),
        _real("es", "ALPHA_NEAR", es.alpha_near,
              "orbit schedule: alpha of the small orbit once the loiter centre has settled, m^2/s"),
        _real("es", "INV_OMEGA", 1.0 / es.omega, "1 / OMEGA: orbit radius per m/s of speed, s"),
        _real("es", "SETTLE_D2", es.settle_step_m ** 2,
              "orbit schedule: squared largest centre move per orbit that counts as settled, m^2"),
        _real("es", "RELEASE_D2", es.release_step_m ** 2,
              "orbit schedule: squared centre move per orbit that restores the large orbit, m^2"),
        _real("es", "Y4_SETTLE", es.y4_settle,
              "orbit schedule: y^4 above which the small orbit's heading noise under the qualified "
              "EMI would exceed the settle bound (no settling there)"),
        _int("es", "SETTLE_ORBITS", es.settle_orbits,
             "orbit schedule: settled orbits after which the small orbit is flown"),
        _real("arva", "MIN_FIELD", arva.min_field, "smallest accepted field strength"),
        _real("arva", "MAX_FIELD", arva.max_field, "largest accepted field strength"),
        _real("arva", "LP_A", arva.lowpass.a, "ARVA low-pass (Tustin) pole a"),
        _real("arva", "LP_C", arva.lowpass.c, "ARVA low-pass error-form input gain 1-b"),
        _real("arva", "GATE_STEP", arva.gate_step, "gate on y: allowed change per ES step since the last sample"),
        _real("arva", "GATE_NOISE", arva.gate_noise, "gate on y: allowed EMI change per unit of y^4"),
        _real("es", "ES_HZ", 1.0 / es.ts, "ES rate, Hz (feed-forward velocity = delta * ES_HZ)"),
        _real("shaper", "SH_KP", sh.kp, "shaper velocity demand per metre of error, 1/s"),
        _real("shaper", "SH_KV", sh.kv, "shaper acceleration demand per m/s of error, 1/s"),
        _real("shaper", "V_MAX", sh.v_max, "speed limit of the shaped reference, m/s"),
        _real("shaper", "A_MAX", sh.a_max, "acceleration limit of the shaped reference, m/s^2"),
        _real("shaper", "JERK_STEP", sh.jerk_step, "largest change of the shaper acceleration per tick, m/s^2"),
        _real("shaper", "TS_LLC", sh.ts, "low-level period, s"),
    ]
    out += mission_constants(design)
    for i in range(3):
        for j in range(3):
            out.append(_real("plane", f"R_P_{i}_{j}", geo.plane_rotation[i, j],
                             f"plane-to-NED rotation R_P[{i}][{j}]"))
    for i, axis in enumerate("NED"):
        out.append(_real("plane", f"O_P_{i}", geo.plane_origin[i], f"plane origin, {axis}, m"))
    out += [
        _real("llc", "MAX_POS_ERR", design.config.llc.max_position_error_m,
              "clamp of the position error fed to the loops, m"),
        _real("llc", "MAX_TILT", design.cascade.max_tilt,
              "largest tilt vector |(roll, pitch)| the cascade commands, rad"),
        _real("llc", "MAX_TILT_RATE", design.cascade.max_tilt_rate,
              "largest roll or pitch rate the cascade commands, rad/s"),
        _real("llc", "HOVER_THRUST", lim.hover_thrust_n,
              "hover thrust M g, N (vertical loop offset and the safe output)"),
        _int("llc", "BLIND_TICKS", design.rates.blind_ticks,
             "blind ticks (the rate triple repeating) after which position and velocity count as "
             "invalid; the attitude hold goes on"),
        _real("llc", "INPUT_LIMIT_POSITION", INPUT_LIMITS["position"], "input check |position|, m"),
        _real("llc", "INPUT_LIMIT_VELOCITY", INPUT_LIMITS["velocity"], "input check |velocity|, m/s"),
        _real("llc", "INPUT_LIMIT_ANGLE", INPUT_LIMITS["angle"], "input check |angle|, rad"),
        _real("llc", "INPUT_LIMIT_RATE", INPUT_LIMITS["rate"], "input check |rate|, rad/s"),
    ]
    out += rotor_constants(design)
    attitude = {lp.name for lp in attitude_loops()}
    for lp in LOOPS:
        name = lp.name
        loop = design.loops[name]
        grp = f"loop:{name}"
        up = name.upper()
        kn = -np.asarray(loop.gain, dtype=float)[0]
        for j, (k, s) in enumerate(zip(kn, loop.state_names)):
            out.append(_real(grp, f"{up}_KN_{j}", k, f"{name} loop -K[{j}] (state {s})"))
        out.append(_real(grp, f"{up}_U_MIN", loop.u_min, f"{name} loop lower saturation of {loop.input_name}"))
        out.append(_real(grp, f"{up}_U_MAX", loop.u_max, f"{name} loop upper saturation of {loop.input_name}"))
        ax = design.cascade.axes.get(name)
        if ax is not None:
            out.append(_real(grp, f"{up}_KPV", ax.kpv, f"{name} cascade: position error to velocity "
                             "command, KN[0]/KN[1], 1/s"))
            if name != "vertical":    # the vertical loop's are its gains KN[2..4]
                for j, k in enumerate(ax.ki):
                    out.append(_real(grp, f"{up}_KI_{j}", k, f"{name} cascade: internal model "
                                     f"state {j} to tilt, -KN[{j + 4}]/KN[2], rad"))
                out.append(_real(grp, f"{up}_GT", ax.gt, f"{name} cascade: velocity error to tilt "
                                 "command, KN[1]/KN[2], rad/(m/s)"))
                out.append(_real(grp, f"{up}_AFF", ax.aff, f"{name} cascade: tilt per m/s^2 of "
                                 "reference acceleration (feed-forward), rad/(m/s^2)"))
                out.append(_real(grp, f"{up}_GR", ax.gr, f"{name} cascade: tilt error to tilt-rate "
                                 "command, KN[2]/KN[3], 1/s"))
        if name in attitude:
            bd_a, bd_r = attitude_model(lp, loop, design.rates.ts_llc)
            out += [_real(grp, f"{up}_BD_ANGLE", bd_a, f"{name} hover model B_d[angle], per unit of {loop.input_name}"),
                    _real(grp, f"{up}_BD_RATE", bd_r, f"{name} hover model B_d[rate], per unit of {loop.input_name}")]
        if lp.has_internal_model:
            dphi, gd = loop.im_delta, loop.im_g_d
            for r in range(lp.im_order):
                for c in range(lp.im_order):
                    out.append(_real(grp, f"{up}_DPHI_{r}_{c}", dphi[r, c],
                                     f"{name} internal model Phi_d - I, [{r}][{c}]"))
            for r in range(lp.im_order):
                out.append(_real(grp, f"{up}_GD_{r}", gd[r, 0], f"{name} internal model G_d[{r}]"))
    names = [c.name for c in out]
    assert len(names) == len(set(names)), "duplicate constant name"
    return out
