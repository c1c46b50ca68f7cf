"""The design computation: one validated :class:`Config` in, one immutable :class:`Design` out.

Everything the generated C, the host simulator and the PX4 module use is an attribute of
:class:`Design`; nothing downstream recomputes or types in a constant.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .analysis import bandwidth, run_checks
from .cascade import CascadeDesign, cascade_design
from .checks import Check
from .config import Config
from .filters import FirstOrderTustin, first_order_lowpass, lowpass_from_cutoff
from .geometry import SearchGeometry, search_geometry
from .loop_structure import LOOP_BY_NAME, LOOPS, POSITION_LOOPS
from .loops import LoopDesign, design_loop
from .rigid_body import decoupled_subsystems, hover_jacobians, newton_euler
from .es_noise import Y4_KNEE_MAX, heading_knee
from .firmware_spec import CBRT_DOMAIN, INPUT_LIMITS, TRIG_RANGE
from .vehicle import ActuatorLimits, actuator_limits, mixer_matrix

__all__ = ["CBRT_DOMAIN", "Check", "Design", "INPUT_LIMITS", "TRIG_RANGE", "compute_design"]

#: How long the low-level law flies blind (the estimator output frozen: the body-rate triple
#: repeating) before the position and velocity count as invalid, s; levelling the predicted
#: attitude carries on beyond it (firmware/CONTROLLER.md, "Blind ticks").
BLIND_MAX_S = 1.0

#: Margins of the ARVA gate over the flight part and the EMI part of the largest change of y.
GATE_MARGIN_FLIGHT = 1.5
GATE_MARGIN_NOISE = 2.0


@dataclass(frozen=True)
class Rates:
    llc_hz: int
    es_hz: int
    arva_hz: int

    @property
    def ts_llc(self) -> float:
        return 1.0 / self.llc_hz

    @property
    def ts_es(self) -> float:
        return 1.0 / self.es_hz

    @property
    def ts_arva(self) -> float:
        return 1.0 / self.arva_hz

    @property
    def ticks_per_es(self) -> int:
        return self.llc_hz // self.es_hz

    @property
    def ticks_per_arva(self) -> int:
        return self.llc_hz // self.arva_hz

    @property
    def blind_ticks(self) -> int:
        """Ticks of :data:`BLIND_MAX_S`: blind ticks flown before position and velocity count as invalid."""
        return int(round(BLIND_MAX_S * self.llc_hz))


@dataclass(frozen=True)
class ESDesign:
    """The ES reference generator, discretised by forward Euler at the ES rate."""

    alpha_max: float
    kappa: float
    omega: float
    ts: float
    alpha_filter: FirstOrderTustin
    timeout_steps: int
    hold_step_m: float
    #: Orbit schedule (CONTROLLER.md, "Orbit schedule"): alpha of the small orbit flown once
    #: the loiter centre has settled (alpha_max: none), the settle and release thresholds on the
    #: centre's move per orbit, and the settled orbits needed.
    alpha_near: float
    settle_step_m: float
    settle_orbits: int
    release_step_m: float
    #: y^4 beyond which the small orbit is not flown (its heading noise under the qualified EMI
    #: would exceed es.settle_heading_noise_max_rad; design/es_noise.py heading_knee)
    y4_settle: float = Y4_KNEE_MAX
    #: y^4 beyond which the heading gain falls as KAPPA * y4_knee / y^4 (design/es_noise.py)
    y4_knee: float = Y4_KNEE_MAX
    #: ES steps in SEEK and HOLD without a sample above the detection threshold after which the
    #: strip search resumes (mission.strip_resume_s)
    resume_steps: int = 0
    #: ES steps the strip search waits for the next sample above the detection threshold
    #: (mission.detect_window_s)
    dwell_steps: int = 0

    @property
    def omega_ts(self) -> float:
        return self.omega * self.ts

    @property
    def kappa_y4(self) -> float:
        """Heading gain beyond the knee times y^4, ``kappa * y4_knee``."""
        return self.kappa * self.y4_knee

    @property
    def kappa_alpha(self) -> float:
        """``kappa * alpha_max``: the heading gain times alpha, kept by the orbit schedule."""
        return self.kappa * self.alpha_max

    @property
    def kappa_near(self) -> float:
        """Heading gain on the small orbit, ``kappa * alpha_max / alpha_near``."""
        return self.kappa_alpha / self.alpha_near

    @property
    def radius_near_m(self) -> float:
        """Radius of the small orbit, ``sqrt(alpha_near / omega)``."""
        return math.sqrt(self.alpha_near / self.omega)

    @property
    def scheduled(self) -> bool:
        """True if the orbit shrinks once the centre has settled (``alpha_near < alpha_max``)."""
        return self.alpha_near < self.alpha_max

    @property
    def speed_mps(self) -> float:
        """Reference speed on the plane, ``sqrt(alpha_max omega)``."""
        return math.sqrt(self.alpha_max * self.omega)

    @property
    def radius_m(self) -> float:
        """Orbit radius ``speed / omega = sqrt(alpha_max / omega)`` (the paper's 3.6 m is an erratum)."""
        return math.sqrt(self.alpha_max / self.omega)

    @property
    def centripetal_mps2(self) -> float:
        return self.speed_mps * self.omega

    @property
    def period_s(self) -> float:
        return 2.0 * math.pi / self.omega


@dataclass(frozen=True)
class ShaperDesign:
    """The reference shaper between the ES and the loops (CONTROLLER.md, "Reference shaper"):
    a speed-, acceleration- and jerk-limited follower of the ES target at the low-level rate."""

    kp: float
    kv: float
    v_max: float
    a_max: float
    jerk_max: float
    ts: float

    @property
    def jerk_step(self) -> float:
        """Largest change of the shaper's acceleration per tick, m/s^2."""
        return self.jerk_max * self.ts


@dataclass(frozen=True)
class ArvaDesign:
    """Receiver chain: sample validity window, the Tustin low-pass on y at the ARVA rate and
    the gate on y (``|y - y_prev| <= gate_step * es_steps + gate_noise * y_prev^4``)."""

    lowpass: FirstOrderTustin
    min_field: float
    max_field: float
    gate_step: float = 0.0
    gate_noise: float = 0.0
    #: First-signal threshold on |h_m|, mission.detect_margin * arva.qualified_noise_max (0: any
    #: valid sample), and the largest |h_m| of EMI alone at the qualified level (:func:`emi_floor`).
    detect_field: float = 0.0
    emi_floor: float = 0.0

    @property
    def y_max(self) -> float:
        return 1.0 / np.cbrt(self.min_field)


@dataclass(frozen=True, eq=False)
class Design:
    """Every discrete-time constant and derived figure of one configuration."""

    config: Config
    rates: Rates
    es: ESDesign
    arva: ArvaDesign
    geometry: SearchGeometry
    loops: dict[str, LoopDesign]
    shaper: ShaperDesign
    cascade: CascadeDesign
    limits: ActuatorLimits
    mixer: np.ndarray
    hover_a: np.ndarray
    hover_b: np.ndarray
    max_ref_accel_mps2: float
    max_heading_jump_rad: float
    bandwidth_rad_s: dict[str, float]
    checks: tuple[Check, ...]

    @property
    def config_hash(self) -> str:
        return self.config.hash

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks)

    @property
    def failed(self) -> list[Check]:
        return [c for c in self.checks if not c.ok]

    @property
    def bandwidth_ratio(self) -> dict[str, float]:
        return {k: v / self.es.omega for k, v in self.bandwidth_rad_s.items()}


