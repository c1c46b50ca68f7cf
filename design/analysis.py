"""Closed-loop analysis and the pass/fail checks of a design."""

from __future__ import annotations

import math

import numpy as np

from .aperture import aperture_check
from .binary32 import rounding_check
from .checks import Check
from .config import strip_lines
from .firmware_spec import (CBRT_DOMAIN, NAV_FALSE_STEPS_MAX, NAV_GAIN, NAV_NOISE_SCALE, NAV_STEP_MAX_M,
                            TRIG_RANGE)
from .loop_structure import LOOP_BY_NAME, POSITION_LOOPS
from .loops import LoopDesign, reference_to_position
from .es_noise import es_noise_check
from .noise_response import noise_response
from .recovery import ENVELOPE_DISTANCE_M, RECOVERY_RADIUS_M, TILT_OVERSHOOT_RAD, simulate_recovery


def frequency_response(sys, z: np.ndarray) -> np.ndarray:
    """``C (z I - A)^-1 B + D`` of a SISO state-space system at every point of ``z``.

    The same solve per point as python-control's evaluation, in one batched LAPACK call
    (python-control loops over the points in Python: seconds for a bandwidth sweep).
    """
    a, b, c, d = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    n = a.shape[0]
    lhs = z[:, None, None] * np.eye(n) - a
    x = np.linalg.solve(lhs, np.broadcast_to(b.astype(complex), (len(z), n, 1)))
    return (c @ x)[:, 0, 0] + d[0, 0]


def bandwidth(loop: LoopDesign, drop_db: float = -3.0) -> float:
    """-3 dB bandwidth (rad/s) of the reference-to-position closed loop of a position loop.

    The lowest frequency above which ``|T(e^{j w T})|`` stays below ``10^(drop/20)``;
    between DC and omega the internal model holds the gain at 1.
    """
    w = np.geomspace(1e-3, math.pi / loop.ts * 0.999, 20000)
    mag = np.abs(frequency_response(reference_to_position(loop), np.exp(1j * w * loop.ts)))
    level = 10.0 ** (drop_db / 20.0)
    above = np.nonzero(mag >= level)[0]
    if len(above) == 0:
        return 0.0
    i = above[-1]
    if i + 1 >= len(w):
        return float(w[-1])
    # interpolate the crossing in log frequency
    m0, m1 = mag[i], mag[i + 1]
    t = (m0 - level) / (m0 - m1)
    return float(np.exp(np.log(w[i]) + t * (np.log(w[i + 1]) - np.log(w[i]))))


def tracking_error_gain(loop: LoopDesign, omega: float) -> tuple[float, float]:
    """``|1 - T(z)|`` at z = 1 and z = e^{j omega T}: the steady-state error per unit of bias
    and per unit of sinusoid amplitude.  Zero (to rounding) when the internal model works."""
    sys = reference_to_position(loop)
    at_dc = abs(1.0 - complex(sys(1.0 + 0j)))
    at_w = abs(1.0 - complex(sys(np.exp(1j * omega * loop.ts))))
    return at_dc, at_w


def float32_internal_model(loop: LoopDesign, omega: float) -> tuple[float, float]:
    """Radius and relative frequency error of the oscillatory pole pair of ``I + fl32(Phi_d - I)``,
    the internal model as the firmware stores it (delta form, binary32)."""
    m = np.eye(len(loop.im_delta)) + loop.im_delta.astype(np.float32).astype(np.float64)
    ev = np.linalg.eigvals(m)
    osc = ev[np.argmax(np.abs(np.angle(ev)))]
    freq = abs(np.angle(osc)) / loop.ts
    return float(np.abs(osc)), float(abs(freq - omega) / omega)


def float32_spectral_radius(loop: LoopDesign) -> float:
    """Spectral radius of the closed loop with the gain rounded to binary32, as flown."""
    k32 = loop.gain.astype(np.float32).astype(np.float64)
    return float(np.max(np.abs(np.linalg.eigvals(loop.a_aug - loop.b_aug @ k32))))


#: Largest share of ticks on which the estimator noise alone may drive an actuator to its
#: limit (Gaussian: the noise's standard deviation at most 1/0.967 of the headroom).
NOISE_SATURATION_MAX = 1.0 / 3.0


