"""Reproducible binary32 constants: is every design value safely away from a rounding boundary?

The firmware receives each design value as its binary32 rounding.  The double-precision
values come partly from LAPACK/OpenBLAS (the LQR gains, the discretisations), whose kernels
differ between CPUs in the last bits: a relative difference of about 1e-12 between
mathematically equal gains is observed on one machine.  A value within that noise of a
binary32 rounding boundary (the midpoint between two neighbouring floats) would round to a
different literal on another machine.  :func:`rounding_check` makes that a failed design
check instead of a silent dependence on the machine; the generated files print only
binary32 values, so they are then a function of the configuration alone.
"""

from __future__ import annotations

import math

import numpy as np

from .checks import Check
from .vehicle import allocator_torque_per_unit, rotor_lag_gains
from .aperture import entry_radius
from .config import strip_lines
from .firmware_spec import DIG_OVER_M, INPUT_LIMITS, NAV_GAIN

#: Relative noise the design values are assumed to carry from the linear algebra (100 x the
#: largest difference observed between mathematically equal gains).
NOISE_REL = 1e-11


def rounding_margin(value: float) -> float:
    """Relative distance from ``value`` to the nearest binary32 rounding boundary.

    The boundaries are the midpoints between neighbouring binary32 numbers (exact in
    double); a perturbation smaller than the margin cannot change ``float32(value)``.
    ``inf`` for zero (its literal cannot change under a relative perturbation).
    """
    v = float(value)
    if v == 0.0:
        return math.inf
    f = np.float32(v)
    down = float(np.nextafter(f, np.float32(-np.inf)))
    up = float(np.nextafter(f, np.float32(np.inf)))
    lo, hi = 0.5 * (float(f) + down), 0.5 * (float(f) + up)
    return min(abs(v - lo), abs(hi - v)) / abs(v)