def reference_acceleration(es: ESDesign, chunk: int = 1 << 16) -> float:
    """Worst ``|v_{k+1} - v_k| / T`` of the noise-free discrete ES reference (alpha ramp + orbit).

    The recursion is run with the design's own alpha filter from alpha = 0 until alpha is
    within 1e-9 of alpha_max, with the argument advancing by ``omega T`` per step (y constant).
    After the input steps to alpha_max the filter error is ``e_k = a e_{k-1}`` and the phase
    a running sum, so the steps are evaluated a chunk at a time (the same operations in the
    same order as step by step; millions of steps for a long lambda at a high ES rate).
    """
    a_f = es.alpha_filter
    n = int(40 * a_f.tau_s / es.ts) + 10 * int(es.period_s / es.ts) + 10
    worst, v_prev = 0.0, np.zeros(2)
    e_prev, phase_prev = None, 0.0
    for start in range(0, n, chunk):
        m = min(chunk, n - start)
        factors = np.full(m, a_f.a)
        factors[0] = a_f.c * es.alpha_max if e_prev is None else a_f.a * e_prev
        e = np.cumprod(factors)
        steps = np.full(m, es.omega_ts)
        steps[0] = 0.0 if e_prev is None else phase_prev + es.omega_ts
        phase = np.cumsum(steps)
        speed = np.sqrt((es.alpha_max - e) * es.omega)
        v = speed[:, None] * np.stack([np.cos(phase), np.sin(phase)], axis=1)
        dv = np.diff(np.vstack([v_prev, v]), axis=0)
        worst = max(worst, float(np.max(np.hypot(dv[:, 0], dv[:, 1]))) / es.ts)
        v_prev, e_prev, phase_prev = v[-1], e[-1], phase[-1]
    return worst


