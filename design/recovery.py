"""Recovery of the saturated loop from the worst errors of the flight envelope.

The linear checks (``stable:*``, ``noise:*``) say nothing about the loop once it saturates:
a position error of metres, the vehicle at ``v_max`` the wrong way, tilted to ``max_tilt`` or
still rotating.  This check flies exactly that with the firmware's law (firmware/CONTROLLER.md,
"Reference shaper" and "Low-level step": the shaper, the error clamp, the 3-D speed limit,
the tilt-vector limit, the tilt-rate and torque clips, the anti-windup, the yaw loop) in
float64, against the rigid body of the configuration (the equations of design/rigid_body.py,
one semi-implicit Euler step per tick) with what the linear design leaves out: the X mixer
with every rotor clipped to ``[0, f_max]`` and the first-order rotor lag.  The cases of
:func:`envelope_cases` are the rows of one set of arrays, so the batch costs one vectorised
tick per 4 ms of flight, and the flight stops as soon as every case has recovered.

A case recovers when the vehicle stays within :data:`RECOVERY_RADIUS_M` of the reference for
:data:`RECOVERY_HOLD_S`, starting before ``ENVELOPE_DISTANCE_M / v_max + RECOVERY_SETTLE_S``;
its tilt must never exceed ``max_tilt + TILT_OVERSHOOT_RAD`` (the cases that start at
``max_tilt_rate`` need ``rate^2 / (2 alpha)`` plus the rotor lag to stop, about 1 deg
beyond the commanded tilt on the paper's vehicle).  Beyond ``max_position_error_m`` (5 m)
plus ``v_max / kpv`` (1.3 m) the loop's command no longer depends on the error, so the 10 m
cases stand for any larger error: they reach the v_max cruise before the clamp releases.
Measured (tests/design/test_recovery.py): the paper and tuned configurations recover every
case (worst 5.5 s, tilt 35.7 deg); rotors four times slower (``motor_tau_up_s = 0.05``,
``motor_tau_down_s = 0.1``) pass every linear check but not this one, and the compiled
closed loop flips that vehicle after 0.5 s of invalid navigation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Largest position error of the envelope (a position step or glitch, a reference jump, a
#: rejoin far from the plan), m; see the module doc for why larger ones add nothing.
ENVELOPE_DISTANCE_M = 10.0
#: The vehicle must come back within this distance of the reference, m.
RECOVERY_RADIUS_M = 0.5
#: Time allowed beyond the flight at v_max (stop the starting velocity, brake, settle), s.
RECOVERY_SETTLE_S = 5.0
#: A case has recovered once it stays this long inside the radius, s.
RECOVERY_HOLD_S = 1.0
#: Tilt allowed beyond max_tilt (stopping the starting rate through the rotor lag), rad.
TILT_OVERSHOOT_RAD = math.radians(5.0)


@dataclass(frozen=True)
class RecoveryResult:
    """What the envelope cases did (one entry per case of :func:`envelope_cases`)."""

    labels: tuple[str, ...]
    horizon_s: float
    recovered: np.ndarray        # (n,) bool: held inside the radius for RECOVERY_HOLD_S
    recovery_time_s: np.ndarray  # (n,) start of that stretch (inf: not recovered)
    max_tilt_rad: np.ndarray     # (n,) largest true tilt arccos(cos(roll) cos(pitch)) flown
    tilt_ok: np.ndarray          # (n,) bool
    flipped: np.ndarray          # (n,) bool: tilt beyond 90 deg or a non-finite state
    flown_s: float               # how long was flown (less than the horizon if all recovered)

    @property
    def ok(self) -> np.ndarray:
        return self.recovered & self.tilt_ok & ~self.flipped


def envelope_cases(d):
    """Initial conditions at the corners of the flight envelope, relative to a hover point at
    the origin (NED, yaw 0): ``(labels, p0, v0, euler0, rates0, sh_pos0, sh_vel0)``.

    *error*: the reference (the shaper at rest at the hover point) and the vehicle
    :data:`ENVELOPE_DISTANCE_M` (or 1 m: the loop saturates from about 0.15 m) away along x, -y,
    the diagonal or +-z (a position step or glitch, a reference jump).  *rejoin*: the shaper
    starts at the vehicle with its velocity (``shaper_start`` after a navigation outage) and
    brings the reference to the hover point.  Velocity 0 or ``v_max`` away from, towards or
    across the hover point; attitude level, tilted by ``max_tilt`` accelerating away or
    across, or tilted by half of it and still tilting further at ``max_tilt_rate``.
    """
    v = d.config.vehicle
    vm, tilt, rate = v.v_max_mps, v.max_tilt_rad, v.max_tilt_rate_rad_s
    dirs = {"x": (1.0, 0.0, 0.0), "-y": (0.0, -1.0, 0.0), "xy": (1.0, 1.0, 0.0),
            "z": (0.0, 0.0, 1.0), "-z": (0.0, 0.0, -1.0)}
    attitudes = (("level", 0.0, 0.0, "away"), ("max tilt away", tilt, 0.0, "away"),
                 ("max tilt across", tilt, 0.0, "across"),
                 ("half tilt, max rate", 0.5 * tilt, rate, "away"))
    families = (("error", ENVELOPE_DISTANCE_M, tuple(dirs), ("0", "away", "towards", "across"), attitudes),
                ("error", 1.0, ("x", "xy", "-z"), ("0", "away"), attitudes[:2]),
                ("rejoin", ENVELOPE_DISTANCE_M, ("x", "xy", "-z"), ("away", "across"), attitudes[1::2]))
    labels, rows = [], []
    for family, dist, dnames, vnames, atts in families:
        for dname in dnames:
            dvec = np.asarray(dirs[dname]) / np.linalg.norm(dirs[dname])
            across = np.array([-dvec[1], dvec[0], 0.0]) if abs(dvec[2]) < 0.5 else np.array([1.0, 0.0, 0.0])
            for vname in vnames:
                vel = {"0": 0.0 * dvec, "away": vm * dvec, "towards": -vm * dvec, "across": vm * across}[vname]
                for aname, ang, w, towards in atts:
                    hdir = (dvec if towards == "away" else across)[:2]
                    hdir = hdir / np.linalg.norm(hdir) if np.linalg.norm(hdir) > 0 else np.array([1.0, 0.0])
                    # yaw 0, small angles: a_x = -g theta, a_y = g phi
                    att = np.array([ang * hdir[1], -ang * hdir[0], 0.0])
                    rates = np.array([w * hdir[1], -w * hdir[0], 0.0])
                    p0 = dist * dvec
                    ref_p, ref_v = (p0, vel) if family == "rejoin" else (0.0 * dvec, 0.0 * dvec)
                    labels.append(f"{family} {dist:g} m {dname}, v {vname}, {aname}")
                    rows.append((p0, vel, att, rates, ref_p, ref_v))
    cols = [np.array([r[i] for r in rows], dtype=float) for i in range(6)]
    return (tuple(labels), *cols)


_ONES = np.ones((3, 1))


def _limit(x, lim):
    """Rows of ``x`` scaled to norm ``lim`` where longer (the firmware's limit), and the gain
    (n, 1): 1 where not limited."""
    g = np.minimum(1.0, lim / np.sqrt(np.square(x) @ _ONES[:x.shape[1]]))
    return x * g, g


def _clip(x, lim_lo, lim_hi):
    """``x`` clipped, and where it was (np.clip is several times slower on small arrays)."""
    c = np.minimum(np.maximum(x, lim_lo), lim_hi)
    return c, c != x


def simulate_recovery(d, cases=None) -> RecoveryResult:
    """Fly every envelope case at once with the saturated cascade (module doc).

    Parameters
    ----------
    d : design.design.Design
        The design (its checks need not be computed yet).
    cases : tuple, optional
        ``envelope_cases(d)`` or the same tuple of other initial conditions.

    Returns
    -------
    RecoveryResult
        The flight stops once every case has held inside the radius for
        :data:`RECOVERY_HOLD_S` (``flown_s``), else at the horizon.
    """
    cfg, v = d.config, d.config.vehicle
    labels, p, vel, eul, w, sh_p, sh_v = cases if cases is not None else envelope_cases(d)
    n = len(labels)
    p, vel, eul, w = p.copy(), vel.copy(), eul.copy(), w.copy()
    ts = d.rates.ts_llc
    horizon = ENVELOPE_DISTANCE_M / v.v_max_mps + RECOVERY_SETTLE_S
    ticks = int(round(horizon / ts))
    hold = int(round(RECOVERY_HOLD_S / ts))
    sh = d.shaper
    with np.errstate(divide="ignore"):              # a zero velocity: lim / 0 = inf
        sh_v = _limit(sh_v, sh.v_max)[0]
    sh_a = np.zeros((n, 3))

    # the cascade's constants, on the NED axes x (pitch loop), y (roll loop), z (vertical)
    lp, ax = d.loops, d.cascade.axes
    kn = {k: -np.asarray(lp[k].gain, float)[0] for k in lp}
    kpv = np.array([ax["pitch"].kpv, ax["roll"].kpv, ax["vertical"].kpv])
    # the internal models' parts of the commands as one (n, 9) @ (9, 3) product
    ki = np.zeros((9, 3))
    for j, row in enumerate((ax["pitch"].ki, ax["roll"].ki, kn["vertical"][2:5])):
        ki[3 * j:3 * j + 3, j] = row
    dphi = np.stack([lp[k].im_delta for k in ("pitch", "roll", "vertical")])
    step_m = np.zeros((9, 9))              # xi (n, 9) -> the delta of every model at once
    for j in range(3):
        step_m[3 * j:3 * j + 3, 3 * j:3 * j + 3] = dphi[j].T
    gd = np.zeros((3, 9))                  # e (n, 3) -> its model's input
    for j, k in enumerate(("pitch", "roll", "vertical")):
        gd[j, 3 * j:3 * j + 3] = np.ravel(lp[k].im_g_d)
    spread = np.kron(np.eye(3), np.ones((1, 3)))     # per-model flag (n, 3) -> (n, 9)
    aff, gt, gr = (np.array([getattr(ax["pitch"], a), getattr(ax["roll"], a)]) for a in ("aff", "gt", "gr"))
    krate = np.array([kn["pitch"][3], kn["roll"][3]])
    tmax = np.array([lp["pitch"].u_max, lp["roll"].u_max])
    ver, yaw = lp["vertical"], lp["yaw"]
    emax = cfg.llc.max_position_error_m
    vmax, tilt_max, rate_max = d.cascade.v_max, d.cascade.max_tilt, d.cascade.max_tilt_rate
    xi = np.zeros((n, 9))
    free = np.ones((n, 3))

    # the vehicle: X mixer, rotors clipped to [0, f_max] with first-order lag, rigid body
    mixer = np.asarray(d.mixer, float)
    # cmd columns [T, u_pitch, u_roll, tau_z] -> rotor commands (tau_x is roll, tau_y pitch)
    alloc = np.linalg.inv(mixer).T[[0, 2, 1, 3]]
    f_max = d.limits.rotor_max_n
    f = np.full((n, 4), d.limits.hover_thrust_n / 4.0)
    lag_up, lag_down = (1.0 - math.exp(-ts / tau) for tau in (v.motor_tau_up_s, v.motor_tau_down_s))
    jx, jy, jz = v.inertia_kgm2
    # wrench -> [dv (along -z body), dw_x, dw_y, dw_z] per tick
    to_rates = mixer.T * np.array([-ts / v.mass_kg, ts / jx, ts / jy, ts / jz])
    gyro = np.array([ts * (jy - jz) / jx, ts * (jz - jx) / jy, ts * (jx - jy) / jz])
    g_ts = ts * v.gravity_mps2
    cmd = np.zeros((n, 4))

    min_cos_tilt = np.ones(n)
    inside = np.zeros(n, dtype=np.int64)      # ticks in a row within the radius
    entered = np.full(n, np.nan)              # start of the last stretch inside, s
    k = 0
    with np.errstate(all="ignore"):
        for k in range(ticks):
            # reference shaper towards the hover point (CONTROLLER.md, "Reference shaper")
            c = _limit(-sh.kp * sh_p, sh.v_max)[0]
            c = _limit(sh.kv * (c - sh_v), sh.a_max)[0]
            sh_a = sh_a + _limit(c - sh_a, sh.jerk_step)[0]
            sh_v = _limit(sh_v + ts * sh_a, sh.v_max)[0]
            sh_p = sh_p + ts * sh_v
            # the saturated cascade (CONTROLLER.md, "Low-level step")
            err = p - sh_p
            e = np.minimum(np.maximum(err, -emax), emax)
            vc, g_v = _limit(sh_v - e * kpv, vmax)
            im = xi @ ki
            tc, g_t = _limit(sh_a[:, :2] * aff + (vc[:, :2] - vel[:, :2]) * gt + im[:, :2], tilt_max)
            rc, a1 = _clip((tc - eul[:, 1::-1]) * gr, -rate_max, rate_max)
            cmd[:, 1:3], a2 = _clip((w[:, 1::-1] - rc) * krate, -tmax, tmax)
            cmd[:, 0], a3 = _clip((vel[:, 2] - vc[:, 2]) * kn["vertical"][1] + im[:, 2] + ver.u_offset,
                                  ver.u_min, ver.u_max)
            # yaw starts at 0 and stays far from the firmware's +-pi wrap
            cmd[:, 3] = _clip(kn["yaw"][0] * eul[:, 2] + kn["yaw"][1] * w[:, 2], -yaw.u_max, yaw.u_max)[0]
            speed_free = g_v == 1.0
            free[:, :2] = (speed_free & (g_t == 1.0)) & ~(a1 | a2)
            free[:, 2:] = speed_free & ~a3[:, None]
            xi = xi + (xi @ step_m + e @ gd) * (free @ spread)
            # rotors, then one semi-implicit Euler step of the rigid body with the wrench held
            f_cmd = np.minimum(np.maximum(cmd @ alloc, 0.0), f_max)
            f = f + (f_cmd - f) * np.where(f_cmd > f, lag_up, lag_down)
            dvw = f @ to_rates
            sn, cs = np.sin(eul), np.cos(eul)
            s_stc = sn[:, 1] * cs[:, 0]
            dv = dvw[:, 0]
            vel[:, 0] += dv * (cs[:, 2] * s_stc + sn[:, 2] * sn[:, 0])
            vel[:, 1] += dv * (sn[:, 2] * s_stc - cs[:, 2] * sn[:, 0])
            vel[:, 2] += dv * (cs[:, 1] * cs[:, 0]) + g_ts
            p += ts * vel
            w0, w1, w2 = w[:, 0].copy(), w[:, 1].copy(), w[:, 2].copy()
            w[:, 0] += dvw[:, 1] + gyro[0] * w1 * w2
            w[:, 1] += dvw[:, 2] + gyro[1] * w2 * w0
            w[:, 2] += dvw[:, 3] + gyro[2] * w0 * w1
            a = sn[:, 0] * w[:, 1] + cs[:, 0] * w[:, 2]
            eul[:, 0] += ts * (w[:, 0] + a * (sn[:, 1] / cs[:, 1]))
            eul[:, 1] += ts * (cs[:, 0] * w[:, 1] - sn[:, 0] * w[:, 2])
            eul[:, 2] += ts * (a / cs[:, 1])
            min_cos_tilt = np.minimum(min_cos_tilt, cs[:, 0] * cs[:, 1])
            near = (err * err) @ _ONES[:, 0] <= RECOVERY_RADIUS_M ** 2
            inside = np.where(near, inside + 1, 0)
            if inside.min() >= hold:
                break
    flipped = ~(min_cos_tilt > 0.0) | ~np.isfinite(p).all(1) | ~np.isfinite(eul).all(1)
    recovered = (inside >= hold) & ~flipped
    t_rec = np.where(recovered, (k + 1 - inside) * ts, np.inf)
    max_tilt = np.where(flipped, math.pi, np.arccos(np.minimum(min_cos_tilt, 1.0)))
    return RecoveryResult(labels=labels, horizon_s=horizon, recovered=recovered,
                          recovery_time_s=t_rec, max_tilt_rad=max_tilt,
                          tilt_ok=max_tilt <= v.max_tilt_rad + TILT_OVERSHOOT_RAD,
                          flipped=flipped, flown_s=(k + 1) * ts)

