"""What the receiver's EMI does to the ES heading: the noise-aware heading gain and check 5c.

The conditioned signal ``y = |h|^(-1/3)`` carries the EMI as ``sigma_y = (1/3) y^4 sigma_h``
(first order; ``sigma_h = noise_max / sqrt(5)`` is the spread of one component of a vector
uniform in the EMI ball), i.e. it grows as distance^4, while the useful orbit modulation
``|grad y| * radius`` does not grow at all.  Through the heading ``phase + kappa y_f`` that
noise becomes a heading noise ``kappa * g_lp * sigma_y`` (``g_lp`` the white-noise gain of the
ARVA low-pass): far away and under strong EMI it is radians, the heading randomises, the
loiter centre random-walks at the orbit speed, goes further, and the noise grows further.

The firmware therefore integrates the heading in increments, ``theta += k(y) * dy_f``
(firmware/CONTROLLER.md, "ARVA sample"), with ``k = KAPPA`` while ``KAPPA * g_lp * sigma_y``
is at most the bound ``arva.heading_noise_max_rad`` under the EMI the receiver is qualified
for (``arva.qualified_noise_max``), and ``KAPPA * Y4_KNEE / y^4`` beyond, so the heading
noise never exceeds the bound.  The price is a slower averaged descent far away (the drift
``k alpha |grad y| / 2`` falls with k): drift against diffusion is what
:func:`es_noise_prediction` measures and ``es_noise`` checks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .checks import Check

#: Largest ``Y4_KNEE`` (the knee is "never": y <= 1/cbrt(MIN_FIELD) <= 4.7e6, y^4 < 5e26,
#: and KAPPA * Y4_KNEE stays finite in binary32).
Y4_KNEE_MAX = 1e30

#: Check 5c: walkers, flight time and the fraction that must close in (see es_noise_prediction).
WALKERS = 200
CHECK_TIME_S = 600.0
CLOSE_IN_M = 5.0
CLOSE_IN_FRACTION = 0.95
#: Start of the check, as a fraction of the receiver range (where the strip search hears the
#: victim first; beyond the range there is no signal at all).
START_FRACTION_OF_RANGE = 0.8


def lowpass_noise_gain(lowpass) -> float:
    """Standard deviation of the Tustin low-pass output per unit of white input,
    ``sqrt(sum h_k^2) = sqrt(2 b^2 / (1 - a))``."""
    return math.sqrt(2.0 * lowpass.b ** 2 / (1.0 - lowpass.a))


def emi_sigma(noise_max: float) -> float:
    """Spread of the EMI along the field of a vector uniform in the ball of ``noise_max``."""
    return noise_max / math.sqrt(5.0)


def heading_knee(kappa: float, lowpass, qualified_noise_max: float, bound_rad: float) -> float:
    """``Y4_KNEE``: the y^4 at which ``kappa * g_lp * (1/3) y^4 sigma_h`` reaches ``bound_rad``."""
    s = kappa * lowpass_noise_gain(lowpass) * emi_sigma(qualified_noise_max) / 3.0
    if s <= 0.0:
        return Y4_KNEE_MAX
    return min(bound_rad / s, Y4_KNEE_MAX)


@dataclass(frozen=True)
class ESNoisePrediction:
    """Outcome of the ES reference alone under the qualified EMI, from ``start_m`` away."""

    start_m: float
    noise_max: float
    heading_noise_start_rad: float    # k(y) * g_lp * sigma_y at the start
    closed_in: float                  # fraction whose loiter centre is within CLOSE_IN_M at the end
    lost: float                       # fraction whose centre left the receiver range
    median_time_s: float              # median time to CLOSE_IN_M (inf if fewer than half)
    drift_mps: float                  # mean closing speed over the first 60 s
    spread_m: float                   # std of the walkers' distance after 60 s
    small_orbit: float = 0.0          # fraction flying the orbit schedule's small orbit at the end


def es_noise_prediction(design, noise_max: float | None = None, start_m: float | None = None,
                        y4_knee: float | None = None, walkers: int = WALKERS,
                        time_s: float = CHECK_TIME_S, seed: int = 5) -> ESNoisePrediction:
    """Fly the ES reference law alone (no vehicle) on the weakest field, under EMI.

    The field is the transmitter's broadside one in every direction (``|h| = 1/(4 pi d^3)``,
    the smallest magnitude at distance d, hence the largest y and EMI effect) with the victim
    on the plane; the receiver reads ``|h e + w|`` with ``w`` uniform in the ball of
    ``noise_max`` once per ARVA period, nothing beyond ``sim.arva_range_m``.  The samples go
    through the firmware's chain in float64: validity window, gate, low-pass, heading
    increments with the gain knee; the ES step moves the reference on the scheduled orbit
    (alpha_max, or alpha_near once the centre has settled where y^4 <= Y4_SETTLE; the alpha
    filter per sample; the gain ``kappa alpha_max / max(alpha, target, alpha_near)``; the
    centre compared once per orbit, as the firmware does).  Walkers that leave the range are
    lost.

    Parameters
    ----------
    design : design.Design
    noise_max : float, optional
        EMI ball radius (default ``arva.qualified_noise_max``).
    start_m : float, optional
        Start distance (default ``START_FRACTION_OF_RANGE * sim.arva_range_m``).
    y4_knee : float, optional
        Override the design's knee (``Y4_KNEE_MAX``: no gain limit).
    """
    cfg, es, arva = design.config, design.es, design.arva
    q = cfg.arva.qualified_noise_max if noise_max is None else float(noise_max)
    rng_m = cfg.sim.arva_range_m
    d0 = START_FRACTION_OF_RANGE * rng_m if start_m is None else float(start_m)
    knee = es.y4_knee if y4_knee is None else float(y4_knee)
    gen = np.random.default_rng(seed)
    n = walkers
    per_sample = design.rates.es_hz // design.rates.arva_hz
    samples = int(round(time_s * design.rates.arva_hz))
    lp_a, lp_c = arva.lowpass.a, arva.lowpass.c
    # the alpha filter over one ARVA period (per_sample ES steps) and the orbit schedule
    f_a = es.alpha_filter.a ** per_sample
    alpha = np.full(n, es.alpha_max)
    target = np.full(n, es.alpha_max)
    settled = np.zeros(n, dtype=int)
    h_min = max(arva.min_field, 1.0 / (4.0 * math.pi * rng_m ** 3))

    ang = gen.uniform(-math.pi, math.pi, n)
    pos = d0 * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    phase = gen.uniform(-math.pi, math.pi, n)
    theta = np.zeros(n)
    lp_e = np.zeros(n)
    u_prev = np.zeros(n)
    y_f = np.zeros(n)
    have = np.zeros(n, dtype=bool)
    held = np.zeros(n, dtype=bool)
    since = np.zeros(n)                                 # ES steps since the last accepted sample
    lost = np.zeros(n, dtype=bool)
    t_in = np.full(n, np.inf)
    d60 = None
    # the per_sample ES steps between two samples at a constant theta, in closed form:
    # sum_j exp(i (phase + theta + j omega T)) = exp(i (phase + theta)) * walk
    walk = complex(np.sum(np.exp(1j * es.omega_ts * np.arange(per_sample))))
    g_lp = lowpass_noise_gain(arva.lowpass)

    def gain(yo):
        ks = es.kappa_alpha / np.maximum(np.maximum(alpha, target), es.alpha_near)
        y4 = np.maximum((yo * yo) * (yo * yo), 1e-30)         # y_f is 0 before the first sample
        return np.where(ks * y4 <= es.kappa * knee, ks, es.kappa * knee / y4)

    head0 = None
    c_prev = _centre(pos, phase + theta, es.radius_m)
    for k in range(samples):
        d = np.hypot(pos[:, 0], pos[:, 1])     # the receiver is on the reference
        w = _ball(gen, q, n)
        h = 1.0 / (4.0 * math.pi * d ** 3)
        hm = np.sqrt((h + w[:, 0]) ** 2 + w[:, 1] ** 2 + w[:, 2] ** 2)
        valid = (hm >= h_min) & (hm <= arva.max_field) & ~lost
        y = 1.0 / np.cbrt(np.where(valid, hm, 1.0))
        if head0 is None:
            head0 = float(np.median(gain(y) * g_lp * y ** 4 * emi_sigma(q) / 3.0))
        radius = np.sqrt(alpha / es.omega)
        step_len = np.sqrt(alpha * es.omega) * es.ts
        reinit = valid & (~have | (since >= es.timeout_steps))
        first = valid & ~have
        gate = arva.gate_step * since + arva.gate_noise * u_prev ** 4
        inside = valid & ~reinit & (np.abs(y - u_prev) <= gate)
        yo = y_f.copy()
        e_new = lp_a * lp_e + lp_c * (y - u_prev)
        lp_e = np.where(inside, e_new, np.where(reinit, 0.0, lp_e))
        u_prev = np.where(inside | reinit, y, u_prev)
        y_f = np.where(inside, y - lp_e, np.where(reinit, y, y_f))
        inc = np.clip(gain(yo) * (y_f - yo), -math.pi, math.pi)
        theta = np.where(inside, theta + inc, np.where(first, es.kappa * y, theta))
        since = np.where(inside | reinit, 0.0, since)
        have |= first
        arg = phase + theta
        hold = since >= es.timeout_steps               # HOLD: the reference goes to the centre
        pos = np.where((hold & ~held)[:, None], _centre(pos, arg, radius), pos)
        back = held & ~hold                            # signal back: orbit from the centre
        pos = np.where(back[:, None], 2.0 * pos - _centre(pos, arg, radius), pos)
        held = hold
        z = np.exp(1j * arg) * walk
        move = (~lost & have & ~hold)[:, None]
        pos = pos + np.where(move, step_len[:, None] * np.stack([z.real, z.imag], axis=1), 0.0)
        phase = phase + per_sample * es.omega_ts
        since = np.minimum(since + per_sample, es.timeout_steps)
        c = np.where(held[:, None], pos, _centre(pos, phase + theta, radius))
        if es.scheduled:                               # one orbit end per wrap of the phase
            wrapped = move[:, 0] & (phase >= math.pi)
            moved = np.hypot(*(c - c_prev).T)
            y4 = y_f ** 4
            reset = wrapped & ((moved > es.release_step_m) | ~(y4 <= es.y4_settle))
            count = wrapped & ~reset & (moved <= es.settle_step_m)
            settled = np.where(reset, 0, np.where(count, np.minimum(settled + 1, es.settle_orbits), settled))
            c_prev = np.where(wrapped[:, None], c, c_prev)
            target = np.where(settled >= es.settle_orbits, es.alpha_near, es.alpha_max)
            alpha = target + (alpha - target) * np.where(move[:, 0], f_a, 1.0)
        phase = np.where(phase >= math.pi, phase - 2.0 * math.pi, phase)
        d = np.hypot(c[:, 0], c[:, 1])
        lost |= d > rng_m + es.radius_m          # the whole orbit out of range
        t = (k + 1) * per_sample * es.ts
        t_in = np.where(np.isinf(t_in) & (d <= CLOSE_IN_M) & ~lost, t, t_in)
        if d60 is None and t >= 60.0:
            d60 = d.copy()
    d_end = d
    closed = float(np.mean((d_end <= CLOSE_IN_M) & ~lost))
    if d60 is None:
        d60 = d_end
    return ESNoisePrediction(start_m=d0, noise_max=q, heading_noise_start_rad=head0 or 0.0,
                             closed_in=closed, lost=float(np.mean(lost)),
                             median_time_s=float(np.median(t_in)),
                             drift_mps=float((d0 - np.mean(d60)) / 60.0),
                             spread_m=float(np.std(d60)),
                             small_orbit=float(np.mean(target < es.alpha_max)))


def _centre(pos: np.ndarray, arg: np.ndarray, radius) -> np.ndarray:
    """Loiter centre of a reference at ``pos`` heading ``arg`` (the firmware's hold point)."""
    return pos + np.reshape(radius, (-1, 1)) * np.stack([-np.sin(arg), np.cos(arg)], axis=1)


def _ball(gen: np.random.Generator, radius: float, n: int) -> np.ndarray:
    v = gen.standard_normal((n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    return v * (radius * gen.random(n) ** (1.0 / 3.0))[:, None]


def es_noise_check(design):
    """Check 5c ``es_noise``: from ``START_FRACTION_OF_RANGE`` of the receiver range under the
    qualified EMI, at least ``CLOSE_IN_FRACTION`` of the ES references close in to
    ``CLOSE_IN_M`` of the victim within ``CHECK_TIME_S`` (the rest random-walk or are slow)."""
    p = es_noise_prediction(design)
    return Check("es_noise", p.closed_in >= CLOSE_IN_FRACTION,
                 f"from {p.start_m:.0f} m under EMI {p.noise_max:.3g} (arva.qualified_noise_max): "
                 f"heading noise {p.heading_noise_start_rad:.2f} rad, {100 * p.closed_in:.0f} % of "
                 f"{WALKERS} ES references within {CLOSE_IN_M:g} m after {CHECK_TIME_S:g} s (median "
                 f"{p.median_time_s:.0f} s), {100 * p.lost:.0f} % walked out of range"
                 + (f", {100 * p.small_orbit:.0f} % on the small orbit" if design.es.scheduled else "") + "; "
                 f">= {100 * CLOSE_IN_FRACTION:.0f} % required")
