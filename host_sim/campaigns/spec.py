"""Campaign specification: the distributions a Monte Carlo campaign draws its runs from.

A spec is a TOML file (``configs/campaign-default.toml`` documents every key and its
physical argument).  It is validated like the configuration: every error names the key,
the value and what is allowed, and is a :class:`CampaignSpecError` (a
:class:`~arva_es.design.config.ConfigError`, so the CLI exits 2).

A quantity is either a number (constant) or a one-key table: ``{ uniform = [lo, hi] }``,
``{ normal = [mean, std] }`` or ``{ choice = [a, b, ...] }``.  :func:`sample_run` turns
``(spec, run id)`` into one :class:`RunScenario`, always drawing the same numbers in the
same order from ``numpy.random.default_rng([spec.seed, run_id])``, so a run is defined by
the spec, the configuration and its id alone.
"""

from __future__ import annotations

import math

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from arva_es.design.toml_schema import Table, check_number, load_toml
from arva_es.errors import ConfigError
from arva_es.files import read_small_text

from arva_es.host_sim.plant.faults import (KINDS, OUTLIER_VARIANTS, RECOVERY_DELAY_S, STAYING, Fault,
                                           FaultScenario)
from arva_es.host_sim.judging.outcome import FIND_DEADLINE_S

#: The campaign spec shipped with the toolkit.
DEFAULT_SPEC_PATH = resources.files("arva_es.configs") / "campaign-default.toml"
#: Most runs a campaign flies (``campaign.runs`` and ``--runs``): a million runs at a quarter
#: of a core-second each is days on a workstation, and every record is kept for the report.
MAX_RUNS = 1_000_000
#: Largest campaign spec file read, bytes (the default's is about 5 KiB).
MAX_SPEC_BYTES = 256 * 1024
#: Shallowest victim, m below the search plane: the drone flies in that plane, and the
#: dipole field is singular at the transmitter (a depth <= 0 puts the victim in the air).
MIN_DEPTH_M = 0.5


class CampaignSpecError(ConfigError):
    """A campaign spec value is missing, of the wrong type, out of range or unknown."""


@dataclass(frozen=True)
class Dist:
    """One scalar distribution: ``kind`` is const, uniform, normal or choice."""

    kind: str
    args: tuple[float, ...]

    def draw(self, rng: np.random.Generator) -> float:
        """One value; every kind consumes exactly one uniform draw (stable streams)."""
        u = float(rng.random())
        if self.kind == "const":
            return self.args[0]
        if self.kind == "uniform":
            return self.args[0] + (self.args[1] - self.args[0]) * u
        if self.kind == "normal":
            from statistics import NormalDist
            return NormalDist(self.args[0], self.args[1]).inv_cdf(min(max(u, 1e-16), 1 - 1e-16))
        return self.args[min(int(u * len(self.args)), len(self.args) - 1)]

    @property
    def bounds(self) -> tuple[float, float]:
        """Smallest and largest value (normal: mean -/+ 8 sigma, past the 1e-16 clip)."""
        if self.kind == "normal":
            return self.args[0] - 8.5 * self.args[1], self.args[0] + 8.5 * self.args[1]
        return min(self.args), max(self.args)

    def as_toml(self):
        return self.args[0] if self.kind == "const" else {self.kind: list(self.args)}