def max_plane_gradient(geometry: SearchGeometry, half_width_m: float = 60.0, n: int = 241) -> float:
    """Largest ``|grad y|`` of the noise-free conditioned map on the plane, over a square of
    ``half_width_m`` around the start point (central differences on an n x n grid)."""
    c = geometry.start_plane[:2]
    xs = np.linspace(c[0] - half_width_m, c[0] + half_width_m, n)
    ys = np.linspace(c[1] - half_width_m, c[1] + half_width_m, n)
    xx, yy = np.meshgrid(xs, ys, indexing="ij")
    y = geometry.conditioned_on_plane(np.stack([xx, yy], axis=-1))
    gx, gy = np.gradient(y, xs, ys)
    return float(np.max(np.hypot(gx, gy)))


def emi_floor(cfg: Config) -> float:
    """The largest ``|h_m|`` the receiver reads with no transmitter in range, at the qualified EMI.

    The EMI is the ball of ``arva.qualified_noise_max`` plus the quasi-constant bias, which the
    campaigns scale with the ball (``sim.arva_bias`` at ``sim.arva_noise_max``): so at the
    qualified level ``q + |bias| q / noise_max`` (``q + |bias|`` for a noise-free simulation).
    """
    q, n = cfg.arva.qualified_noise_max, cfg.sim.arva_noise_max
    bias = math.sqrt(sum(b * b for b in cfg.sim.arva_bias))
    return q + bias * (q / n if n > 0.0 else 1.0)