def noise_checks(d) -> list:
    """``noise:<loop>``: the torque (thrust) the configured estimator noise produces through
    the linear closed loop (design/noise_response.py) leaves the actuator unsaturated on at
    least 2/3 of the ticks.  Measured on the paper vehicle: 3x the realistic noise puts
    the pitch torque at its limit on 25 % of the ticks (predicted 29 %), 10x on 33 % with
    the tilt at its 35 deg limit and the speed beyond 1.05 v_max."""
    out = []
    for name in POSITION_LOOPS:
        loop = d.loops[name]
        r = noise_response(loop, LOOP_BY_NAME[name], d.config.sim)
        room = min(loop.u_max - loop.u_offset, loop.u_offset - loop.u_min)
        share = math.erfc(room / (r.input_std * math.sqrt(2.0))) if r.input_std > 0 else 0.0
        tilt = "" if r.angle_std is None else f", tilt std {math.degrees(r.angle_std):.2f} deg"
        out.append(Check(f"noise:{name}", share <= NOISE_SATURATION_MAX,
                         f"estimator noise alone: {loop.input_name} std {r.input_std:.3g} of "
                         f"{room:.3g} headroom, at its limit on {100 * share:.1f} % of the ticks "
                         f"(need <= {100 * NOISE_SATURATION_MAX:.0f} %){tilt}"))
    return out


def recovery_check(d) -> Check:
    """``recovery``: the saturated loop (firmware cascade, rotor lag and clipping, rigid body)
    brings every corner of the flight envelope back to the reference without tilting beyond
    the limit (design/recovery.py); the detail names the first case that fails."""
    r = simulate_recovery(d)
    n = len(r.labels)
    limit = math.degrees(d.config.vehicle.max_tilt_rad + TILT_OVERSHOOT_RAD)
    envelope = (f"{n} envelope cases (errors to {ENVELOPE_DISTANCE_M:g} m, v_max, max_tilt, "
                "max_tilt_rate; the cascade with rotor lag and clipping)")
    if r.ok.all():
        return Check("recovery", True,
                     f"{envelope}: all back within {RECOVERY_RADIUS_M:g} m of the reference by "
                     f"{r.recovery_time_s.max():.1f} s (allowed {r.horizon_s:.1f} s), tilt <= "
                     f"{math.degrees(r.max_tilt_rad.max()):.1f} deg (limit {limit:.1f})")
    i = int(np.nonzero(~r.ok)[0][0])
    if r.flipped[i]:
        why = "flipped"
    elif not r.recovered[i]:
        why = f"not back within {RECOVERY_RADIUS_M:g} m of the reference in {r.horizon_s:.1f} s"
    else:
        why = f"tilt {math.degrees(r.max_tilt_rad[i]):.1f} deg > {limit:.1f}"
    return Check("recovery", False, f"{int((~r.ok).sum())} of {envelope} fail: e.g. "
                                    f"'{r.labels[i]}': {why}")


def detection_check(d) -> Check:
    """``detection``: the first-signal threshold stands above the largest reading of EMI alone
    at the qualified level, and every reading exceeds it within reach of a strip line (half the
    line spacing across, the scenario's victim depth down) for the weakest (broadside)
    transmitter orientation; a threshold of 0 is the paper's rule and says what it admits."""
    cfg, a = d.config, d.arva
    mis = cfg.mission
    floor = a.emi_floor
    if a.detect_field == 0.0:
        return Check("detection", True,
                     f"no first-signal threshold (mission.detect_margin = 0, the paper's rule): any valid "
                     f"sample ends the strip search, EMI alone too (up to {floor:.3g} at the qualified EMI)")
    sure = (1.0 / (4.0 * math.pi * (a.detect_field + floor))) ** (1.0 / 3.0)
    _, dy = strip_lines(mis)
    reach = math.hypot(0.5 * dy, float(d.geometry.victim_plane[2]))
    ok = a.detect_field > floor and sure >= reach
    return Check("detection", ok,
                 f"first-signal threshold {a.detect_field:.3g} (mission.detect_margin {mis.detect_margin:g} x "
                 f"arva.qualified_noise_max) > EMI floor {floor:.3g} (ball plus bias at the qualified level), "
                 f"{mis.detect_samples} in a row; every reading exceeds it within {sure:.1f} m of the "
                 f"transmitter broadside >= {reach:.1f} m (half the strip spacing across, the scenario's "
                 f"victim depth down)")


