"""Typed configuration: one TOML file describes the scenario, the vehicle and every tuning choice.

The schema is a tree of frozen dataclasses.  Each field carries its unit, its allowed range
and a one-line description in ``metadata``; :func:`load_config` checks every value against
them and raises :class:`ConfigError` naming the field, the value and the allowed range.
Nothing downstream reads the raw TOML dictionary.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from importlib import resources
from dataclasses import dataclass, field
from pathlib import Path
import typing
from typing import Any, get_args, get_origin

from arva_es.errors import ConfigError
from arva_es.files import read_small_text

from .loop_structure import LOOP_BY_NAME, LOOPS
from .toml_schema import check_number, describe_range, load_toml

#: The recommended configuration (package data of ``arva_es.configs``), the default of every
#: command and of :func:`load_config`: an overlay of ``tuned.toml`` and through it of
#: ``paper.toml``.  A :class:`importlib.resources.abc.Traversable`, readable with
#: ``read_text`` whether the package is a checkout, an editable install or a wheel.
DEFAULT_CONFIG_PATH = resources.files("arva_es.configs") / "default.toml"
#: The paper's reproduction: its scenario and tuning, every value the paper leaves open
#: chosen; the full file every packaged overlay ends on.  ``--config paper``.
PAPER_CONFIG_PATH = resources.files("arva_es.configs") / "paper.toml"


#: Largest configuration file read, bytes (paper.toml, the longest shipped, is about 14 KiB): a device such as
#: /dev/zero or a wrong file is refused instead of read into memory.
MAX_CONFIG_BYTES = 256 * 1024


def _spec(lo=None, hi=None, *, unit="", doc="", lo_open=False, hi_open=False, length=None):
    return {"lo": lo, "hi": hi, "unit": unit, "doc": doc, "lo_open": lo_open,
            "hi_open": hi_open, "length": length}


def _f(lo=None, hi=None, **kw):
    """A field with range metadata; no default, so every value must be in the file."""
    return field(metadata=_spec(lo, hi, **kw))


@dataclass(frozen=True)
class Scenario:
    """The paper's Table "Simulation parameters" (NED inertial frame, ZYX angles)."""

    victim_ned_m: tuple[float, float, float] = _f(-1e4, 1e4, unit="m", length=3,
                                                  doc="victim (transmitter) position, inertial NED")
    transmitter_rpy_rad: tuple[float, float, float] = _f(-2 * math.pi, 2 * math.pi, unit="rad", length=3,
                                                         doc="transmitter roll, pitch, yaw to inertial")
    plane_origin_ned_m: tuple[float, float, float] = _f(-1e4, 1e4, unit="m", length=3,
                                                        doc="search-plane origin iO_p, inertial NED")
    plane_rpy_rad: tuple[float, float, float] = _f(-math.pi / 2, math.pi / 2, unit="rad", length=3,
                                                   doc="search-plane roll, pitch, yaw to inertial")
    start_ned_m: tuple[float, float, float] = _f(-1e4, 1e4, unit="m", length=3,
                                                 doc="drone start position, inertial NED")


@dataclass(frozen=True)
class Rates:
    """Loop rates; the ES and ARVA periods must be whole multiples of the low-level period."""

    llc_hz: int = _f(50, 2000, unit="Hz", doc="low-level controller rate")
    es_hz: int = _f(1, 100, unit="Hz", doc="extremum-seeking rate")
    arva_hz: int = _f(1, 10, unit="Hz", doc="ARVA receiver sample rate")


@dataclass(frozen=True)
class ES:
    """Bounded-update-rate extremum seeking (paper eq. ChosenES) and its alpha filter."""

    alpha_max: float = _f(0.01, 1000.0, doc="final value of alpha (m^2/s)")
    kappa: float = _f(1e-4, 10.0, unit="rad", doc="gain on the conditioned signal")
    omega_rad_s: float = _f(0.01, 10.0, unit="rad/s",
                            doc="dither (orbit) frequency; at least 8 ES steps per orbit")
    alpha_filter_lambda_s: float = _f(0.1, 1000.0, unit="s", doc="alpha-filter time constant lambda")
    signal_timeout_s: float = _f(0.1, 600.0, unit="s",
                                 doc="ARVA silence after which the ES holds the loiter centre; "
                                     "longer than one ARVA sample interval")
    alpha_near: float = _f(0.01, 1000.0,
                           doc="alpha of the small orbit flown once the loiter centre has settled "
                               "(m^2/s; at most alpha_max, alpha_max: no orbit schedule); the heading "
                               "gain follows as kappa * alpha_max / alpha")
    settle_step_m: float = _f(0.0, 100.0, unit="m",
                              doc="the loiter centre counts as settled over an orbit that moved it "
                                  "at most this far")
    settle_orbits: int = _f(1, 1000, doc="settled orbits after which the small orbit is flown")
    settle_heading_noise_max_rad: float = _f(1e-4, 1e3, unit="rad",
                                             doc="the small orbit is flown only where its heading noise "
                                                 "under the qualified EMI stays below this (1e3: anywhere)")
    release_step_m: float = _f(0.0, 1000.0, unit="m",
                               doc="an orbit that moves the loiter centre further than this restores "
                                   "the large orbit (at least settle_step_m)")


