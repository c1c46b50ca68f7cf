"""The aperture pattern: an orbit around an unconfident fit's dig point, sized by its depth.

A dipole buried d deep is pinned by samples taken at horizontal offsets comparable to d; the
ES orbit (a few metres around p*) gives a deep victim's fit too little of that, and the fit's
95 % radius stalls above the DIG threshold.  So the mission flies an orbit of radius
``clamp(gain * depth, r_min, r_max)`` around the fit's dig point, at ``aperture_speed_mps``,
for at most ``aperture_time_s`` (firmware/CONTROLLER.md, "Aperture pattern").
"""

from __future__ import annotations

import math

from .checks import Check


def pattern_radius(mission, depth_m: float) -> float:
    """The orbit radius the firmware flies for a fit of ``depth_m`` (NaN: the smallest)."""
    r = mission.aperture_radius_gain * depth_m
    if not r >= mission.aperture_radius_min_m:
        return mission.aperture_radius_min_m
    return min(r, mission.aperture_radius_max_m)


def pattern_steps(mission, ts_es: float) -> int:
    """ES steps of one pattern (and of the SEEK hold-off after it); 0: no pattern."""
    return int(round(mission.aperture_time_s / ts_es))


def pattern_enabled(mission) -> bool:
    """True if the configuration flies the pattern at all."""
    return mission.aperture_time_s > 0.0


def entry_radius(mission) -> float:
    """The firmware's entry threshold: -1 with the pattern off (no radius is <= -1, so the
    tick never starts it and spends nothing on it)."""
    return mission.aperture_entry_radius_m if pattern_enabled(mission) else -1.0


def aperture_check(d) -> Check:
    """Predict the pattern at the deepest burial it is designed for and check it can be flown.

    At ``aperture_design_depth_m`` the radius must not be clipped by ``aperture_radius_max_m``
    (the aperture keeps growing with the depth), one turn must fit into ``aperture_time_s``,
    the orbit must stay within receiver range of the victim (slant range
    ``sqrt(r^2 + depth^2) <= sim.arva_range_m``), and its speed and centripetal acceleration
    must be below v_max and a_max on the smallest orbit (the shaper follows it).
    """
    cfg = d.config
    mis, v = cfg.mission, cfg.vehicle
    if not pattern_enabled(mis):
        return Check("aperture", True, "no aperture pattern (mission.aperture_time_s = 0)")
    depth = mis.aperture_design_depth_m
    r = pattern_radius(mis, depth)
    turn_s = 2.0 * math.pi * r / mis.aperture_speed_mps
    slant = math.hypot(r, depth)
    acc = mis.aperture_speed_mps ** 2 / mis.aperture_radius_min_m
    ok = (mis.aperture_radius_gain * depth <= mis.aperture_radius_max_m and turn_s <= mis.aperture_time_s
          and slant <= cfg.sim.arva_range_m and mis.aperture_speed_mps < v.v_max_mps
          and acc <= v.a_max_mps2)
    return Check("aperture", ok,
                 f"at the design depth {depth:g} m the pattern orbit is {r:.2f} m (max "
                 f"{mis.aperture_radius_max_m:g} m), one turn {turn_s:.1f} s <= {mis.aperture_time_s:g} s, "
                 f"slant range {slant:.1f} m <= {cfg.sim.arva_range_m:g} m; speed "
                 f"{mis.aperture_speed_mps:g} < v_max {v.v_max_mps:g} m/s, centripetal {acc:.2f} <= a_max "
                 f"{v.a_max_mps2:g} m/s^2 on the smallest orbit")