def nav_innovation_std(sim, ts: float, scale: float = 1.0, gain: float = NAV_GAIN) -> float:
    """Standard deviation per axis of the step detector's innovation under white estimator
    noise (``sim.noise_position_m``, ``noise_velocity_mps`` times ``scale``).

    The prediction ``q`` takes ``gain`` of each innovation: its error ``x`` obeys ``x' = (1 -
    g)(x + n_v T) + g n_p``, so ``var x = ((1 - g)^2 T^2 s_v^2 + g^2 s_p^2) / (1 - (1 - g)^2)``, and
    the innovation ``n_p - x - n_v T`` has ``s_p^2 + var x + T^2 s_v^2``.
    """
    sp, sv = scale * sim.noise_position_m, scale * sim.noise_velocity_mps
    var_x = ((1.0 - gain) ** 2 * ts ** 2 * sv ** 2 + gain ** 2 * sp ** 2) / (1.0 - (1.0 - gain) ** 2)
    return math.sqrt(sp ** 2 + var_x + ts ** 2 * sv ** 2)


def nav_step_check(d) -> Check:
    """``nav_step``: the frame-step threshold lies between the estimator noise and the steps.

    At :data:`NAV_NOISE_SCALE` times the configured estimator noise, the innovation's length
    (three Gaussian axes: a Maxwell tail) exceeds ``mission.nav_step_m`` less the bias a
    constant ``a_max`` leaves in the prediction (``a_max T^2 / (2 g)``) fewer than
    :data:`NAV_FALSE_STEPS_MAX` times in 1000 flights of 600 s; and the threshold is at most
    :data:`NAV_STEP_MAX_M`, so every step the campaigns draw is seen."""
    cfg = d.config
    ts = d.rates.ts_llc
    thr = cfg.mission.nav_step_m
    sig = nav_innovation_std(cfg.sim, ts, NAV_NOISE_SCALE)
    bias = cfg.vehicle.a_max_mps2 * ts ** 2 / (2.0 * NAV_GAIN)
    ticks = 1000 * 600.0 / ts
    if sig > 0.0:
        a = max(thr - bias, 0.0) / sig
        tail = math.erfc(a / math.sqrt(2.0)) + math.sqrt(2.0 / math.pi) * a * math.exp(-0.5 * a * a)
    else:
        a, tail = math.inf, 0.0 if thr > bias else 1.0
    false = tail * ticks
    return Check("nav_step", false <= NAV_FALSE_STEPS_MAX and thr <= NAV_STEP_MAX_M,
                 f"threshold {thr:g} m = {a:.1f} innovation std ({sig:.4f} m at {NAV_NOISE_SCALE:g}x the "
                 f"estimator noise, bias {bias:.1e} m): {false:.2g} false steps expected in 1000 flights "
                 f"of 600 s (need <= {NAV_FALSE_STEPS_MAX:g}); threshold <= {NAV_STEP_MAX_M:g} m, the "
                 "smallest step the campaigns draw")