@dataclass(frozen=True)
class Arva:
    """The receiver signal chain: validity window and the low-pass filter on y."""

    lowpass_cutoff_hz: float = _f(1e-3, 0.5, unit="Hz",
                                  doc="cutoff of the first-order low-pass on y (at most Nyquist of 1 Hz)")
    min_field: float = _f(1e-20, 1.0, lo_open=False, doc="smallest field magnitude accepted as a valid sample")
    max_field: float = _f(1e-12, 1e6, doc="largest field magnitude accepted as a valid sample")
    qualified_noise_max: float = _f(0.0, 1e-3,
                                    doc="radius of the uniform per-sample EMI ball the receiver is qualified "
                                        "for (worst case flown; at least sim.arva_noise_max)")
    heading_noise_max_rad: float = _f(1e-3, 1e3, unit="rad",
                                      doc="bound on the ES heading noise std under the qualified EMI: "
                                          "beyond it the heading gain falls as 1/y^4 (1e3: beyond any receiver range)")


@dataclass(frozen=True)
class Vehicle:
    """3DR Iris as in PX4's classic Gazebo model (reference-facts section 4); body frame FRD."""

    mass_kg: float = _f(0.05, 50.0, unit="kg", doc="mass M")
    inertia_kgm2: tuple[float, float, float] = _f(1e-5, 10.0, unit="kg m^2", length=3,
                                                  doc="principal inertia Jxx, Jyy, Jzz")
    gravity_mps2: float = _f(9.0, 10.0, unit="m/s^2", doc="gravity g")
    rotor_xy_m: tuple[tuple[float, float], ...] = _f(-2.0, 2.0, unit="m", length=4,
                                                     doc="rotor positions (x forward, y right), FRD body")
    rotor_spin: tuple[int, ...] = _f(-1, 1, length=4,
                                     doc="+1 if the rotor's reaction torque is +z (down), -1 otherwise")
    rotor_constant: float = _f(1e-9, 1e-2, unit="N/(rad/s)^2", doc="thrust = k * w^2")
    max_rotor_speed_rad_s: float = _f(10.0, 1e5, unit="rad/s", doc="rotor speed limit")
    moment_constant: float = _f(0.0, 1.0, unit="m", doc="reaction torque per newton of thrust")
    motor_tau_up_s: float = _f(1e-4, 1.0, unit="s", doc="rotor lag time constant, spinning up")
    motor_tau_down_s: float = _f(1e-4, 1.0, unit="s", doc="rotor lag time constant, spinning down")
    v_max_mps: float = _f(0.1, 30.0, unit="m/s", doc="platform speed limit")
    a_max_mps2: float = _f(0.1, 30.0, unit="m/s^2", doc="reference acceleration limit")
    jerk_max_mps3: float = _f(0.1, 1000.0, unit="m/s^3", doc="reference jerk limit (reference shaper)")
    max_tilt_rad: float = _f(0.05, 1.2, unit="rad", doc="largest tilt the roll/pitch cascade commands")
    max_tilt_rate_rad_s: float = _f(0.1, 20.0, unit="rad/s",
                                    doc="largest roll/pitch rate the cascade commands")


@dataclass(frozen=True)
class LoopWeights:
    """LQR weights of one loop: diagonal Q over [plant states, internal-model states], scalar R."""

    q: tuple[float, ...] = _f(0.0, 1e9, doc="diagonal of Q")
    r: float = _f(1e-6, 1e9, doc="input weight R")