@dataclass(frozen=True)
class FaultSpec:
    """One entry of the fault catalogue: a fault of ``kind`` happens in a run with ``probability``."""

    kind: str
    probability: float
    onset_s: Dist
    duration_s: Dist
    magnitude: Dist
    bearing_rad: Dist
    variant: str


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign spec (see the module docstring and configs/campaign-default.toml)."""

    runs: int
    seed: int
    duration_s: float
    victim_distance_m: Dist
    victim_bearing_rad: Dist
    victim_depth_m: Dist
    transmitter_azimuth_rad: Dist
    transmitter_sin_elevation: Dist
    start_offset_ned_m: tuple[Dist, Dist, Dist]
    start_velocity_ned_mps: tuple[Dist, Dist, Dist]
    wind_speed_mps: Dist
    wind_direction_rad: Dist
    wind_vertical_mps: Dist
    estimator_sigma: tuple[float, float, float, float]
    estimator_scale: Dist
    emi_scale: Dist
    faults: tuple[FaultSpec, ...] = ()
    localisation: bool = True
    find_deadline_s: float = FIND_DEADLINE_S
    source: str = field(default="", compare=False)
    text: str = field(default="", compare=False)


@dataclass(frozen=True)
class RunScenario:
    """Everything that differs between the runs of a campaign (JSON-ready via :meth:`to_json`)."""

    run: int
    sim_seed: int
    victim_ned_m: tuple[float, float, float]
    victim_plane_m: tuple[float, float, float]
    transmitter_rpy_rad: tuple[float, float, float]
    noise_sigma: tuple[float, ...]
    faults: FaultScenario

    def to_json(self) -> dict:
        fs = self.faults
        return {"run": self.run, "sim_seed": self.sim_seed, "victim_ned_m": list(self.victim_ned_m),
                "victim_plane_m": list(self.victim_plane_m),
                "transmitter_rpy_rad": list(self.transmitter_rpy_rad), "noise_sigma": list(self.noise_sigma),
                "start_offset_ned_m": list(fs.start_offset_ned_m),
                "start_velocity_ned_mps": list(fs.start_velocity_ned_mps),
                "wind_ned_mps": list(fs.wind_ned_mps), "emi_scale": fs.emi_scale, "noise_scale": fs.noise_scale,
                "faults": [{"kind": f.kind, "onset_s": f.onset_s, "duration_s": f.duration_s,
                            "magnitude": f.magnitude, "vector": list(f.vector), "variant": f.variant}
                           for f in fs.faults]}

    @classmethod
    def from_json(cls, d: dict) -> "RunScenario":
        fs = FaultScenario(faults=tuple(Fault(f["kind"], f["onset_s"], f["duration_s"], f["magnitude"],
                                              tuple(f["vector"]), f["variant"]) for f in d["faults"]),
                           start_offset_ned_m=tuple(d["start_offset_ned_m"]),
                           start_velocity_ned_mps=tuple(d["start_velocity_ned_mps"]),
                           emi_scale=d["emi_scale"], noise_scale=d["noise_scale"],
                           wind_ned_mps=tuple(d["wind_ned_mps"]))
        return cls(run=d["run"], sim_seed=d["sim_seed"], victim_ned_m=tuple(d["victim_ned_m"]),
                   victim_plane_m=tuple(d["victim_plane_m"]), transmitter_rpy_rad=tuple(d["transmitter_rpy_rad"]),
                   noise_sigma=tuple(d["noise_sigma"]), faults=fs)


# ---------------------------------------------------------------------------------- parsing

def _dist(raw, path: str, lo: float | None = None, hi: float | None = None) -> Dist:
    """Parse one quantity and check that every value it can take lies in [lo, hi]."""
    def number(v, where):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise CampaignSpecError(f"{where}: expected a finite number, got {v!r}")
        return float(v)

    if isinstance(raw, dict):
        if len(raw) != 1 or next(iter(raw)) not in ("uniform", "normal", "choice"):
            raise CampaignSpecError(f"{path}: expected a number or one of {{ uniform = [lo, hi] }}, "
                                    f"{{ normal = [mean, std] }}, {{ choice = [...] }}; got {raw!r}")
        kind, args = next(iter(raw.items()))
        if not isinstance(args, list) or not args:
            raise CampaignSpecError(f"{path}.{kind}: expected a list of numbers, got {args!r}")
        vals = tuple(number(v, f"{path}.{kind}[{i}]") for i, v in enumerate(args))
        if kind in ("uniform", "normal") and len(vals) != 2:
            raise CampaignSpecError(f"{path}.{kind}: expected 2 numbers, got {len(vals)} ({list(vals)!r})")
        if kind == "uniform" and vals[0] > vals[1]:
            raise CampaignSpecError(f"{path}.uniform: lower bound {vals[0]!r} is above upper bound {vals[1]!r}")
        if kind == "normal" and vals[1] < 0:
            raise CampaignSpecError(f"{path}.normal: standard deviation {vals[1]!r} is negative")
        d = Dist(kind, vals)
    else:
        d = Dist("const", (number(raw, path),))
    b_lo, b_hi = d.bounds
    if (lo is not None and b_lo < lo) or (hi is not None and b_hi > hi):
        raise CampaignSpecError(f"{path}: values from {b_lo:g} to {b_hi:g} are out of range; "
                                f"allowed [{lo if lo is not None else '-inf'}, {hi if hi is not None else 'inf'}]")
    return d


class _Table(Table):
    """A spec table: :class:`~arva_es.design.toml_schema.Table` with the spec's quantities."""

    def __init__(self, raw, path: str):
        super().__init__(raw, path, CampaignSpecError)

    def dist(self, key, lo=None, hi=None, default=None):
        raw = self.get(key, default, required=default is None)
        return _dist(raw, self.key_path(key), lo, hi)

    def vec3(self, key, lo, hi):
        raw = self.get(key)
        if not isinstance(raw, list) or len(raw) != 3:
            raise CampaignSpecError(f"{self.key_path(key)}: expected 3 quantities, got {raw!r}")
        return tuple(_dist(v, f"{self.key_path(key)}[{i}]", lo, hi) for i, v in enumerate(raw))


