"""Model-in-the-loop reference: the flight controller in numpy float32, operation by operation.

This is the executable form of firmware/CONTROLLER.md, written from that document and the
:class:`design.Design` alone (never from the C templates), so that the generated C and this
module are two independent implementations of one specification that must agree to the bit.

Every value is a ``np.float32`` scalar (or a Python ``int`` for the integer words); every
constant is built once as ``np.float32(design value)``; sums are written as explicit
left-to-right additions in the order of the specification; nothing goes through ``math``,
BLAS or float64.  The state lives in one STATE_DTYPE record, addressed word by word.
"""

from __future__ import annotations

import numpy as np

from arva_es.design.aperture import entry_radius, pattern_steps
from arva_es.design.config import strip_lines
from arva_es.design.design import BLIND_MAX_S, INPUT_LIMITS, TRIG_RANGE
from arva_es.design.firmware_spec import DIG_OVER_M, NAV_GAIN

from .float32 import HALF, ONE, ZERO, cbrtf, cosf, from_u32, isfinite32, sinf, u32, wrap_pi
from .protocol import (
    GROUP_ALL,
    GROUP_ANGLE,
    GROUP_NAV,
    GROUP_POSITION,
    GROUP_RATE,
    GROUP_VELOCITY,
    STATUS_ARVA_GATED,
    STATUS_GROUP_SHIFT,
    STATUS_REF_INVALID,
    INPUT_DTYPE,
    MODE_DIG,
    MODE_HOLD,
    MODE_SEEK,
    MODE_STRIP,
    OUTPUT_DTYPE,
    STATE_DTYPE,
    STATUS_ARVA_ACCEPTED,
    STATUS_APERTURE,
    STATUS_ARVA_FAINT,
    STATUS_ARVA_PENDING,
    STATUS_ARVA_REJECTED,
    STATUS_BLIND,
    STATUS_DIG_OVER,
    STATUS_DIG_REFUSED,
    STATUS_ES_RAN,
    STATUS_INPUT_INVALID,
    STATUS_MODE_SHIFT,
    STATUS_NAV_RESET,
    STATUS_NAV_STEP,
    STATUS_SAT_SHIFT,
    word_names,
)

f32 = np.float32

#: The loops as CONTROLLER.md specifies them, written here independently of
#: design/loop_structure.py (tests/host_sim/controllers/test_mil.py checks the two against each other):
#: their order (output and saturation index), and the loops with an internal model.
LOOP_ORDER = ("roll", "pitch", "yaw", "vertical")
IM_LOOPS = ("roll", "pitch", "vertical")

# --------------------------------------------------------------------------- state words

_WORDS = {name: i for i, name in enumerate(word_names(STATE_DTYPE))}
_STARTED, _TICK, _MODE, _HAVE_Y, _SINCE_Y = (_WORDS[n] for n in
                                               ("started", "tick", "mode", "have_y", "since_y"))
_REF = (_WORDS["ref_plane[0]"], _WORDS["ref_plane[1]"])
_PHASE, _ALPHA_E, _ALPHA_U_PREV, _SPEED, _ARG = (
    _WORDS[n] for n in ("phase", "alpha_e", "alpha_u_prev", "speed", "arg"))
_THETA = _WORDS["theta"]
_HOLD = (_WORDS["hold[0]"], _WORDS["hold[1]"])
_CENTRE = (_WORDS["centre[0]"], _WORDS["centre[1]"])
_SETTLED = _WORDS["settled"]
_STRIP_WP = _WORDS["strip_wp"]
_DETECT, _DWELL, _FAINT = _WORDS["detect"], _WORDS["dwell"], _WORDS["faint"]
_DIG_TARGET = (_WORDS["dig_target[0]"], _WORDS["dig_target[1]"])
_APERTURE = _WORDS["aperture"]
_AP_CENTRE = (_WORDS["ap_centre[0]"], _WORDS["ap_centre[1]"])
_AP_RADIUS = _WORDS["ap_radius"]
_AP_DIR = (_WORDS["ap_dir[0]"], _WORDS["ap_dir[1]"])
_AP_ROT = (_WORDS["ap_rot[0]"], _WORDS["ap_rot[1]"])
_DELTA = (_WORDS["delta[0]"], _WORDS["delta[1]"])
_LP_E, _LP_U_PREV, _Y_F, _Y_RAW = (_WORDS[n] for n in ("lp_e", "lp_u_prev", "y_f", "y_raw"))
_XI = {name: tuple(_WORDS[f"xi_{name}[{r}]"] for r in range(3)) for name in IM_LOOPS}
_SAT = tuple(_WORDS[f"sat[{i}]"] for i in range(len(LOOP_ORDER)))
_SHAPING = _WORDS["shaping"]
_STALE = _WORDS["stale"]
_LAST_RATES = tuple(_WORDS[f"last_rates[{i}]"] for i in range(3))
_ATT = tuple(_WORDS[f"att[{i}]"] for i in range(6))
_ROTOR = tuple(_WORDS[f"rotor[{i}]"] for i in range(4))
#: The attitude loops by body axis (roll, pitch, yaw: euler and rate word k, torque k).
_ATT_LOOPS = ("roll", "pitch", "yaw")
_SH_POS, _SH_VEL, _SH_ACC = (tuple(_WORDS[f"{n}[{i}]"] for i in range(3))
                             for n in ("sh_pos", "sh_vel", "sh_acc"))
_NAV_SHIFT, _NAV_PRED = (tuple(_WORDS[f"{n}[{i}]"] for i in range(3)) for n in ("nav_shift", "nav_pred"))
_NAV_TRACK, _XY_COUNT, _Z_COUNT = (_WORDS[n] for n in ("nav_track", "xy_count", "z_count"))

_IN = {name: i for i, name in enumerate(word_names(INPUT_DTYPE))}
_OUT = {name: i for i, name in enumerate(word_names(OUTPUT_DTYPE))}


def _limit_norm(v, lim) -> tuple[list, int]:
    """``arva_es_limit_norm``: v scaled to length lim if longer (sum of squares left to right);
    the flag says whether it was (never for NaN)."""
    n2 = v[0] * v[0]
    for c in v[1:]:
        n2 = n2 + c * c
    if n2 > lim * lim:
        g = lim / np.sqrt(n2)
        return [c * g for c in v], 1
    return list(v), 0