@dataclass(frozen=True)
class LLC:
    """Low-level controller: LQR weights per loop and the protections around it."""

    # one field per loop of design/loop_structure.py (a test keeps the two in step)
    roll: LoopWeights = _f(doc=LOOP_BY_NAME["roll"].weights_doc)
    pitch: LoopWeights = _f(doc=LOOP_BY_NAME["pitch"].weights_doc)
    yaw: LoopWeights = _f(doc=LOOP_BY_NAME["yaw"].weights_doc)
    vertical: LoopWeights = _f(doc=LOOP_BY_NAME["vertical"].weights_doc)
    max_position_error_m: float = _f(0.1, 100.0, unit="m",
                                     doc="position error clamp fed to the loops")
    shaper_kp_per_s: float = _f(0.01, 100.0, unit="1/s",
                                doc="reference shaper: velocity demand per metre of position error")
    shaper_kv_per_s: float = _f(0.1, 1000.0, unit="1/s",
                                doc="reference shaper: acceleration demand per m/s of velocity error")
    torque_margin: float = _f(0.0, 0.9, doc="fraction of the hover torque authority held back")
    thrust_margin: float = _f(0.0, 0.9, doc="fraction of the total thrust range held back")
    spectral_radius_max: float = _f(0.5, 1.0, hi_open=True,
                                    doc="largest allowed closed-loop spectral radius")
    bandwidth_ratio_min: float = _f(1.0, 1000.0, doc="required position bandwidth / omega")


@dataclass(frozen=True)
class Sim:
    """Host simulation: integration, ARVA interference, wind and sensor noise (not flown)."""

    rk4_substeps: int = _f(1, 64, doc="RK4 steps per low-level tick")
    arva_noise_max: float = _f(0.0, 1e-3, doc="radius of the uniform per-sample EMI vector")
    arva_bias: tuple[float, float, float] = _f(-1e-3, 1e-3, length=3, doc="quasi-constant EMI vector (NED)")
    arva_range_m: float = _f(1.0, 1e4, unit="m", doc="receiver range: no signal below the field of the "
                             "transmitter this far away broadside (its weakest direction)")
    wind_ned_mps: tuple[float, float, float] = _f(-30.0, 30.0, unit="m/s", length=3, doc="constant wind")
    linear_drag_ns_per_m: float = _f(0.0, 10.0, unit="N s/m", doc="drag per m/s of air-relative speed")
    noise_position_m: float = _f(0.0, 10.0, unit="m", doc="position noise standard deviation")
    noise_velocity_mps: float = _f(0.0, 10.0, unit="m/s", doc="velocity noise standard deviation")
    noise_angle_rad: float = _f(0.0, 1.0, unit="rad", doc="attitude noise standard deviation")
    noise_rate_rps: float = _f(0.0, 10.0, unit="rad/s", doc="body-rate noise standard deviation")


@dataclass(frozen=True)
class Locate:
    """Onboard victim localisation: a fixed-size dipole fit over the accepted ARVA samples."""

    recent_samples: int = _f(8, 256, doc="ring buffer of the most recent accepted samples")
    archive_samples: int = _f(1, 256, doc="older samples kept for their spread (one per archive_spacing_m)")
    archive_spacing_m: float = _f(0.1, 100.0, unit="m",
                                  doc="an evicted sample is archived only this far from every archived one")
    fit_min_samples: int = _f(8, 512, doc="samples needed before a fit starts (at most recent + archive)")
    rows_per_step: int = _f(1, 512, doc="samples processed per work-step call (bounds one call's cost)")
    max_iterations: int = _f(1, 200, doc="Levenberg-Marquardt iterations per start")
    start_depths_m: tuple[float, ...] = _f(0.1, 100.0, unit="m",
                                           doc="1 to 8 start depths below the strongest sample (x 3 axes each)")
    field_noise: float = _f(0.0, 1e-3, doc="standard deviation of the EMI on the field magnitude (receiver units)")
    relative_noise: float = _f(1e-6, 0.5, doc="model-error floor, relative standard deviation of the field magnitude")
    position_noise_m: float = _f(0.0, 10.0, unit="m",
                                 doc="standard deviation of the receiver position error per axis and sample (weights the fit)")
    ring_spacing_m: float = _f(0.0, 100.0, unit="m",
                               doc="a sample closer than this to the last one the ring stored is not stored "
                                   "(a hover does not push the informative samples out of the ring)")
    ring_hold_samples: int = _f(1, 10000,
                                doc="one sample in this many is stored even if it did not move by "
                                    "ring_spacing_m (a long hover still reaches the fit)")
    max_variance_factor: float = _f(1.0, 1e6,
                                    doc="a fit whose reduced chi-square exceeds this is inconsistent with the "
                                        "noise the receiver is qualified for: published without a radius")
    work_hz: int = _f(1, 1000, unit="Hz", doc="rate at which the caller runs the work step (divides rates.llc_hz)")
    max_transmitters: int = _f(1, 8, doc="transmitters (receiver tracks) localised at once, one fit each")
    merge_radius_m: float = _f(0.01, 10.0, unit="m",
                               doc="two tracks' fits are one transmitter only if both confidence radii "
                                   "are at most this and their regions meet (half the smallest spacing told apart)")