def _int(raw, path, lo, hi) -> int:
    return check_number(path, raw, lo, hi, want_int=True, error=CampaignSpecError)


def parse_spec(text: str, source: str = "<string>") -> CampaignSpec:
    """Parse and validate a campaign spec from TOML text.

    Raises
    ------
    CampaignSpecError
        On a TOML syntax error or any invalid, missing or unknown value, naming the key.
    """
    raw = load_toml(text, source, CampaignSpecError)
    top = _Table(raw, "")
    c = _Table(top.get("campaign"), "campaign")
    runs = _int(c.get("runs"), "campaign.runs", 1, MAX_RUNS)
    seed = _int(c.get("seed"), "campaign.seed", 0, 2**63 - 1)
    dur = _dist(c.get("duration_s"), "campaign.duration_s", 1.0, 3600.0)
    if dur.kind != "const":
        raise CampaignSpecError("campaign.duration_s: expected a number (every run flies as long)")
    localisation = c.get("localisation", True, required=False)
    if not isinstance(localisation, bool):
        raise CampaignSpecError(f"campaign.localisation: expected true or false, got {localisation!r}")
    deadline = _dist(c.get("find_deadline_s", FIND_DEADLINE_S, required=False), "campaign.find_deadline_s",
                     1.0, 3600.0)
    if deadline.kind != "const":
        raise CampaignSpecError("campaign.find_deadline_s: expected a number (every run has the same deadline)")
    c.finish()
    v = _Table(top.get("victim"), "victim")
    victim = (v.dist("distance_m", 0.5, 500.0), v.dist("bearing_rad", -10.0, 10.0), v.dist("depth_m", None, 100.0))
    v.finish()
    if victim[2].bounds[0] < MIN_DEPTH_M:
        raise CampaignSpecError(f"victim.depth_m: values from {victim[2].bounds[0]:g} m put the victim less than "
                                f"{MIN_DEPTH_M:g} m below the search plane (or above it); allowed "
                                f"[{MIN_DEPTH_M:g}, 100] m")
    t = _Table(top.get("transmitter"), "transmitter")
    tx = (t.dist("azimuth_rad", -2 * math.pi, 2 * math.pi), t.dist("sin_elevation", -1.0, 1.0))
    t.finish()
    s = _Table(top.get("start"), "start")
    start = (s.vec3("offset_ned_m", -100.0, 100.0), s.vec3("velocity_ned_mps", -20.0, 20.0))
    s.finish()
    w = _Table(top.get("wind"), "wind")
    wind = (w.dist("speed_mps", 0.0, 30.0), w.dist("direction_rad", -10.0, 10.0), w.dist("vertical_mps", -5.0, 5.0))
    w.finish()
    e = _Table(top.get("estimator"), "estimator")
    sigma = e.get("sigma")
    if not isinstance(sigma, list) or len(sigma) != 4:
        raise CampaignSpecError(f"estimator.sigma: expected 4 numbers (position m, velocity m/s, angle rad, "
                                f"rate rad/s), got {sigma!r}")
    sigma = tuple(_dist(x, f"estimator.sigma[{i}]", 0.0, 10.0).args[0] for i, x in enumerate(sigma))
    est_scale = e.dist("scale", 0.0, 100.0)
    e.finish()
    a = _Table(top.get("arva"), "arva")
    emi = a.dist("emi_scale", 0.0, 1000.0)
    a.finish()
    faults = []
    raw_faults = top.get("faults", [], required=False)
    if not isinstance(raw_faults, list):
        raise CampaignSpecError(f"faults: expected an array of tables ([[faults]]), got {raw_faults!r}")
    full = (-math.pi, math.pi)
    for i, rf in enumerate(raw_faults):
        f = _Table(rf, f"faults[{i}]")
        kind = f.get("kind")
        if kind not in KINDS:
            raise CampaignSpecError(f"faults[{i}].kind: {kind!r} is not a fault kind; allowed {', '.join(KINDS)}")
        p = _dist(f.get("probability"), f"faults[{i}].probability", 0.0, 1.0)
        if p.kind != "const":
            raise CampaignSpecError(f"faults[{i}].probability: expected a number in [0, 1]")
        onset = f.dist("onset_s", 0.0, dur.args[0])
        if kind in STAYING:                  # the offset stays: no duration
            duration = f.dist("duration_s", 0.0, 3600.0, default=0.0)
        else:
            duration = f.dist("duration_s", 1e-3, 3600.0)
        magnitude = f.dist("magnitude", -1e3, 1e3, default=0.0)
        bearing = f.dist("bearing_rad", -10.0, 10.0, default={"uniform": list(full)})
        variant = f.get("variant", "scale", required=False)
        if variant not in OUTLIER_VARIANTS:
            raise CampaignSpecError(f"faults[{i}].variant: {variant!r} not in {', '.join(OUTLIER_VARIANTS)}")
        if kind == "arva_outlier" and variant == "scale" and magnitude.bounds[0] <= 0:
            raise CampaignSpecError(f"faults[{i}].magnitude: an arva_outlier scale must be > 0")
        f.finish()
        last_end = onset.bounds[1] + (duration.bounds[1] if kind not in STAYING else 0.0) + RECOVERY_DELAY_S
        if last_end >= dur.args[0]:
            raise CampaignSpecError(f"faults[{i}]: onset_s + duration_s + {RECOVERY_DELAY_S:g} s recovery "
                                    f"can reach {last_end:g} s, past campaign.duration_s = {dur.args[0]:g} s; "
                                    "the run could not judge the recovery")
        faults.append(FaultSpec(kind, p.args[0], onset, duration, magnitude, bearing, variant))
    top.finish()
    return CampaignSpec(runs=runs, seed=seed, duration_s=dur.args[0], victim_distance_m=victim[0],
                        victim_bearing_rad=victim[1], victim_depth_m=victim[2], transmitter_azimuth_rad=tx[0],
                        transmitter_sin_elevation=tx[1], start_offset_ned_m=start[0],
                        start_velocity_ned_mps=start[1], wind_speed_mps=wind[0], wind_direction_rad=wind[1],
                        wind_vertical_mps=wind[2], estimator_sigma=sigma, estimator_scale=est_scale,
                        emi_scale=emi, faults=tuple(faults), localisation=localisation,
                        find_deadline_s=deadline.args[0], source=source,
                        text=text)