class _Loop:
    """Binary32 constants of one low-level loop: ``KN = -K``, limits and the delta-form model."""

    def __init__(self, loop, offset: float):
        self.kn = tuple(f32(-float(k)) for k in np.asarray(loop.gain).ravel())
        self.u_min = f32(loop.u_min)
        self.u_max = f32(loop.u_max)
        self.offset = f32(offset)
        if loop.has_internal_model:
            self.dphi = tuple(tuple(f32(v) for v in row) for row in np.asarray(loop.im_delta))
            self.gd = tuple(f32(v) for v in np.asarray(loop.im_g_d).ravel())
        else:
            self.dphi = self.gd = None


class MILController:
    """The controller of CONTROLLER.md in numpy float32 (the reference of the comparison).

    Parameters
    ----------
    design : design.Design
        Source of every constant (rounded once to binary32).
    """

    name = "mil"

    def __init__(self, design):
        es, arva, geo = design.es, design.arva, design.geometry
        self.ticks_per_es = int(design.rates.ticks_per_es)
        self.inv_ticks_per_es = f32(1.0 / design.rates.ticks_per_es)
        self.timeout_steps = int(es.timeout_steps)
        self.since_max = self.timeout_steps
        self.alpha_max = f32(es.alpha_max)
        self.alpha_a = f32(es.alpha_filter.a)
        self.alpha_c = f32(es.alpha_filter.c)
        self.omega = f32(es.omega)
        self.kappa = f32(es.kappa)
        self.kappa_y4 = f32(es.kappa_y4)
        self.kappa_alpha = f32(es.kappa_alpha)
        self.alpha_near = f32(es.alpha_near)
        self.inv_omega = f32(1.0 / es.omega)
        self.settle_d2 = f32(es.settle_step_m ** 2)
        self.release_d2 = f32(es.release_step_m ** 2)
        self.settle_orbits = int(es.settle_orbits)
        self.y4_settle = f32(es.y4_settle)
        self.inv_two_pi = f32(1.0 / (2.0 * np.pi))
        self.ts_es = f32(es.ts)
        self.omega_ts = f32(es.omega_ts)
        self.hold_step = f32(es.hold_step_m)
        mis = design.config.mission
        n_lines, dy = strip_lines(mis)
        self.strip_waypoints, self.strip_cycle = 2 * n_lines, 4 * n_lines - 2
        self.strip_x0, self.strip_x1 = f32(mis.area_min_m[0]), f32(mis.area_max_m[0])
        self.strip_y0, self.strip_dy = f32(mis.area_min_m[1]), f32(dy)
        self.strip_step = f32(mis.strip_speed_mps * es.ts)
        self.detect_field = f32(arva.detect_field)
        self.detect_samples = int(mis.detect_samples)
        self.resume_steps = int(es.resume_steps)
        self.dwell_steps = int(es.dwell_steps)
        self.dig_threshold = f32(mis.dig_radius_m)
        self.dig_release_radius = f32(mis.dig_release_radius_m)
        self.dig_max_offset2 = f32(mis.dig_max_offset_m ** 2)
        self.dig_over2 = f32(DIG_OVER_M ** 2)
        self.aperture_steps = pattern_steps(mis, es.ts)
        self.aperture_entry = f32(entry_radius(mis))
        self.aperture_gain = f32(mis.aperture_radius_gain)
        self.aperture_r_min = f32(mis.aperture_radius_min_m)
        self.aperture_r_max = f32(mis.aperture_radius_max_m)
        self.aperture_step = f32(mis.aperture_speed_mps * es.ts)
        self.aperture_catch = f32(design.shaper.v_max * es.ts)
        self.nav_step2 = f32(mis.nav_step_m ** 2)
        self.nav_gain = f32(NAV_GAIN)
        self.nav_limit2 = f32(INPUT_LIMITS["position"] ** 2)
        self.pi = f32(np.pi)
        self.two_pi = f32(2.0 * np.pi)
        self.lp_a = f32(arva.lowpass.a)
        self.lp_c = f32(arva.lowpass.c)
        self.min_field = f32(arva.min_field)
        self.max_field = f32(arva.max_field)
        self.r_p = tuple(tuple(f32(v) for v in row) for row in np.asarray(geo.plane_rotation))
        self.o_p = tuple(f32(v) for v in np.asarray(geo.plane_origin))
        self.max_pos_err = f32(design.config.llc.max_position_error_m)
        self.hover_thrust = f32(design.limits.hover_thrust_n)
        # the blind ticks' rotor model and attitude prediction (CONTROLLER.md, "Blind ticks")
        veh, ts = design.config.vehicle, design.rates.ts_llc
        mix = np.asarray(design.mixer, dtype=float)         # rows T, tau_x, tau_y, tau_z
        self.mix = tuple(tuple(f32(v) for v in row) for row in mix)
        self.mix_inv = tuple(tuple(f32(v) for v in row) for row in np.linalg.inv(mix))
        self.rotor_max = f32(design.limits.rotor_max_n)
        self.rotor_mid = f32(0.5) * self.rotor_max
        self.lag_up = f32(1.0 - np.exp(-ts / veh.motor_tau_up_s))
        self.lag_down = f32(1.0 - np.exp(-ts / veh.motor_tau_down_s))
        self.blind_ticks = int(round(BLIND_MAX_S * design.rates.llc_hz))
        self.att_model = []
        for name in _ATT_LOOPS:          # angle, rate: states 2, 3 of a lateral loop, 0, 1 of yaw
            a, b = np.asarray(design.loops[name].a_d, float), np.asarray(design.loops[name].b_d, float).ravel()
            i, j = (0, 1) if name == "yaw" else (2, 3)
            self.att_model.append((f32(b[i]), f32(b[j])))       # A_d[i][j] is the tick
        self.input_limits = tuple(f32(INPUT_LIMITS[g])
                                  for g in ("position", "velocity", "angle", "rate"))
        self.gate_step = f32(arva.gate_step)
        self.gate_noise = f32(arva.gate_noise)
        self.es_hz = f32(1.0 / es.ts)
        self.trig_range = f32(TRIG_RANGE)
        sh = design.shaper
        self.sh_kp, self.sh_kv = f32(sh.kp), f32(sh.kv)
        self.v_max, self.a_max, self.jerk_step = f32(sh.v_max), f32(sh.a_max), f32(sh.jerk_step)
        self.ts_llc = f32(sh.ts)
        cas = design.cascade
        self.max_tilt, self.max_tilt_rate = f32(cas.max_tilt), f32(cas.max_tilt_rate)
        self.kpv = {name: f32(ax.kpv) for name, ax in cas.axes.items()}
        self.gt = {name: f32(cas.axes[name].gt) for name in ("roll", "pitch")}
        self.gr = {name: f32(cas.axes[name].gr) for name in ("roll", "pitch")}
        self.aff = {name: f32(cas.axes[name].aff) for name in ("roll", "pitch")}
        self.ki = {name: tuple(f32(k) for k in cas.axes[name].ki) for name in ("roll", "pitch")}
        self.loops = {name: _Loop(design.loops[name],
                                  design.limits.hover_thrust_n if name == "vertical" else 0.0)
                      for name in LOOP_ORDER}
        self._buf = np.zeros(1, STATE_DTYPE)
        self._f = self._buf.view(np.float32)
        self._i = self._buf.view(np.int32)

    # ------------------------------------------------------------------ Controller protocol

    def reset(self) -> None:
        """Every state word zero (mode STRIP), as ``arva_es_reset``."""
        self._buf[...] = np.zeros(1, STATE_DTYPE)

    def state(self) -> np.ndarray:
        """A copy of the state as a 0-d STATE_DTYPE array."""
        return self._buf[0:1].reshape(()).copy()

    def set_state(self, state: np.ndarray) -> None:
        """Overwrite the state with a STATE_DTYPE record (tests drive single steps with it)."""
        self._buf[...] = np.asarray(state, dtype=STATE_DTYPE).reshape(1)

    def tick(self, inp: np.ndarray) -> np.ndarray:
        """One 250 Hz call of ``arva_es_tick``; returns a 0-d OUTPUT_DTYPE array."""
        out = np.zeros(1, OUTPUT_DTYPE)
        x = np.asarray(inp, dtype=INPUT_DTYPE).reshape(1).view(np.float32)
        xi = x.view(np.int32)
        of = out.view(np.float32)
        s, si = self._f, self._i
        status = 0
        groups = self.input_groups(x)
        nav_ok = (groups & GROUP_NAV) == GROUP_NAV
        was_blind = si[_STALE] != 0
        blind = self._blind(x, groups)
        if si[_TICK] < 0 or si[_TICK] >= self.ticks_per_es:
            si[_TICK] = 0
        status = self.nav_frame(x, nav_ok)
        if not si[_STARTED] and nav_ok:
            s[_REF[0]], s[_REF[1]] = self.ned_to_plane(self.mission_pos(x))
            si[_XY_COUNT], si[_Z_COUNT] = xi[_IN["xy_reset_counter"]], xi[_IN["z_reset_counter"]]
            s[_CENTRE[0]], s[_CENTRE[1]] = s[_REF[0]], s[_REF[1]]
            si[_STARTED] = 1
        if si[_STARTED]:
            if xi[_IN["arva_new"]]:
                status |= self.arva_sample(x[_IN["field_strength"]])
            if si[_TICK] == 0:
                self._sanitise()
                self._shift_check()
                status |= self.mission_update(x)
                status |= self.es_step()
            frac = f32(int(si[_TICK])) * self.inv_ticks_per_es
            target = (s[_REF[0]] + frac * s[_DELTA[0]], s[_REF[1]] + frac * s[_DELTA[1]], ZERO)
            vff = (s[_DELTA[0]] * self.es_hz, s[_DELTA[1]] * self.es_hz, ZERO)
            si[_TICK] = si[_TICK] + 1
            if si[_TICK] >= self.ticks_per_es:
                si[_TICK] = 0
            if nav_ok:
                if not si[_SHAPING] or (was_blind and not blind) or not self._shaper_ok():
                    self._shaper_start(x)
                self._shaper_step(target, vff)
            else:
                si[_SHAPING] = 0
        ref_ned = self.plane3_to_ned(tuple(s[w] for w in _SH_POS))
        ref_ned = tuple(ref_ned[i] + s[_NAV_SHIFT[i]] for i in range(3))     # the estimator's frame
        status |= self._llc(x, groups, blind or was_blind, ref_ned, self._rotate_to_ned(_SH_VEL),
                            self._rotate_to_ned(_SH_ACC), of)
        of[_OUT["ref_ned_m[0]"]], of[_OUT["ref_ned_m[1]"]], of[_OUT["ref_ned_m[2]"]] = ref_ned
        of[_OUT["ref_plane_m[0]"]], of[_OUT["ref_plane_m[1]"]] = s[_SH_POS[0]], s[_SH_POS[1]]
        of[_OUT["dig_plane_m[0]"]], of[_OUT["dig_plane_m[1]"]] = s[_DIG_TARGET[0]], s[_DIG_TARGET[1]]
        if si[_APERTURE] > 0:
            status |= STATUS_APERTURE
        for i in range(3):
            of[_OUT[f"nav_shift_ned_m[{i}]"]] = s[_NAV_SHIFT[i]]
        if si[_MODE] == MODE_DIG:
            dx = s[_SH_POS[0]] - s[_DIG_TARGET[0]]
            dy = s[_SH_POS[1]] - s[_DIG_TARGET[1]]
            if dx * dx + dy * dy <= self.dig_over2:
                status |= STATUS_DIG_OVER
        status |= (int(si[_MODE]) << STATUS_MODE_SHIFT) & (3 << STATUS_MODE_SHIFT)
        out.view(np.uint32)[_OUT["status"]] = status
        return out.reshape(())

    def _sanitise(self) -> None:
        """``arva_es_sanitise``: the mission's and the ES step's words, back in range (at each ES step)."""
        s, si = self._f, self._i
        if si[_MODE] < MODE_STRIP or si[_MODE] > MODE_DIG:
            si[_MODE] = MODE_STRIP
        if si[_STRIP_WP] < 0 or si[_STRIP_WP] >= self.strip_cycle:
            si[_STRIP_WP] = 0
        if si[_DWELL] < 0 or si[_DWELL] > self.dwell_steps:
            si[_DWELL] = 0
        if si[_FAINT] < 0 or si[_FAINT] > self.resume_steps:
            si[_FAINT] = 0
        if si[_SINCE_Y] < 0 or si[_SINCE_Y] > self.since_max:
            si[_SINCE_Y] = self.since_max
        if si[_SETTLED] < 0 or si[_SETTLED] > self.settle_orbits:
            si[_SETTLED] = 0
        if si[_APERTURE] < -self.aperture_steps or si[_APERTURE] > self.aperture_steps:
            si[_APERTURE] = 0
        if not (s[_PHASE] >= -self.pi and s[_PHASE] < self.pi):
            s[_PHASE] = ZERO
        if not (s[_THETA] >= -self.pi and s[_THETA] < self.pi):
            s[_THETA] = ZERO

    def _shift_check(self) -> None:
        """A corrupted shift word is 0 again (at each ES step)."""
        s, lp = self._f, self.input_limits[0]
        for w in _NAV_SHIFT:
            if not (-lp <= s[w] <= lp):
                s[w] = ZERO

    def mission_pos(self, x) -> tuple:
        """The input position in the mission frame, estimator less shift."""
        return tuple(x[i] - self._f[_NAV_SHIFT[i]] for i in range(3))

    def nav_frame(self, x, nav_ok: bool) -> int:
        """The mission frame (CONTROLLER.md, "Mission frame"): signalled resets, then the
        unsignalled step detector (its prediction in the estimator's frame); the status bits."""
        s, si = self._f, self._i
        xi = x.view(np.int32)
        lp = self.input_limits[0]
        bits = 0
        cxy, cz = xi[_IN["xy_reset_counter"]], xi[_IN["z_reset_counter"]]
        if si[_STARTED] and (cxy != si[_XY_COUNT] or cz != si[_Z_COUNT]):
            dx, dy, dz = x[_IN["delta_xy_m[0]"]], x[_IN["delta_xy_m[1]"]], x[_IN["delta_z_m"]]
            if cxy != si[_XY_COUNT]:
                si[_XY_COUNT] = cxy
                if -lp <= dx <= lp and -lp <= dy <= lp:
                    for i, d in ((0, dx), (1, dy)):
                        s[_NAV_SHIFT[i]] = s[_NAV_SHIFT[i]] + d
                        s[_NAV_PRED[i]] = s[_NAV_PRED[i]] + d
                    bits = STATUS_NAV_RESET
            if cz != si[_Z_COUNT]:
                si[_Z_COUNT] = cz
                if -lp <= dz <= lp:
                    s[_NAV_SHIFT[2]] = s[_NAV_SHIFT[2]] + dz
                    s[_NAV_PRED[2]] = s[_NAV_PRED[2]] + dz
                    bits = STATUS_NAV_RESET
        if nav_ok and si[_STALE] == 0:
            pred = [s[_NAV_PRED[i]] + x[3 + i] * self.ts_llc for i in range(3)]
            e = [x[i] - pred[i] for i in range(3)]
            e2 = (e[0] * e[0] + e[1] * e[1]) + e[2] * e[2]
            if si[_NAV_TRACK] and e2 <= self.nav_step2:
                for i in range(3):
                    s[_NAV_PRED[i]] = pred[i] + self.nav_gain * e[i]
            else:                                   # start from here: after a step, an absurd
                if si[_NAV_TRACK] and e2 <= self.nav_limit2:     # or NaN jump, or on the first tick
                    for i in range(3):
                        s[_NAV_SHIFT[i]] = s[_NAV_SHIFT[i]] + e[i]
                    bits |= STATUS_NAV_STEP
                for i in range(3):
                    s[_NAV_PRED[i]] = x[i]
                si[_NAV_TRACK] = 1
        else:
            si[_NAV_TRACK] = 0
        return bits

    # ------------------------------------------------------------------ the pieces

    def plane_to_ned(self, xy) -> tuple[np.float32, np.float32, np.float32]:
        """``(R_P[i][0] x_p + R_P[i][1] y_p) + O_P[i]``, as ``arva_es_plane_to_ned``."""
        xp, yp = f32(xy[0]), f32(xy[1])
        r, o = self.r_p, self.o_p
        return tuple((r[i][0] * xp + r[i][1] * yp) + o[i] for i in range(3))

    def _rotate_to_ned(self, words) -> tuple[np.float32, np.float32, np.float32]:
        """A plane vector of the state in NED, ``R_P v`` (``arva_es_rotate_to_ned``)."""
        r, v = self.r_p, [self._f[w] for w in words]
        return tuple((r[i][0] * v[0] + r[i][1] * v[1]) + r[i][2] * v[2] for i in range(3))

    def plane3_to_ned(self, p) -> tuple[np.float32, np.float32, np.float32]:
        """``((R_P[i][0] p0 + R_P[i][1] p1) + R_P[i][2] p2) + O_P[i]`` (``arva_es_plane3_to_ned``)."""
        r, o = self.r_p, self.o_p
        return tuple(((r[i][0] * p[0] + r[i][1] * p[1]) + r[i][2] * p[2]) + o[i] for i in range(3))

    def ned_to_plane3(self, ned) -> tuple[np.float32, np.float32, np.float32]:
        """``R_P^T (p - O_P)``, all three coordinates, as ``arva_es_ned_to_plane3``."""
        r, o = self.r_p, self.o_p
        d0, d1, d2 = (f32(ned[i]) - o[i] for i in range(3))
        return tuple((r[0][i] * d0 + r[1][i] * d1) + r[2][i] * d2 for i in range(3))

    def ned_to_plane(self, ned) -> tuple[np.float32, np.float32]:
        """Inverse transform (``R_P^T (p - O_P)``), as ``arva_es_ned_to_plane``."""
        return self.ned_to_plane3(ned)[:2]

    def _trig_arg(self, v):
        return v if (v >= -self.trig_range and v <= self.trig_range) else ZERO

    def _heading_gain(self, yo):
        s = self._f
        target = s[_ALPHA_U_PREV]                            # the orbit the ES flies to
        alpha = target - s[_ALPHA_E]                         # alpha of the last ES step
        den = target if alpha < target else alpha
        ks = self.kappa_alpha / (den if den >= self.alpha_near else self.alpha_near)
        y4 = (yo * yo) * (yo * yo)
        return ks if ks * y4 <= self.kappa_y4 else self.kappa_y4 / y4

    def _heading_wrap(self, t):
        if t >= self.pi:
            t = t - self.two_pi
        if t < -self.pi:
            t = t + self.two_pi
        return t if (t >= -self.pi and t < self.pi) else ZERO

    def _heading_start(self, y):
        x = self._trig_arg(self.kappa * y)
        n = int(x * self.inv_two_pi + (HALF if x >= ZERO else -HALF))   # C: truncation
        return self._heading_wrap(x - f32(n) * self.two_pi)

    def _heading_update(self, yo) -> None:
        s = self._f
        with np.errstate(invalid="ignore", over="ignore"):   # corrupted words: NaN, as in C
            inc = self._heading_gain(yo) * (s[_Y_F] - yo)
        if inc > self.pi:
            inc = self.pi
        elif inc < -self.pi:
            inc = -self.pi
        elif not (inc <= self.pi):          # NaN
            inc = ZERO
        s[_THETA] = self._heading_wrap(s[_THETA] + inc)

    def arva_sample(self, h) -> int:
        """One ARVA sample (``arva_es_arva_sample``); returns the status bits it set."""
        h = f32(h)
        s, si = self._f, self._i
        if not (h >= self.min_field and h <= self.max_field):
            return STATUS_ARVA_REJECTED
        if si[_MODE] == MODE_STRIP:                  # the first signal
            if h < self.detect_field:
                return STATUS_ARVA_FAINT
            si[_DETECT] = si[_DETECT] + 1 if si[_DWELL] > 0 else 1
            if si[_DETECT] < self.detect_samples:
                si[_DWELL] = self.dwell_steps
                return STATUS_ARVA_PENDING
            si[_MODE] = MODE_SEEK
            si[_SINCE_Y] = self.timeout_steps        # the filter starts as after a loss
        y = ONE / cbrtf(h)
        if not si[_HAVE_Y] or si[_SINCE_Y] >= self.timeout_steps:
            s[_LP_E] = ZERO
            s[_LP_U_PREV] = y
            s[_Y_F] = y
            if not si[_HAVE_Y]:
                s[_THETA] = self._heading_start(y)
        else:
            yp = s[_LP_U_PREV]
            gate = self.gate_step * f32(int(si[_SINCE_Y])) + self.gate_noise * ((yp * yp) * (yp * yp))
            d = y - yp
            if not (d <= gate and d >= -gate):
                return STATUS_ARVA_GATED
            yo = s[_Y_F]
            e = self.lp_a * s[_LP_E] + self.lp_c * (y - s[_LP_U_PREV])
            s[_LP_E] = e
            s[_LP_U_PREV] = y
            s[_Y_F] = y - e
            self._heading_update(yo)
        si[_HAVE_Y] = 1
        si[_SINCE_Y] = 0
        s[_Y_RAW] = y
        if h >= self.detect_field:
            si[_FAINT] = 0
        return STATUS_ARVA_ACCEPTED

    def _approach(self, tx, ty, step) -> bool:
        """Next interval straight towards ``(tx, ty)``, at most ``step``; True if it gets there."""
        s = self._f
        dx = tx - s[_REF[0]]
        dy = ty - s[_REF[1]]
        d = np.sqrt(dx * dx + dy * dy)
        if d <= step:
            s[_DELTA[0]], s[_DELTA[1]] = dx, dy
            return True
        g = step / d
        s[_DELTA[0]] = dx * g
        s[_DELTA[1]] = dy * g
        return False

    def _strip_step(self) -> None:
        si = self._i
        j = int(si[_STRIP_WP])
        k = j if j < self.strip_waypoints else self.strip_cycle - j
        line = k // 2
        x = self.strip_x0 if (line + k) % 2 == 0 else self.strip_x1
        y = self.strip_y0 + f32(line) * self.strip_dy
        if self._approach(x, y, self.strip_step):
            si[_STRIP_WP] = j + 1 if j + 1 < self.strip_cycle else 0

    def _dig_confident(self, x, limit) -> bool:
        s = self._f
        r = x[_IN["dig_radius_m"]]
        dx = x[_IN["dig_plane_m[0]"]] - s[_REF[0]]
        dy = x[_IN["dig_plane_m[1]"]] - s[_REF[1]]
        with np.errstate(over="ignore"):                 # a huge offset overflows to Inf, as in C
            return bool(r >= ZERO and r <= limit and dx * dx + dy * dy <= self.dig_max_offset2)

    def mission_update(self, x) -> int:
        """The DIG transitions before each ES step (CONTROLLER.md, "Mission"); status bits."""
        s, si = self._f, self._i
        offered = x.view(np.int32)[_IN["dig_valid"]] != 0
        if si[_MODE] == MODE_DIG:
            if offered and self._dig_confident(x, self.dig_release_radius):
                mx = x[_IN["dig_plane_m[0]"]] - s[_DIG_TARGET[0]]
                my = x[_IN["dig_plane_m[1]"]] - s[_DIG_TARGET[1]]
                if mx * mx + my * my <= self.dig_release_radius * self.dig_release_radius:
                    if self._dig_confident(x, self.dig_threshold):
                        s[_DIG_TARGET[0]] = x[_IN["dig_plane_m[0]"]]
                        s[_DIG_TARGET[1]] = x[_IN["dig_plane_m[1]"]]
                    return 0
            si[_MODE] = MODE_SEEK
            si[_FAINT] = 0
            s[_ALPHA_E] = ZERO
            s[_ALPHA_U_PREV] = ZERO
            s[_SPEED] = ZERO
            return STATUS_DIG_REFUSED
        if not offered:
            return 0
        if si[_MODE] in (MODE_SEEK, MODE_HOLD) and self._dig_confident(x, self.dig_threshold):
            s[_DIG_TARGET[0]] = x[_IN["dig_plane_m[0]"]]
            s[_DIG_TARGET[1]] = x[_IN["dig_plane_m[1]"]]
            si[_MODE] = MODE_DIG
            si[_APERTURE] = 0
            return 0
        if si[_MODE] == MODE_SEEK and si[_APERTURE] == 0 and self._dig_confident(x, self.aperture_entry):
            self._aperture_start(x)
        return STATUS_DIG_REFUSED

    def _aperture_start(self, x) -> None:
        """The aperture pattern's orbit around the fit's dig point (CONTROLLER.md, "Aperture
        pattern"): radius from the fit's depth, entered from the reference's side."""
        s, si = self._f, self._i
        cx, cy = x[_IN["dig_plane_m[0]"]], x[_IN["dig_plane_m[1]"]]
        dx = s[_REF[0]] - cx
        dy = s[_REF[1]] - cy
        d = np.sqrt(dx * dx + dy * dy)
        with np.errstate(invalid="ignore", over="ignore"):       # a NaN or huge depth, as in C
            r = self.aperture_gain * x[_IN["dig_depth_m"]]
        if not r >= self.aperture_r_min:
            r = self.aperture_r_min
        elif r > self.aperture_r_max:
            r = self.aperture_r_max
        if d > ZERO:
            s[_AP_DIR[0]] = dx / d
            s[_AP_DIR[1]] = dy / d
        else:
            s[_AP_DIR[0]], s[_AP_DIR[1]] = ONE, ZERO
        turn = self.aperture_step / r
        s[_AP_ROT[0]] = cosf(turn)
        s[_AP_ROT[1]] = sinf(turn)
        s[_AP_CENTRE[0]], s[_AP_CENTRE[1]] = cx, cy
        s[_AP_RADIUS] = r
        si[_APERTURE] = self.aperture_steps

    def _aperture_step(self) -> None:
        """One ES step of the pattern; after the last one the ES restarts, orbit from zero."""
        s, si = self._f, self._i
        ux, uy = s[_AP_DIR[0]], s[_AP_DIR[1]]
        nx = ux * s[_AP_ROT[0]] - uy * s[_AP_ROT[1]]
        ny = ux * s[_AP_ROT[1]] + uy * s[_AP_ROT[0]]
        s[_AP_DIR[0]], s[_AP_DIR[1]] = nx, ny
        self._approach(s[_AP_CENTRE[0]] + s[_AP_RADIUS] * nx, s[_AP_CENTRE[1]] + s[_AP_RADIUS] * ny,
                       self.aperture_catch)
        si[_APERTURE] = si[_APERTURE] - 1
        if si[_APERTURE] == 0:
            si[_APERTURE] = -self.aperture_steps
            s[_ALPHA_E] = ZERO
            s[_ALPHA_U_PREV] = ZERO
            s[_SPEED] = ZERO
            si[_SETTLED] = 0

    def es_step(self) -> int:
        """One ES step (``arva_es_es_step``); returns ``STATUS_ES_RAN`` (the bit says the 10 Hz
        step was executed, the mode bits say what it did)."""
        s, si = self._f, self._i
        mode = si[_MODE]
        s[_REF[0]] = s[_REF[0]] + s[_DELTA[0]]
        s[_REF[1]] = s[_REF[1]] + s[_DELTA[1]]
        if mode in (MODE_SEEK, MODE_HOLD):
            si[_FAINT] = min(si[_FAINT] + 1, self.resume_steps)
            if si[_FAINT] >= self.resume_steps:      # lost for good: the strips, where they were left
                mode = si[_MODE] = MODE_STRIP
                si[_DWELL] = 0
                si[_APERTURE] = 0
                s[_ALPHA_E] = ZERO
                s[_ALPHA_U_PREV] = ZERO
                s[_SPEED] = ZERO
                si[_SETTLED] = 0
        if mode == MODE_STRIP:
            if si[_DWELL] > 0:
                si[_DWELL] = si[_DWELL] - 1
            if (not si[_HAVE_Y] and si[_SINCE_Y] < self.timeout_steps) or si[_DWELL] > 0:
                s[_DELTA[0]], s[_DELTA[1]] = ZERO, ZERO
                si[_SINCE_Y] = min(si[_SINCE_Y] + 1, self.since_max)
            else:
                self._strip_step()
                si[_SINCE_Y] = min(si[_SINCE_Y] + 1, self.since_max)
            return STATUS_ES_RAN
        if mode == MODE_DIG:
            self._approach(s[_DIG_TARGET[0]], s[_DIG_TARGET[1]], self.hold_step)
            si[_SINCE_Y] = min(si[_SINCE_Y] + 1, self.since_max)
            return STATUS_ES_RAN
        if si[_APERTURE] > 0:
            self._aperture_step()
            si[_SINCE_Y] = min(si[_SINCE_Y] + 1, self.since_max)
            return STATUS_ES_RAN
        if si[_APERTURE] < 0:
            si[_APERTURE] = si[_APERTURE] + 1
        if mode == MODE_SEEK and si[_SINCE_Y] >= self.timeout_steps:
            rad = s[_SPEED] / self.omega
            arg = self._trig_arg(s[_ARG])
            s[_HOLD[0]] = s[_REF[0]] - rad * sinf(arg)
            s[_HOLD[1]] = s[_REF[1]] + rad * cosf(arg)
            mode = si[_MODE] = MODE_HOLD
            s[_ALPHA_E] = ZERO
            s[_ALPHA_U_PREV] = ZERO
        if mode == MODE_HOLD:
            if si[_SINCE_Y] < self.timeout_steps:
                si[_MODE] = MODE_SEEK
            else:
                self._approach(s[_HOLD[0]], s[_HOLD[1]], self.hold_step)
                si[_SINCE_Y] = min(si[_SINCE_Y] + 1, self.since_max)
                return STATUS_ES_RAN
        target = self.alpha_near if si[_SETTLED] >= self.settle_orbits else self.alpha_max
        alpha_e = self.alpha_a * s[_ALPHA_E] + self.alpha_c * (target - s[_ALPHA_U_PREV])
        s[_ALPHA_E] = alpha_e
        s[_ALPHA_U_PREV] = target
        alpha = target - alpha_e
        speed = np.sqrt(alpha * self.omega)
        arg = self._trig_arg(s[_PHASE] + s[_THETA])
        step = speed * self.ts_es
        s[_SPEED] = speed
        s[_ARG] = arg
        c, sn = cosf(arg), sinf(arg)
        s[_DELTA[0]] = step * c
        s[_DELTA[1]] = step * sn
        phase = s[_PHASE] + self.omega_ts
        if phase >= self.pi:
            phase = phase - self.two_pi
            self._orbit_end(speed, c, sn)
        s[_PHASE] = phase
        si[_SINCE_Y] = min(si[_SINCE_Y] + 1, self.since_max)
        return STATUS_ES_RAN

    def _orbit_end(self, speed, c, sn) -> None:
        """Orbit schedule, once per orbit (the phase wrap): count the orbits over which the
        loiter centre moved at most SETTLE (reset by one that moved more than RELEASE, or
        where y_f^4 is above Y4_SETTLE: there the small orbit would carry too much EMI)."""
        s, si = self._f, self._i
        rad = speed * self.inv_omega
        cx = s[_REF[0]] - rad * sn
        cy = s[_REF[1]] + rad * c
        dx = cx - s[_CENTRE[0]]
        dy = cy - s[_CENTRE[1]]
        yf = s[_Y_F]
        with np.errstate(over="ignore", invalid="ignore"):   # corrupted words: Inf/NaN, as in C
            d2 = dx * dx + dy * dy
            y4 = (yf * yf) * (yf * yf)
        if d2 > self.release_d2 or not (y4 <= self.y4_settle):
            si[_SETTLED] = 0
        elif d2 <= self.settle_d2:
            si[_SETTLED] = si[_SETTLED] + 1 if si[_SETTLED] < self.settle_orbits else self.settle_orbits
        s[_CENTRE[0]] = cx
        s[_CENTRE[1]] = cy

    def llc_step(self, inp: np.ndarray, ref_ned) -> tuple[int, np.ndarray]:
        """The low-level step alone (``arva_es_llc_step``).

        Returns
        -------
        status : int
            The bits the step set (saturations, and the fallback bits if one was sent).
        out : np.ndarray
            0-d OUTPUT_DTYPE with thrust and torques written (other fields zero).
        """
        out = np.zeros(1, OUTPUT_DTYPE)
        x = np.asarray(inp, dtype=INPUT_DTYPE).reshape(1).view(np.float32)
        groups = self.input_groups(x)
        was_blind = self._i[_STALE] != 0
        blind = self._blind(x, groups)
        status = self._llc(x, groups, blind or was_blind, tuple(f32(v) for v in ref_ned),
                           self._rotate_to_ned(_SH_VEL), self._rotate_to_ned(_SH_ACC), out.view(np.float32))
        return status, out.reshape(())

    # ------------------------------------------------------------------ shaper

    @staticmethod
    def _limit_norm(v, lim):
        return _limit_norm(v, lim)[0]

    def _shaper_start(self, x) -> None:
        s, r = self._f, self.r_p
        p = self.ned_to_plane3(self.mission_pos(x))
        v = [(r[0][i] * x[3] + r[1][i] * x[4]) + r[2][i] * x[5] for i in range(3)]
        v = self._limit_norm(v, self.v_max)
        for i in range(3):
            s[_SH_POS[i]] = p[i]
            s[_SH_VEL[i]] = v[i]
            s[_SH_ACC[i]] = ZERO
        self._i[_SHAPING] = 1

    def _shaper_ok(self) -> bool:
        s = self._f
        lp = self.input_limits[0]
        return all(-lp <= s[w] <= lp for w in _SH_POS)

    def _shaper_step(self, target, vff) -> None:
        s = self._f
        p = [s[w] for w in _SH_POS]
        v = [s[w] for w in _SH_VEL]
        a = [s[w] for w in _SH_ACC]
        c = self._limit_norm([vff[i] + self.sh_kp * (target[i] - p[i]) for i in range(3)], self.v_max)
        c = self._limit_norm([self.sh_kv * (c[i] - v[i]) for i in range(3)], self.a_max)
        c = self._limit_norm([c[i] - a[i] for i in range(3)], self.jerk_step)
        a = [a[i] + c[i] for i in range(3)]
        v = self._limit_norm([v[i] + self.ts_llc * a[i] for i in range(3)], self.v_max)
        for i in range(3):
            s[_SH_ACC[i]] = a[i]
            s[_SH_VEL[i]] = v[i]
            s[_SH_POS[i]] = p[i] + self.ts_llc * v[i]

    # ------------------------------------------------------------------ low level

    def input_groups(self, x) -> int:
        """Valid input groups (``arva_es_input_groups``)."""
        bits = 0
        for group in range(4):
            lim = self.input_limits[group]
            neg = -lim
            if all(neg <= x[j] <= lim for j in range(3 * group, 3 * group + 3)):
                bits |= 1 << group
        return bits

    @staticmethod
    def _clip(u, lim):
        if u > lim:
            return lim, 1
        if u < -lim:
            return -lim, 1
        return u, 0

    def _im_update(self, name, e) -> None:
        lp = self.loops[name]
        s = self._f
        w = _XI[name]
        x0, x1, x2 = s[w[0]], s[w[1]], s[w[2]]
        dp, gd = lp.dphi, lp.gd
        t = [(dp[r][1] * x1 + dp[r][2] * x2) + gd[r] * e for r in range(3)]   # DPHI[:, 0] == 0
        s[w[0]] = x0 + t[0]
        s[w[1]] = x1 + t[1]
        s[w[2]] = x2 + t[2]

    def _im_part(self, k, name):
        s = self._f
        w = _XI[name]
        return (k[0] * s[w[0]] + k[1] * s[w[1]]) + k[2] * s[w[2]]

    def _attitude(self, name, tc, ang, rate):
        rc, c1 = self._clip((tc - ang) * self.gr[name], self.max_tilt_rate)
        u, c2 = self._clip((rate - rc) * self.loops[name].kn[3], self.loops[name].u_max)
        return u, (c1 << 1) | (c2 << 2)

    @staticmethod
    def _safe_clamp(u, lo, hi, fb):
        if u > hi:
            return hi
        if u < lo:
            return lo
        return u if u >= lo else fb

    def _predict(self, x) -> None:
        """``arva_es_predict``: att one tick on under the torques the rotor words deliver (a
        stretch starts from the input)."""
        s, si = self._f, self._i
        att = [x[6 + i] for i in range(6)] if si[_STALE] == 0 else [s[w] for w in _ATT]   # a stretch starts at the input
        for w in _ROTOR:
            if not (ZERO <= s[w] <= self.rotor_max):
                s[w] = self.rotor_mid
        f = [s[w] for w in _ROTOR]
        for i in range(3):
            m = self.mix[i + 1]
            tau = ((m[0] * f[0] + m[1] * f[1]) + m[2] * f[2]) + m[3] * f[3]
            bd_a, bd_r = self.att_model[i]
            a, w = att[i], att[3 + i]
            s[_ATT[i]] = (a + self.ts_llc * w) + bd_a * tau
            s[_ATT[3 + i]] = w + bd_r * tau
        st = si[_STALE]
        si[_STALE] = st + 1 if 0 <= st <= self.blind_ticks else self.blind_ticks + 1

    def _blind(self, x, groups) -> bool:
        """``arva_es_blind``: whether this tick is blind (the law holds the predicted attitude)."""
        s, si = self._f, self._i
        r = (x[9], x[10], x[11])
        same = all(u32(r[i]) == u32(s[_LAST_RATES[i]]) for i in range(3))      # bit for bit
        zero = all(u32(v) << 1 & 0xFFFFFFFF == 0 for v in r)                   # +0 or -0
        for i in range(3):
            s[_LAST_RATES[i]] = r[i]
        blind = bool(same and not zero and groups == GROUP_ALL)
        if blind:
            self._predict(x)
        else:
            si[_STALE] = 0
        return blind

    def _rotor_step(self, of) -> None:
        """``arva_es_rotor_step``: the rotor thrusts the output words make (mixer, clip, lag)."""
        s, mi = self._f, self.mix_inv
        w = [of[_OUT[n]] for n in ("thrust_n", "torque_nm[0]", "torque_nm[1]", "torque_nm[2]")]
        for r in range(4):
            t = ((mi[r][0] * w[0] + mi[r][1] * w[1]) + mi[r][2] * w[2]) + mi[r][3] * w[3]
            if t > self.rotor_max:
                t = self.rotor_max
            elif t < ZERO:
                t = ZERO
            fr = s[_ROTOR[r]]
            s[_ROTOR[r]] = fr + (self.lag_up if t > fr else self.lag_down) * (t - fr)

    def _llc(self, x_in, groups, hold, ref_ned, ref_vel, ref_acc, of) -> int:
        bits = 0
        if self._i[_STALE] != 0:        # blind (the caller ran the check)
            bits = STATUS_BLIND
            if self._i[_STALE] > self.blind_ticks:
                bits |= STATUS_INPUT_INVALID | ((GROUP_POSITION | GROUP_VELOCITY) << STATUS_GROUP_SHIFT)
        # the law's words: position and velocity measured, the attitude predicted when blind
        x = list(x_in[0:6]) + ([self._f[w] for w in _ATT] if self._i[_STALE] != 0 else list(x_in[6:12]))
        lp, lv = self.input_limits[0], self.input_limits[1]
        ref_ok = all(-lp <= r <= lp for r in ref_ned) and all(-lv <= r <= lv for r in ref_vel)
        sat = [0, 0, 0, 0]
        u = [ZERO] * 4
        L = self.loops
        if groups == GROUP_ALL and ref_ok and not hold:
            lim, nlim = self.max_pos_err, -self.max_pos_err
            e = []
            for i in range(3):
                d = x[i] - ref_ned[i]
                e.append(lim if d > lim else (nlim if d < nlim else d))
            vc, s_speed = _limit_norm([ref_vel[0] - e[0] * self.kpv["pitch"],
                                       ref_vel[1] - e[1] * self.kpv["roll"],
                                       ref_vel[2] - e[2] * self.kpv["vertical"]], self.v_max)
            tc, s_tilt = _limit_norm(
                [(ref_acc[1] * self.aff["roll"] + (vc[1] - x[4]) * self.gt["roll"])
                 + self._im_part(self.ki["roll"], "roll"),
                 (ref_acc[0] * self.aff["pitch"] + (vc[0] - x[3]) * self.gt["pitch"])
                 + self._im_part(self.ki["pitch"], "pitch")], self.max_tilt)
            u[0], a0 = self._attitude("roll", tc[0], x[6], x[9])
            u[1], a1 = self._attitude("pitch", tc[1], x[7], x[10])
            sat[0] = s_speed | (s_tilt << 1) | a0
            sat[1] = s_speed | (s_tilt << 1) | a1
            kv = L["vertical"].kn
            w = (x[5] - vc[2]) * kv[1] + self._im_part(kv[2:5], "vertical")
            w = w + self.hover_thrust
            sat[3] = s_speed
            if w > L["vertical"].u_max:
                w, sat[3] = L["vertical"].u_max, sat[3] | 4
            elif w < L["vertical"].u_min:
                w, sat[3] = L["vertical"].u_min, sat[3] | 4
            u[3] = w
            for idx, name, ei in ((0, "roll", e[1]), (1, "pitch", e[0]), (3, "vertical", e[2])):
                if sat[idx] == 0:
                    self._im_update(name, ei)
        else:
            u[3] = self.hover_thrust
            if not hold:    # a blind tick levels the predicted attitude, without these bits
                bits |= (STATUS_INPUT_INVALID | ((~groups & GROUP_ALL) << STATUS_GROUP_SHIFT)
                         | (0 if ref_ok else STATUS_REF_INVALID))
            if groups & GROUP_RATE:
                u[0] = L["roll"].kn[3] * x[9]
                u[1] = L["pitch"].kn[3] * x[10]
                if groups & GROUP_ANGLE:
                    u[0] = L["roll"].kn[2] * x[6] + u[0]
                    u[1] = L["pitch"].kn[2] * x[7] + u[1]
                u[0], c0 = self._clip(u[0], L["roll"].u_max)
                u[1], c1 = self._clip(u[1], L["pitch"].u_max)
                sat[0], sat[1] = c0 << 2, c1 << 2
        if groups & GROUP_RATE:
            u[2] = L["yaw"].kn[1] * x[11]
            if groups & GROUP_ANGLE:
                u[2] = L["yaw"].kn[0] * wrap_pi(x[8]) + u[2]
            u[2], c2 = self._clip(u[2], L["yaw"].u_max)
            sat[2] = c2 << 2
        of[_OUT["torque_nm[0]"]] = self._safe_clamp(u[0], L["roll"].u_min, L["roll"].u_max, ZERO)
        of[_OUT["torque_nm[1]"]] = self._safe_clamp(u[1], L["pitch"].u_min, L["pitch"].u_max, ZERO)
        of[_OUT["torque_nm[2]"]] = self._safe_clamp(u[2], L["yaw"].u_min, L["yaw"].u_max, ZERO)
        of[_OUT["thrust_n"]] = self._safe_clamp(u[3], L["vertical"].u_min, L["vertical"].u_max,
                                                self.hover_thrust)
        s = self._f
        for idx, name in ((0, "roll"), (1, "pitch"), (3, "vertical")):
            if not (u[idx] == u[idx]):
                for w in _XI[name]:
                    s[w] = ZERO
        for i in range(4):
            self._i[_SAT[i]] = sat[i]
            if sat[i]:
                bits |= 1 << (STATUS_SAT_SHIFT + i)
        self._rotor_step(of)
        return bits


__all__ = ["MILController", "cbrtf", "cosf", "from_u32", "isfinite32", "sinf", "u32",
           "MODE_DIG", "MODE_HOLD", "MODE_SEEK", "MODE_STRIP"]