@dataclass(frozen=True)
class Mission:
    """The mission around the ES: strip search until the first signal, then the dig point.

    The strip search flies parallel lines along x_p over the area of interest (a rectangle
    on the search plane) at most ``strip_spacing_m`` apart, back and forth, until the first
    signal (``detect_samples`` samples above ``detect_margin`` times the qualified EMI, each
    within ``detect_window_s`` of the one before, the strips waiting for them), and resumes where it was left when the signal stays lost for
    ``strip_resume_s``; DIG is entered when the localisation's confidence radius is at most
    ``dig_radius_m`` and left when it exceeds ``dig_release_radius_m`` (firmware/CONTROLLER.md,
    "Mission").
    """

    area_min_m: tuple[float, float] = _f(-1e4, 1e4, unit="m", length=2,
                                         doc="area of interest, smallest (x_p, y_p) on the search plane")
    area_max_m: tuple[float, float] = _f(-1e4, 1e4, unit="m", length=2,
                                         doc="area of interest, largest (x_p, y_p) on the search plane")
    strip_spacing_m: float = _f(1.0, 200.0, unit="m", doc="largest distance between two strip lines")
    strip_speed_mps: float = _f(0.1, 30.0, unit="m/s", doc="reference speed along the strips (<= vehicle.v_max_mps)")
    detect_margin: float = _f(0.0, 1000.0,
                              doc="first-signal threshold on |h_m| in units of arva.qualified_noise_max (0: any "
                                  "valid sample, the paper's rule); above the qualified EMI floor (check detection)")
    detect_samples: int = _f(1, 60, doc="samples above that threshold that end the strip search, each within "
                                        "detect_window_s of the one before (1: one reading)")
    detect_window_s: float = _f(1.0, 600.0, unit="s",
                                doc="after a sample above the threshold the strips wait this long for the "
                                    "next; none: the count starts again and the strips go on")
    strip_resume_s: float = _f(1.0, 86400.0, unit="s",
                               doc="the strip search resumes where it was left once SEEK and HOLD have had no "
                                   "sample above the detection threshold for this long (longer than "
                                   "es.signal_timeout_s; 86400: never within a flight)")
    dig_radius_m: float = _f(0.01, 100.0, unit="m",
                             doc="fly to the dig point once its 95 % confidence radius is at most this")
    dig_release_radius_m: float = _f(0.01, 100.0, unit="m",
                                     doc="leave the dig point when the radius exceeds this (>= dig_radius_m)")
    dig_max_offset_m: float = _f(0.1, 1000.0, unit="m",
                                 doc="a dig point farther than this from the ES reference is refused")
    aperture_time_s: float = _f(0.0, 3600.0, unit="s",
                                doc="longest aperture pattern, and the SEEK time before the next one; 0: no pattern")
    aperture_entry_radius_m: float = _f(0.01, 1000.0, unit="m",
                                        doc="an unconfident fit starts the pattern when its radius is at most this")
    aperture_radius_gain: float = _f(0.05, 10.0,
                                     doc="pattern orbit radius per metre of the fit's burial depth")
    aperture_radius_min_m: float = _f(0.1, 500.0, unit="m", doc="smallest pattern orbit radius")
    aperture_radius_max_m: float = _f(0.1, 500.0, unit="m", doc="largest pattern orbit radius")
    aperture_speed_mps: float = _f(0.1, 30.0, unit="m/s",
                                   doc="reference speed along the pattern orbit (< vehicle.v_max_mps)")
    aperture_design_depth_m: float = _f(0.1, 100.0, unit="m",
                                        doc="deepest burial the pattern is designed for (design check aperture)")
    nav_step_m: float = _f(0.05, 10.0, unit="m",
                           doc="an estimator position this far from its own prediction on one tick is "
                               "a frame step (an unsignalled reset) and moves the mission frame's shift")