def firmware_values(d) -> dict[str, float]:
    """Every computed double the generated firmware receives as a binary32 constant, by name.

    ``d`` is a :class:`~arva_es.design.design.Design` (its checks may be empty).  Signs do
    not matter for the margin; the codegen tests check that each printed constant of the
    library and of the PX4 module is one of these values.
    """
    es, arva, geo, lim = d.es, d.arva, d.geometry, d.limits
    out = {"1/ticks_per_es": 1.0 / d.rates.ticks_per_es, "es.alpha_max": es.alpha_max,
           "es.kappa": es.kappa, "es.omega": es.omega, "es.ts": es.ts,
           "es.omega_ts": es.omega_ts, "es.alpha_filter.a": es.alpha_filter.a,
           "es.alpha_filter.c": es.alpha_filter.c, "es.hold_step_m": es.hold_step_m,
           "es.y4_knee": es.y4_knee, "es.kappa_y4": es.kappa_y4,
           "es.kappa_alpha": es.kappa_alpha, "es.alpha_near": es.alpha_near, "es.y4_settle": es.y4_settle,
           "es.settle_step_m^2": es.settle_step_m ** 2, "es.release_step_m^2": es.release_step_m ** 2,
           "1/es.omega": 1.0 / es.omega, "1/(2 pi)": 1.0 / (2.0 * math.pi),
           "arva.min_field": arva.min_field, "arva.max_field": arva.max_field,
           "arva.lowpass.a": arva.lowpass.a, "arva.lowpass.c": arva.lowpass.c,
           "limits.hover_thrust_n": lim.hover_thrust_n,
           "llc.max_position_error_m": d.config.llc.max_position_error_m,
           "es_hz": 1.0 / es.ts, "arva.gate_step": arva.gate_step, "arva.gate_noise": arva.gate_noise,
           "shaper.kp": d.shaper.kp, "shaper.kv": d.shaper.kv, "shaper.v_max": d.shaper.v_max,
           "shaper.a_max": d.shaper.a_max, "shaper.jerk_step": d.shaper.jerk_step,
           "shaper.ts": d.shaper.ts}
    # what the PX4 module prints besides the library (codegen/px4.py ModuleSpec)
    out["limits.rotor_max_n"] = lim.rotor_max_n
    out["px4.thrust_max_n"] = d.mixer.shape[1] * lim.rotor_max_n
    try:
        scale = allocator_torque_per_unit(d.mixer, lim.rotor_max_n)
    except ValueError:          # no torque authority: the hover_torque check fails the design
        scale = ()
    for i, v in enumerate(scale):
        out[f"px4.torque_per_unit[{i}]"] = v
    out.update(d.cascade.values())
    mis = d.config.mission
    _, dy = strip_lines(mis)
    out.update({"mission.area_min_m[0]": mis.area_min_m[0], "mission.area_max_m[0]": mis.area_max_m[0],
                "mission.area_min_m[1]": mis.area_min_m[1], "mission.strip_dy": dy,
                "mission.strip_step": mis.strip_speed_mps * es.ts, "mission.dig_radius_m": mis.dig_radius_m,
                "mission.dig_release_radius_m": mis.dig_release_radius_m,
                "mission.dig_max_offset2": mis.dig_max_offset_m ** 2, "mission.dig_over2": DIG_OVER_M ** 2,
                "mission.aperture_entry_radius_m": entry_radius(mis),
                "mission.aperture_radius_gain": mis.aperture_radius_gain,
                "mission.aperture_radius_min_m": mis.aperture_radius_min_m,
                "mission.aperture_radius_max_m": mis.aperture_radius_max_m,
                "mission.aperture_step": mis.aperture_speed_mps * es.ts,
                "mission.aperture_catch": d.shaper.v_max * es.ts,
                "mission.nav_step2": mis.nav_step_m ** 2, "mission.nav_gain": NAV_GAIN,
                "mission.nav_limit2": INPUT_LIMITS["position"] ** 2})
    arrays = {"geometry.plane_rotation": geo.plane_rotation,
              "geometry.plane_origin": geo.plane_origin}
    # the blind ticks (codegen/constants.py): the rotor model and each attitude loop's hover model
    out["limits.hover_thrust_n/2"] = 0.5 * lim.hover_thrust_n
    out["rotor.lag_up"], out["rotor.lag_down"] = rotor_lag_gains(d.config.vehicle, d.rates.ts_llc)
    arrays["mixer[1:]"] = np.asarray(d.mixer, dtype=float)[1:]
    arrays["mixer_inv"] = np.linalg.inv(np.asarray(d.mixer, dtype=float))
    for name, (i, j) in (("roll", (2, 3)), ("pitch", (2, 3)), ("yaw", (0, 1))):
        if name in d.loops:
            a_d, b_d = np.asarray(d.loops[name].a_d, float), np.asarray(d.loops[name].b_d, float).ravel()
            out[f"loops.{name}.a_d[{i},{j}]"] = float(a_d[i, j])
            out[f"loops.{name}.b_d[{i}]"], out[f"loops.{name}.b_d[{j}]"] = float(b_d[i]), float(b_d[j])
    for name, loop in d.loops.items():
        out[f"loops.{name}.u_min"] = loop.u_min
        out[f"loops.{name}.u_max"] = loop.u_max
        arrays[f"loops.{name}.gain"] = loop.gain
        if loop.has_internal_model:
            arrays[f"loops.{name}.im_delta"] = loop.im_delta
            arrays[f"loops.{name}.im_g_d"] = loop.im_g_d
    for label, a in arrays.items():
        for idx, v in np.ndenumerate(np.asarray(a, dtype=float)):
            out[f"{label}[{','.join(map(str, idx))}]"] = float(v)
    return out


def rounding_check(d) -> Check:
    """The ``binary32_rounding`` check: every firmware value is more than :data:`NOISE_REL`
    (relative) from a binary32 rounding boundary, and none underflows to a subnormal or zero."""
    values = firmware_values(d)
    tiny = float(np.finfo(np.float32).tiny)
    under = [n for n, v in values.items() if v != 0.0 and abs(v) < tiny]
    margins = {n: rounding_margin(v) for n, v in values.items()}
    worst = min(margins, key=margins.get)
    near = [n for n, m in margins.items() if not m > NOISE_REL]
    ok = not near and not under
    detail = (f"{len(values)} values, smallest margin to a binary32 rounding boundary "
              f"{margins[worst]:.1e} ({worst}) > {NOISE_REL:g}; none underflows")
    if near:
        detail += (f"; within the linear-algebra noise of a boundary (the literal would depend "
                   f"on the machine; change a tuning value in its 6th digit): {', '.join(near)}")
    if under:
        detail += f"; below the binary32 normal range: {', '.join(under)}"
    return Check("binary32_rounding", ok, detail)