def run_checks(d) -> list:
    """All pass/fail checks of a :class:`design.design.Design`, each with its numbers.

    ``d`` is the design without its checks (analysis imports nothing from design.py).
    """
    cfg = d.config
    out = []
    rho_max = cfg.llc.spectral_radius_max
    for name, loop in d.loops.items():
        rho, rho32 = loop.spectral_radius, float32_spectral_radius(loop)
        out.append(Check(f"stable:{name}", rho < rho_max and rho32 < rho_max,
                         f"spectral radius {rho:.6f} (binary32 gains {rho32:.6f}) < {rho_max}"))
    need = cfg.llc.bandwidth_ratio_min
    for name in d.bandwidth_rad_s:        # the position loops
        ratio = d.bandwidth_ratio[name]
        out.append(Check(f"time_scale:{name}", ratio >= need,
                         f"bandwidth {d.bandwidth_rad_s[name]:.3f} rad/s = {ratio:.1f} x omega "
                         f"(need >= {need:g} x)"))
    for name in d.bandwidth_rad_s:        # the position loops
        e_dc, e_w = tracking_error_gain(d.loops[name], d.es.omega)
        out.append(Check(f"tracking:{name}", e_dc < 1e-9 and e_w < 1e-9,
                         f"|1-T| at DC {e_dc:.2e}, at omega {e_w:.2e} (need < 1e-9)"))
        radius, ferr = float32_internal_model(d.loops[name], d.es.omega)
        out.append(Check(f"internal_model_f32:{name}", abs(radius - 1.0) < 1e-6 and ferr < 1e-4,
                         f"binary32 model: pole radius 1{radius - 1.0:+.2e}, frequency error "
                         f"{ferr:.2e} (need |r-1| < 1e-6, < 1e-4)"))
    v = cfg.vehicle
    out.append(Check("speed", d.es.speed_mps <= v.v_max_mps,
                     f"reference speed {d.es.speed_mps:.3f} m/s <= v_max {v.v_max_mps:g} m/s"))
    out.append(Check("strip_speed", cfg.mission.strip_speed_mps <= v.v_max_mps,
                     f"strip search speed {cfg.mission.strip_speed_mps:g} m/s <= v_max {v.v_max_mps:g} m/s"
                     " (the shaper could not follow a faster strip target)"))
    out.append(detection_check(d))
    out.append(Check("acceleration", d.max_ref_accel_mps2 <= v.a_max_mps2,
                     f"worst reference acceleration {d.max_ref_accel_mps2:.3f} m/s^2 "
                     f"(centripetal {d.es.centripetal_mps2:.3f}) <= a_max {v.a_max_mps2:g} m/s^2"))
    out += noise_checks(d)
    out.append(recovery_check(d))
    sh = d.shaper
    out.append(Check("shaper_jerk", sh.kv * sh.a_max <= sh.jerk_max * (1.0 + 1e-12),
                     f"shaper kv * a_max = {sh.kv * sh.a_max:.3g} m/s^3 <= jerk_max {sh.jerk_max:g} "
                     "m/s^3 (faster, the jerk-limited shaper limit-cycles and the fed-forward "
                     "acceleration swings the tilt)"))
    lim = d.limits
    per_rotor = lim.hover_thrust_n / 4.0
    out.append(Check("hover_thrust", lim.thrust_min_n < lim.hover_thrust_n < lim.thrust_max_n
                     and per_rotor < (1.0 - cfg.llc.thrust_margin) * lim.rotor_max_n,
                     f"hover {lim.hover_thrust_n:.3f} N in [{lim.thrust_min_n:.3f}, "
                     f"{lim.thrust_max_n:.3f}] N; {per_rotor:.3f} N per rotor of {lim.rotor_max_n:.3f} N"))
    out.append(Check("hover_torque", min(lim.torque_max_nm) > 0.0,
                     "torque limits at hover (after margin) "
                     + ", ".join(f"{t:.3f}" for t in lim.torque_max_nm) + " N m > 0"))
    for label, filt in (("alpha_filter", d.es.alpha_filter), ("arva_filter", d.arva.lowpass)):
        out.append(Check(f"dc_gain:{label}", abs(filt.dc_gain - 1.0) < 1e-12 and 0.0 < filt.a < 1.0,
                         f"DC gain 1{filt.dc_gain - 1.0:+.1e}, pole {filt.a:.9f} in (0, 1)"))
    arg_max = d.es.kappa * d.arva.y_max
    out.append(Check("trig_range", arg_max <= TRIG_RANGE,
                     f"largest first heading kappa/cbrt(min_field) = {arg_max:.1f} <= {TRIG_RANGE:g} "
                     f"(the ES argument phase + theta is inside [-2 pi, 2 pi))"))
    out.append(es_noise_check(d))
    out.append(aperture_check(d))
    lo, hi = CBRT_DOMAIN
    out.append(Check("cbrt_domain", lo <= d.arva.min_field and d.arva.max_field <= hi,
                     f"accepted field window [{d.arva.min_field:g}, {d.arva.max_field:g}] inside the "
                     f"cube root's domain [{lo:g}, {hi:g}]"))
    r32 = d.geometry.plane_rotation.astype(np.float32).astype(np.float64)
    orth = float(np.max(np.abs(r32.T @ r32 - np.eye(3))))
    out.append(Check("plane_rotation_f32", orth < 1e-6,
                     f"max |R^T R - I| of the binary32 rotation {orth:.1e} < 1e-6"))
    out.append(nav_step_check(d))
    out.append(rounding_check(d))
    return out