#: Most strip lines an area may need (the waypoint index stays small, the config sane).
MAX_STRIP_LINES = 500


def strip_lines(mission: Mission) -> tuple[int, float]:
    """Number of strip lines over the area and their actual spacing (<= strip_spacing_m)."""
    width = mission.area_max_m[1] - mission.area_min_m[1]
    n = int(math.ceil(width / mission.strip_spacing_m)) + 1
    return n, width / (n - 1)


@dataclass(frozen=True)
class Config:
    """The whole configuration; ``source`` and ``sha256`` identify the file it came from."""

    scenario: Scenario
    rates: Rates
    es: ES
    arva: Arva
    vehicle: Vehicle
    llc: LLC
    sim: Sim
    locate: Locate
    mission: Mission
    source: str = field(default="", compare=False, metadata={"internal": True})
    sha256: str = field(default="", metadata={"internal": True})

    @property
    def hash(self) -> str:
        """Short identifier of the configuration, written into every generated file."""
        return self.sha256[:16]


def _describe(spec: dict) -> str:
    return describe_range(spec["lo"], spec["hi"], lo_open=spec["lo_open"], hi_open=spec["hi_open"],
                          unit=spec["unit"])


def _check_number(path: str, value: Any, spec: dict, want_int: bool) -> float | int:
    return check_number(path, value, spec["lo"], spec["hi"], want_int=want_int, lo_open=spec["lo_open"],
                        hi_open=spec["hi_open"], unit=spec["unit"])


def _build(cls, raw: Any, path: str):
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: expected a table, got {raw!r}")
    fields = {f.name: f for f in dataclasses.fields(cls) if not f.metadata.get("internal")}
    unknown = sorted(set(raw) - set(fields))
    if unknown:
        raise ConfigError(f"{path}.{unknown[0]}: unknown key; allowed keys are {', '.join(fields)}")
    values = {}
    for name, f in fields.items():
        sub = f"{path}.{name}" if path else name
        if name not in raw:
            raise ConfigError(f"{sub}: missing ({f.metadata.get('doc', '')})")
        values[name] = _convert(f.type if not isinstance(f.type, str) else eval(f.type, globals()),
                                raw[name], sub, f.metadata)
    return cls(**values)


def _convert(tp, value, path, spec):
    origin = get_origin(tp)
    if dataclasses.is_dataclass(tp):
        return _build(tp, value, path)
    if origin is tuple:
        args = get_args(tp)
        if not isinstance(value, list):
            raise ConfigError(f"{path}: expected a list, got {value!r}")
        n = spec.get("length")
        if args and args[-1] is not Ellipsis:
            n = len(args)
        if n is not None and len(value) != n:
            raise ConfigError(f"{path}: expected {n} entries, got {len(value)} ({value!r})")
        item_type = args[0]
        return tuple(_convert(item_type, v, f"{path}[{i}]", {**spec, "length": None})
                     for i, v in enumerate(value))
    if tp is float:
        return _check_number(path, value, spec, want_int=False)
    if tp is int:
        return _check_number(path, value, spec, want_int=True)
    raise TypeError(f"unsupported schema type {tp!r} at {path}")  # pragma: no cover


