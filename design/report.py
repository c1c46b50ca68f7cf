"""Human and JSON reports of a design (what ``arva-es design`` prints)."""

from __future__ import annotations

import math

import numpy as np

from .design import Design
from .loop_structure import LOOP_ORDER, POSITION_LOOPS

#: The paper's figures that the design reports against (errata: reference-facts section 2).
PAPER_RADIUS_M = 3.6
PAPER_SPEED_MPS = 3.6


def _floats(a) -> list[float]:
    return [float(x) for x in np.ravel(a)]


def design_summary(d: Design) -> dict:
    """The JSON object of ``arva-es design --json`` (its keys are an interface)."""
    es, geo = d.es, d.geometry
    return {
        "config_hash": d.config_hash,
        "config_path": d.config.source,
        "ok": d.ok,
        "rates_hz": {"llc": d.rates.llc_hz, "es": d.rates.es_hz, "arva": d.rates.arva_hz},
        "es": {
            "alpha_max": es.alpha_max, "kappa": es.kappa, "omega": es.omega,
            "lambda_s": es.alpha_filter.tau_s, "speed_mps": es.speed_mps, "radius_m": es.radius_m,
            "centripetal_mps2": es.centripetal_mps2, "max_ref_accel_mps2": d.max_ref_accel_mps2,
            "period_s": es.period_s,
            "max_heading_jump_rad": d.max_heading_jump_rad,
            "alpha_filter": {"a": es.alpha_filter.a, "b": es.alpha_filter.b},
        },
        "arva_filter": {"cutoff_hz": d.config.arva.lowpass_cutoff_hz, "a": d.arva.lowpass.a,
                        "b": d.arva.lowpass.b},
        "gains": {name: _floats(d.loops[name].gain) for name in LOOP_ORDER},
        "gain_states": {name: list(d.loops[name].state_names) for name in LOOP_ORDER},
        "spectral_radius": {name: d.loops[name].spectral_radius for name in LOOP_ORDER},
        "bandwidth_rad_s": dict(d.bandwidth_rad_s),
        "bandwidth_ratio": dict(d.bandwidth_ratio),
        "limits": {"thrust_n": [d.limits.thrust_min_n, d.limits.thrust_max_n],
                   "hover_thrust_n": d.limits.hover_thrust_n,
                   "torque_nm": list(d.limits.torque_max_nm),
                   "rotor_max_n": d.limits.rotor_max_n},
        "plane_rotation": [_floats(r) for r in geo.plane_rotation],
        "plane_origin_ned_m": _floats(geo.plane_origin),
        "victim_plane": _floats(geo.victim_plane),
        "victim_projection_plane": _floats(geo.victim_projection_plane),
        "p_star_plane": _floats(geo.p_star_plane),
        "p_star_offset_m": geo.p_star_offset_m,
        "start_plane": _floats(geo.start_plane),
        "errata": [f"orbit radius is sqrt(alpha_max/omega) = {es.radius_m:.3f} m, not the paper's "
                   f"{PAPER_RADIUS_M} m; the speed sqrt(alpha_max*omega) = {es.speed_mps:.3f} m/s "
                   f"matches the paper's {PAPER_SPEED_MPS} m/s"],
        "checks": [{"name": c.name, "ok": bool(c.ok), "detail": c.detail} for c in d.checks],
    }


def _table(rows: list[list[str]], header: list[str]) -> str:
    widths = [max(len(str(r[i])) for r in rows + [header]) for i in range(len(header))]
    line = lambda r: "  ".join(str(c).ljust(w) for c, w in zip(r, widths)).rstrip()  # noqa: E731
    return "\n".join([line(header), line(["-" * w for w in widths])] + [line(r) for r in rows])


def format_report(d: Design) -> str:
    """A readable summary: figures, gains, poles, checks."""
    es, geo = d.es, d.geometry
    out = [f"arva-es design  config {d.config.source}  hash {d.config_hash}", ""]
    out.append(f"rates: low-level {d.rates.llc_hz} Hz, ES {d.rates.es_hz} Hz "
               f"({d.rates.ticks_per_es} ticks), ARVA {d.rates.arva_hz} Hz")
    out.append(f"ES: alpha_max {es.alpha_max:g}, kappa {es.kappa:g}, omega {es.omega:g} rad/s, "
               f"lambda {es.alpha_filter.tau_s:g} s")
    out.append(f"    speed sqrt(alpha*omega) = {es.speed_mps:.3f} m/s, orbit radius sqrt(alpha/omega) = "
               f"{es.radius_m:.3f} m  (paper erratum: it states {PAPER_RADIUS_M} m)")
    out.append(f"    centripetal {es.centripetal_mps2:.3f} m/s^2, worst reference acceleration "
               f"{d.max_ref_accel_mps2:.3f} m/s^2, period {es.period_s:.2f} s")
    out.append(f"    each ARVA sample can turn the heading by up to kappa*|grad y|*speed*T_arva = "
               f"{d.max_heading_jump_rad:.3f} rad (a velocity step of up to "
               f"{2 * es.speed_mps * math.sin(d.max_heading_jump_rad / 2):.2f} m/s, before the low-pass)")
    out.append(f"plane: victim at ({', '.join(f'{x:.3f}' for x in geo.victim_plane)}) m in plane frame; "
               f"projection ({geo.victim_projection_plane[0]:.3f}, {geo.victim_projection_plane[1]:.3f})")
    out.append(f"    p* = ({geo.p_star_plane[0]:.3f}, {geo.p_star_plane[1]:.3f}) m, "
               f"{geo.p_star_offset_m:.3f} m from the projection")
    out.append("")
    rows = []
    for name in LOOP_ORDER:
        lp = d.loops[name]
        poles = np.log(lp.poles.astype(complex)) / lp.ts
        slow = float(np.min(np.abs(poles)))
        fast = float(np.max(np.abs(poles)))
        bw = f"{d.bandwidth_rad_s[name]:.2f} ({d.bandwidth_ratio[name]:.1f}x)" if name in POSITION_LOOPS else "-"
        rows.append([name, " ".join(f"{k:.4g}" for k in np.ravel(lp.gain)), f"{lp.spectral_radius:.6f}",
                     f"{slow:.2f}..{fast:.2f}", bw, f"[{lp.u_min:.3f}, {lp.u_max:.3f}]"])
    out.append(_table(rows, ["loop", "gain K (u = -K z)", "spectral r", "|s| rad/s", "bandwidth", "u range"]))
    out.append("")
    out.append(_table([["PASS" if c.ok else "FAIL", c.name, c.detail] for c in d.checks],
                      ["", "check", "detail"]))
    out.append("")
    n_fail = len(d.failed)
    out.append("all checks passed" if n_fail == 0 else f"{n_fail} check(s) FAILED: "
               + ", ".join(c.name for c in d.failed))
    return "\n".join(out)


__all__ = ["design_summary", "format_report"]