def read_spec_text(path: str | Path | None = None) -> tuple[str, str]:
    """The text of a campaign spec file (default: the packaged ``campaign-default.toml``)
    and where it came from.

    Raises
    ------
    CampaignSpecError
        If the file cannot be read, holds more than :data:`MAX_SPEC_BYTES` or is not UTF-8.
    """
    p = Path(path) if path is not None else DEFAULT_SPEC_PATH
    return read_small_text(p, "campaign spec", CampaignSpecError, MAX_SPEC_BYTES), str(p)


def load_spec(path: str | Path | None = None) -> CampaignSpec:
    """Load and validate a campaign spec (default: ``configs/campaign-default.toml``)."""
    text, source = read_spec_text(path)
    return parse_spec(text, source=source)


# --------------------------------------------------------------------------------- sampling

def sample_run(spec: CampaignSpec, design, run: int) -> RunScenario:
    """The scenario of run ``run``: the same numbers, in the same order, on every machine.

    The victim is placed on the search plane at ``distance`` and ``bearing`` from the start
    point (plane coordinates) and ``depth`` below the plane (along its normal, into the
    slope); the transmitter axis has ``azimuth`` and ``asin(sin_elevation)`` elevation.
    """
    rng = np.random.default_rng([spec.seed, run])
    geo = design.geometry
    dist, bearing, depth = (d.draw(rng) for d in (spec.victim_distance_m, spec.victim_bearing_rad,
                                                  spec.victim_depth_m))
    start = np.asarray(geo.start_plane, dtype=float)
    victim_plane = np.array([start[0] + dist * math.cos(bearing), start[1] + dist * math.sin(bearing), depth])
    victim_ned = geo.plane_rotation @ victim_plane + geo.plane_origin
    az, sin_el = spec.transmitter_azimuth_rad.draw(rng), spec.transmitter_sin_elevation.draw(rng)
    rpy = (0.0, math.asin(sin_el), az)
    offset = tuple(d.draw(rng) for d in spec.start_offset_ned_m)
    velocity = tuple(d.draw(rng) for d in spec.start_velocity_ned_mps)
    ws, wd, wv = spec.wind_speed_mps.draw(rng), spec.wind_direction_rad.draw(rng), spec.wind_vertical_mps.draw(rng)
    wind = (ws * math.cos(wd), ws * math.sin(wd), wv)
    noise_scale = spec.estimator_scale.draw(rng)
    emi = spec.emi_scale.draw(rng)
    faults = []
    for fs in spec.faults:
        happens = float(rng.random()) < fs.probability
        onset, duration, magnitude, bearing_f = (d.draw(rng) for d in (fs.onset_s, fs.duration_s, fs.magnitude,
                                                                        fs.bearing_rad))
        if happens:
            faults.append(Fault(fs.kind, onset, duration, magnitude,
                                (math.cos(bearing_f), math.sin(bearing_f), 0.0), fs.variant))
    faults.sort(key=lambda f: (f.onset_s, f.kind))
    sim_seed = int(np.random.SeedSequence([spec.seed, run, 1]).generate_state(1, np.uint32)[0])
    return RunScenario(run=run, sim_seed=sim_seed, victim_ned_m=tuple(float(x) for x in victim_ned),
                       victim_plane_m=tuple(float(x) for x in victim_plane), transmitter_rpy_rad=rpy,
                       noise_sigma=tuple(float(x) for x in spec.estimator_sigma),
                       faults=FaultScenario(faults=tuple(faults), start_offset_ned_m=offset,
                                            start_velocity_ned_mps=velocity, emi_scale=emi,
                                            noise_scale=noise_scale, wind_ned_mps=wind))