def _cross_checks(cfg: Config) -> None:
    r = cfg.rates
    for name, hz in (("es_hz", r.es_hz), ("arva_hz", r.arva_hz)):
        if r.llc_hz % hz:
            raise ConfigError(f"rates.{name}: value {hz} does not divide rates.llc_hz = {r.llc_hz}; "
                              f"allowed: a divisor of {r.llc_hz}")
    if r.es_hz % r.arva_hz:
        raise ConfigError(f"rates.arva_hz: value {r.arva_hz} does not divide rates.es_hz = {r.es_hz}; "
                          f"allowed: a divisor of {r.es_hz}")
    if cfg.es.omega_rad_s / r.es_hz > math.pi / 4:
        raise ConfigError(f"es.omega_rad_s: value {cfg.es.omega_rad_s!r} gives fewer than 8 ES steps "
                          f"per orbit; allowed at most {math.pi / 4 * r.es_hz:g} rad/s at "
                          f"rates.es_hz = {r.es_hz}")
    if cfg.es.signal_timeout_s <= 1.0 / r.arva_hz:
        raise ConfigError(f"es.signal_timeout_s: value {cfg.es.signal_timeout_s!r} is not longer than "
                          f"one ARVA sample interval ({1.0 / r.arva_hz:g} s at rates.arva_hz = "
                          f"{r.arva_hz}); the search would hold between every two samples")
    es = cfg.es
    if es.alpha_near > es.alpha_max:
        raise ConfigError(f"es.alpha_near: value {es.alpha_near!r} is out of range; allowed [0.01, "
                          f"es.alpha_max = {es.alpha_max!r}] (the settled orbit is the smaller one)")
    if es.release_step_m < es.settle_step_m:
        raise ConfigError(f"es.release_step_m: value {es.release_step_m!r} must be at least "
                          f"es.settle_step_m = {es.settle_step_m!r} (hysteresis)")
    nyq = 0.5 * r.arva_hz
    if cfg.arva.lowpass_cutoff_hz >= nyq:
        raise ConfigError(f"arva.lowpass_cutoff_hz: value {cfg.arva.lowpass_cutoff_hz!r} is out of range; "
                          f"allowed (0, {nyq:g}) Hz (below the ARVA Nyquist frequency)")
    if cfg.arva.min_field >= cfg.arva.max_field:
        raise ConfigError(f"arva.min_field: value {cfg.arva.min_field!r} must be below "
                          f"arva.max_field = {cfg.arva.max_field!r}")
    if cfg.arva.qualified_noise_max < cfg.sim.arva_noise_max:
        raise ConfigError(f"arva.qualified_noise_max: value {cfg.arva.qualified_noise_max!r} is below "
                          f"sim.arva_noise_max = {cfg.sim.arva_noise_max!r}; the receiver must be "
                          f"qualified for at least the EMI it is flown with")
    for name, spin in enumerate(cfg.vehicle.rotor_spin):
        if spin not in (-1, 1):
            raise ConfigError(f"vehicle.rotor_spin[{name}]: value {spin!r} is out of range; allowed -1 or 1")
    if sum(cfg.vehicle.rotor_spin) != 0:
        raise ConfigError(f"vehicle.rotor_spin: value {list(cfg.vehicle.rotor_spin)!r} must have two +1 "
                          "and two -1 entries (a quadrotor needs balanced reaction torques)")
    loc = cfg.locate
    if not 1 <= len(loc.start_depths_m) <= 8:
        raise ConfigError(f"locate.start_depths_m: expected 1 to 8 entries, got {len(loc.start_depths_m)}")
    if loc.fit_min_samples > loc.recent_samples + loc.archive_samples:
        raise ConfigError(f"locate.fit_min_samples: value {loc.fit_min_samples} is out of range; allowed "
                          f"[8, {loc.recent_samples + loc.archive_samples}] (recent_samples + archive_samples)")
    if r.llc_hz % loc.work_hz:
        raise ConfigError(f"locate.work_hz: value {loc.work_hz} does not divide rates.llc_hz = {r.llc_hz}; "
                          f"allowed: a divisor of {r.llc_hz}")
    _mission_checks(cfg)
    for loop in LOOPS:
        q = getattr(cfg.llc, loop.name).q
        if len(q) != loop.n_state:
            raise ConfigError(f"llc.{loop.name}.q: expected {loop.n_state} entries, one per state "
                              f"[{', '.join(loop.state_names)}], got {len(q)} ({list(q)!r})")
        if q[0] <= 0.0:
            raise ConfigError(f"llc.{loop.name}.q[0]: value {q[0]!r} must be positive: the loop's "
                              "tracked quantity must carry weight, or the LQR has no stabilising "
                              "solution (e.g. an all-zero Q)")