def compute_design(cfg: Config) -> Design:
    """Run the whole design for one configuration.

    Parameters
    ----------
    cfg : Config
        A validated configuration (:func:`design.config.load_config`).

    Returns
    -------
    Design
        Immutable; check ``design.ok`` (or ``design.failed``) before generating code.
    """
    v = cfg.vehicle
    rates = Rates(cfg.rates.llc_hz, cfg.rates.es_hz, cfg.rates.arva_hz)
    f = newton_euler(v.mass_kg, v.inertia_kgm2, v.gravity_mps2)
    a_h, b_h = hover_jacobians(f, v.mass_kg, v.gravity_mps2)
    subs = decoupled_subsystems(a_h, b_h)
    limits = actuator_limits(v, cfg.llc.torque_margin, cfg.llc.thrust_margin)

    loops = {}
    for lp in LOOPS:
        a_c, b_c = subs[lp.name]
        w = getattr(cfg.llc, lp.name)
        if lp.actuator == "thrust":
            lo, hi, off = limits.thrust_min_n, limits.thrust_max_n, limits.hover_thrust_n
        else:
            tmax = limits.torque_max_nm[lp.axis]
            lo, hi, off = -tmax, tmax, 0.0
        loops[lp.name] = design_loop(lp, a_c, b_c, rates.ts_llc, cfg.es.omega_rad_s, w.q, w.r,
                                     lo, hi, off)

    es_speed = math.sqrt(cfg.es.alpha_max * cfg.es.omega_rad_s)
    es = ESDesign(alpha_max=cfg.es.alpha_max, kappa=cfg.es.kappa, omega=cfg.es.omega_rad_s,
                  ts=rates.ts_es,
                  alpha_filter=first_order_lowpass(cfg.es.alpha_filter_lambda_s, rates.ts_es),
                  timeout_steps=max(1, int(round(cfg.es.signal_timeout_s * rates.es_hz))),
                  hold_step_m=es_speed * rates.ts_es, alpha_near=cfg.es.alpha_near,
                  settle_step_m=cfg.es.settle_step_m, settle_orbits=cfg.es.settle_orbits,
                  release_step_m=cfg.es.release_step_m,
                  resume_steps=max(1, int(round(cfg.mission.strip_resume_s * rates.es_hz))),
                  dwell_steps=max(1, int(round(cfg.mission.detect_window_s * rates.es_hz))))
    geometry = search_geometry(cfg.scenario)
    grad = max_plane_gradient(geometry)
    # y can move by |grad y| per metre flown (at most v_max per second; margin 1.5) and by
    # the EMI: |h| changes by up to 2 noise_max between samples, and dy = |dh| y^4 / 3 (margin 2)
    arva = ArvaDesign(lowpass=lowpass_from_cutoff(cfg.arva.lowpass_cutoff_hz, rates.ts_arva),
                      min_field=cfg.arva.min_field, max_field=cfg.arva.max_field,
                      gate_step=GATE_MARGIN_FLIGHT * grad * v.v_max_mps * rates.ts_es,
                      gate_noise=GATE_MARGIN_NOISE * 2.0 * cfg.sim.arva_noise_max / 3.0,
                      detect_field=cfg.mission.detect_margin * cfg.arva.qualified_noise_max,
                      emi_floor=emi_floor(cfg))
    es = dataclasses.replace(es, y4_knee=heading_knee(es.kappa, arva.lowpass, cfg.arva.qualified_noise_max,
                                                      cfg.arva.heading_noise_max_rad),
                             y4_settle=heading_knee(es.kappa_near, arva.lowpass, cfg.arva.qualified_noise_max,
                                                    cfg.es.settle_heading_noise_max_rad))
    shaper = ShaperDesign(kp=cfg.llc.shaper_kp_per_s, kv=cfg.llc.shaper_kv_per_s, v_max=v.v_max_mps,
                          a_max=v.a_max_mps2, jerk_max=v.jerk_max_mps3, ts=rates.ts_llc)
    cascade = cascade_design(loops, v.v_max_mps, v.max_tilt_rad, v.max_tilt_rate_rad_s)

    bw = {name: bandwidth(loops[name]) for name in POSITION_LOOPS}
    acc = reference_acceleration(es)
    # each ARVA sample moves y_f by up to |grad y| * speed * T_arva (before the low-pass),
    # which turns the ES heading kappa * y_f by a step: the one acceleration the smooth
    # reference analysis above cannot include.
    jump = es.kappa * grad * es.speed_mps * rates.ts_arva
    partial = Design(config=cfg, rates=rates, es=es, arva=arva, geometry=geometry, loops=loops,
                     shaper=shaper, cascade=cascade,
                     limits=limits, mixer=mixer_matrix(v), hover_a=a_h, hover_b=b_h,
                     max_ref_accel_mps2=acc, max_heading_jump_rad=jump, bandwidth_rad_s=bw,
                     checks=())
    return Design(**{**partial.__dict__, "checks": tuple(run_checks(partial))})