def _mission_checks(cfg: Config) -> None:
    mis = cfg.mission
    for i, axis in enumerate(("x_p", "y_p")):
        if not mis.area_max_m[i] > mis.area_min_m[i]:
            raise ConfigError(f"mission.area_max_m[{i}]: value {mis.area_max_m[i]!r} must be above "
                              f"mission.area_min_m[{i}] = {mis.area_min_m[i]!r} (the area's {axis} extent)")
    n, _ = strip_lines(mis)
    if n > MAX_STRIP_LINES:
        raise ConfigError(f"mission.strip_spacing_m: value {mis.strip_spacing_m!r} gives {n} strip lines "
                          f"over the area; allowed at most {MAX_STRIP_LINES}")
    if mis.detect_window_s <= 1.0 / cfg.rates.arva_hz:
        raise ConfigError(f"mission.detect_window_s: value {mis.detect_window_s!r} must be longer than one "
                          f"ARVA sample interval ({1.0 / cfg.rates.arva_hz:g} s at rates.arva_hz = "
                          f"{cfg.rates.arva_hz}): the next sample could never come in time")
    if mis.strip_resume_s <= cfg.es.signal_timeout_s:
        raise ConfigError(f"mission.strip_resume_s: value {mis.strip_resume_s!r} must be above "
                          f"es.signal_timeout_s = {cfg.es.signal_timeout_s!r} (a lost signal is held "
                          f"first, then the strip search resumes)")
    if mis.dig_release_radius_m < mis.dig_radius_m:
        raise ConfigError(f"mission.dig_release_radius_m: value {mis.dig_release_radius_m!r} must be at "
                          f"least mission.dig_radius_m = {mis.dig_radius_m!r} (hysteresis)")
    if mis.aperture_radius_max_m < mis.aperture_radius_min_m:
        raise ConfigError(f"mission.aperture_radius_max_m: value {mis.aperture_radius_max_m!r} must be at "
                          f"least mission.aperture_radius_min_m = {mis.aperture_radius_min_m!r}")
    if mis.aperture_entry_radius_m < mis.dig_radius_m:
        raise ConfigError(f"mission.aperture_entry_radius_m: value {mis.aperture_entry_radius_m!r} must be "
                          f"at least mission.dig_radius_m = {mis.dig_radius_m!r} (a fit confident enough "
                          "to dig needs no pattern)")


def schema_tables() -> dict[str, type]:
    """The tables of the configuration schema by name (``es`` -> :class:`ES`, ...)."""
    return {name: tp for name, tp in typing.get_type_hints(Config).items() if dataclasses.is_dataclass(tp)}


def schema_range(dotted: str) -> tuple[float, float]:
    """The range the schema allows for ``table.key`` (``es.alpha_max`` -> (0.01, 1000.0))."""
    table, key = dotted.split(".", 1)
    meta = next(f.metadata for f in dataclasses.fields(schema_tables()[table]) if f.name == key)
    return float(meta["lo"]), float(meta["hi"])


def values_hash(obj: Any) -> str:
    """SHA-256 of the canonical JSON of a config (sub)tree: comments and layout do not count."""
    data = dataclasses.asdict(obj) if dataclasses.is_dataclass(obj) else obj
    if isinstance(data, dict):
        data = {k: v for k, v in data.items() if k not in ("source", "sha256")}
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


#: Key of an overlay: the configuration it starts from (a packaged name, or a path relative to
#: the overlay's file); the overlay's own values replace the base's, table by table.
EXTENDS = "extends"
#: Longest chain of overlays (an overlay of an overlay ...), so a cycle is an error, not a hang.
MAX_EXTENDS_DEPTH = 8


def _merged(base: dict, over: dict) -> dict:
    """``over`` laid on ``base``: tables merge key by key, every other value replaces."""
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merged(out[key], value)
        else:
            out[key] = value
    return out


def _resolved_raw(text: str, source: str, chain: tuple[str, ...] = ()) -> dict:
    """The raw tables of a configuration with its ``extends`` chain applied."""
    raw = load_toml(text, source)
    if EXTENDS not in raw:
        return raw
    base_name = raw.pop(EXTENDS)
    if not isinstance(base_name, str) or not base_name:
        raise ConfigError(f"{source}: {EXTENDS} must name a configuration (a packaged name or a "
                          f"path), got {base_name!r}")
    if len(chain) >= MAX_EXTENDS_DEPTH:
        raise ConfigError(f"{source}: {EXTENDS} chain longer than {MAX_EXTENDS_DEPTH} "
                          f"({' -> '.join(chain)})")
    here = Path(source).parent if Path(source).is_file() else Path(".")
    candidate = here / base_name
    base_path = candidate if candidate.is_file() else base_name
    base_text, base_source = read_config_text(base_path)
    if base_source in chain or base_source == source:
        raise ConfigError(f"{source}: {EXTENDS} cycle: {' -> '.join(chain + (source, base_source))}")
    return _merged(_resolved_raw(base_text, base_source, chain + (source,)), raw)


def parse_config(text: str, source: str = "<string>") -> Config:
    """Parse and validate a configuration from TOML text.

    A configuration may be an overlay: ``extends = "paper"`` (a packaged configuration, or a
    path relative to the overlay's file) takes every value from that configuration and the
    overlay's tables replace what they set.  A variant then repeats only what it changes,
    and its design (and config hash) is that of the full file it stands for.

    Parameters
    ----------
    text : str
        The TOML document.
    source : str
        Where it came from, for error messages and to resolve a relative ``extends``.

    Returns
    -------
    Config

    Raises
    ------
    ConfigError
        On a TOML syntax error, an ``extends`` that cannot be read or forms a cycle, or any
        invalid, missing or unknown value.
    """
    raw = _resolved_raw(text, source)
    base = _build(Config, raw, "")
    cfg = dataclasses.replace(base, source=source, sha256=values_hash(base))
    _cross_checks(cfg)
    return cfg


#: The packaged folder of configurations (``configs/`` in a checkout); campaign specs
#: (``campaign-*.toml``) live there too but are not configurations.
PACKAGED = resources.files("arva_es.configs")


def packaged_configs() -> tuple[str, ...]:
    """Names of the configurations shipped with the package (``paper``, ``tuned``, ...)."""
    return tuple(sorted(p.name[:-5] for p in PACKAGED.iterdir()
                        if p.name.endswith(".toml") and not p.name.startswith("campaign-")))


def find_config(path: str | Path | None = None):
    """The file ``--config`` names: a file here, else a packaged configuration.

    A name (``tuned``, ``tuned.toml``) or a relative path whose file is not here but whose
    name is packaged (``configs/tuned.toml`` outside a checkout) gives the packaged file, so
    the commands that name a configuration work the same from a wheel.

    Parameters
    ----------
    path : str or Path, optional
        A file, or a packaged configuration's name; None: the recommended one
        (:data:`DEFAULT_CONFIG_PATH`).

    Returns
    -------
    Path or importlib.resources.abc.Traversable

    Raises
    ------
    ConfigError
        Neither a file nor a packaged name; the message lists the packaged names.
    """
    if path is None:
        return DEFAULT_CONFIG_PATH
    p = Path(path)
    if p.is_file() or (p.exists() and not p.is_dir()):     # a file, or a device (read refused below)
        return p
    name = p.name[:-5] if p.name.endswith(".toml") else p.name
    if not p.is_absolute() and name in packaged_configs() and (p.parent == Path(".") or not p.exists()):
        return PACKAGED / f"{name}.toml"
    what = "is a folder" if p.is_dir() else "no such file"
    raise ConfigError(f"{path}: cannot read configuration: {what}, nor a packaged one (packaged: "
                      f"{', '.join(packaged_configs())}; e.g. --config tuned)")


def read_config_text(path: str | Path | None = None) -> tuple[str, str]:
    """The text of a configuration file and where it came from (see :func:`find_config`).

    Raises
    ------
    ConfigError
        If the file cannot be found or read, is larger than :data:`MAX_CONFIG_BYTES` or is
        not UTF-8 text.
    """
    p = find_config(path)
    text = read_small_text(p, "configuration", ConfigError, MAX_CONFIG_BYTES)
    return text, str(p)


def load_config(path: str | Path | None = None) -> Config:
    """Load and validate a configuration file (default: ``configs/default.toml``).

    Parameters
    ----------
    path : str or Path, optional
        The TOML file, or the name of a packaged configuration (:func:`find_config`).

    Returns
    -------
    Config

    Raises
    ------
    ConfigError
        If the file cannot be found or read, is larger than :data:`MAX_CONFIG_BYTES`, is
        not UTF-8 text, or any value is invalid.
    """
    text, source = read_config_text(path)
    return parse_config(text, source=source)


def reference_markdown() -> str:
    """The configuration reference (section, key, range, meaning) as a markdown table.

    docs/configuration.md embeds this table; a test keeps the two in step.
    """
    rows = ["| key | allowed | meaning |", "|---|---|---|"]

    def walk(cls, prefix):
        for f in dataclasses.fields(cls):
            if f.metadata.get("internal"):
                continue
            tp = eval(f.type, globals()) if isinstance(f.type, str) else f.type
            key = f"{prefix}{f.name}"
            if dataclasses.is_dataclass(tp) and prefix:
                rows.append(f"| `{key}` | table `{{ q = [...], r = ... }}` | {f.metadata.get('doc', '')} |")
                continue
            if dataclasses.is_dataclass(tp):
                walk(tp, f"{f.name}.")
                continue
            spec = f.metadata
            allowed = _describe(spec) if spec.get("lo") is not None else ""
            if spec.get("length"):
                allowed = f"{spec['length']} x {allowed}"
            rows.append(f"| `{key}` | {allowed} | {spec.get('doc', '')} |")

    walk(Config, "")
    return "\n".join(rows)
