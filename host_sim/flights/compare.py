"""Back-to-back comparison of the controller implementations (MIL, SIL, PIL), bit for bit.

The first implementation drives the closed loop; every other one receives the identical
input record at every tick, and every output word and every state word of each is compared
with the driver's as a uint32.  Zero mismatched words over the paper scenario is the
product requirement: the numpy reference, the host build and the Cortex-M4F build are one
controller.  :func:`compare_sequences` is the core and also runs over a recorded or
synthetic input sequence (:func:`synthetic_inputs`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from arva_es.design.design import INPUT_LIMITS
from arva_es.errors import InputError, ToolMissing

from arva_es.host_sim.controllers.protocol import INPUT_DTYPE, OUTPUT_DTYPE, STATE_DTYPE, word_names

#: The names of every compared word: outputs first, then the state.
WORD_NAMES = tuple([f"output.{n}" for n in word_names(OUTPUT_DTYPE)]
                   + [f"state.{n}" for n in word_names(STATE_DTYPE)])
_INT_WORDS = frozenset(
    i for i, name in enumerate(WORD_NAMES)
    if (OUTPUT_DTYPE if name.startswith("output.") else STATE_DTYPE)
    .fields[name.split(".", 1)[1].split("[")[0]][0].base.kind in "iu")

MODES = ("mil", "sil", "pil")


@dataclass(frozen=True)
class Mismatch:
    """The first differing word of one pair: where, and both values."""

    tick: int
    word: str
    a_bits: int
    b_bits: int

    def value(self, bits: int) -> float | int:
        """The word as its C type (float, int32 or uint32)."""
        idx = WORD_NAMES.index(self.word)
        if idx in _INT_WORDS:
            if self.word.endswith("status"):
                return bits
            return int(np.uint32(bits).view(np.int32))
        return float(np.uint32(bits).view(np.float32))

    def as_dict(self) -> dict:
        return {"tick": self.tick, "word": self.word,
                "a_hex": f"0x{self.a_bits:08x}", "b_hex": f"0x{self.b_bits:08x}",
                "a_value": _json_number(self.value(self.a_bits)),
                "b_value": _json_number(self.value(self.b_bits))}


def _json_number(v):
    return v if not (isinstance(v, float) and not math.isfinite(v)) else repr(v)


@dataclass
class PairResult:
    """Comparison of implementation ``b`` against the driver ``a``."""

    a: str
    b: str
    compared_words: int = 0
    mismatched_words: int = 0
    mismatched_ticks: int = 0
    first: Mismatch | None = None

    @property
    def ok(self) -> bool:
        return self.mismatched_words == 0 and self.compared_words > 0

    def as_dict(self) -> dict:
        return {"a": self.a, "b": self.b, "compared_words": self.compared_words,
                "mismatched_words": self.mismatched_words,
                "mismatched_ticks": self.mismatched_ticks,
                "first_mismatch": None if self.first is None else self.first.as_dict()}


@dataclass
class CompareResult:
    """All pairs of one run."""

    ticks: int
    pairs: list[PairResult] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(p.ok for p in self.pairs)

    @property
    def mismatched_words(self) -> int:
        return sum(p.mismatched_words for p in self.pairs)

    def as_dict(self) -> dict:
        return {"ticks": self.ticks, "ok": self.ok, "mismatched_words": self.mismatched_words,
                "pairs": [p.as_dict() for p in self.pairs]}


def _words(out: np.ndarray, state: np.ndarray) -> np.ndarray:
    """Output and state of one tick as one uint32 vector."""
    return np.concatenate([np.asarray(out, OUTPUT_DTYPE).reshape(1).view(np.uint32),
                           np.asarray(state, STATE_DTYPE).reshape(1).view(np.uint32)])


class _Comparator:
    """Ticks the followers with the driver's input and accumulates the word differences."""

    def __init__(self, driver, followers):
        self.driver = driver
        self.followers = list(followers)
        self.pairs = [PairResult(driver.name, f.name) for f in self.followers]
        self.ticks = 0

    @classmethod
    def of(cls, controllers) -> "_Comparator":
        """The comparator of two or more controllers (the first drives), followers reset."""
        controllers = list(controllers)
        if len(controllers) < 2:
            raise ValueError("compare needs at least two implementations")
        comp = cls(controllers[0], controllers[1:])
        for f in comp.followers:
            f.reset()
        return comp

    def step(self, k: int, inp: np.ndarray, driver_out: np.ndarray) -> None:
        ref_out = np.asarray(driver_out, OUTPUT_DTYPE).tobytes()
        ref_state = self.driver.state().tobytes()
        for f, pair in zip(self.followers, self.pairs):
            out = f.tick(inp)
            state = f.state()
            pair.compared_words += len(WORD_NAMES)
            if out.tobytes() == ref_out and state.tobytes() == ref_state:
                continue
            a = np.frombuffer(ref_out + ref_state, np.uint32)
            b = _words(out, state)
            diff = np.flatnonzero(a != b)
            pair.mismatched_words += int(diff.size)
            pair.mismatched_ticks += 1
            if pair.first is None:
                i = int(diff[0])
                pair.first = Mismatch(k, WORD_NAMES[i], int(a[i]), int(b[i]))
        self.ticks = k + 1


def compare_sequences(inputs: np.ndarray, controllers) -> CompareResult:
    """Run every controller over one input sequence and compare all words at every tick.

    Parameters
    ----------
    inputs : ndarray of INPUT_DTYPE, shape (n,)
        The recorded or synthetic inputs, one per 250 Hz tick.
    controllers : sequence of Controller
        Two or more; the first is the reference each other one is compared with.  All are
        reset first.

    Returns
    -------
    CompareResult
    """
    comp = _Comparator.of(controllers)
    inputs = np.asarray(inputs, INPUT_DTYPE).reshape(-1)
    driver = comp.driver
    driver.reset()
    for k in range(inputs.shape[0]):
        inp = inputs[k:k + 1].reshape(())
        comp.step(k, inp, driver.tick(inp))
    return CompareResult(comp.ticks, comp.pairs)


#: Ticks between two calls of a ``progress`` callback.
PROGRESS_EVERY = 250


def compare_closed_loop(design, controllers, duration_s: float, seed: int = 1,
                        start_ned=None, progress=None, faults=None) -> CompareResult:
    """The first controller flies the mission in closed loop (the localisation's host build in
    the loop, as in ``arva-es sim``); the others follow its input sequence.

    Parameters
    ----------
    design : design.Design
    controllers : sequence of Controller
        Two or more, the first drives ``host_sim.closed_loop.simulate``.
    duration_s : float
        Simulated time, s.
    seed : int
        Seed of the simulator's noise.
    start_ned : 3 floats, optional
        Start position (default ``scenario.start_ned_m``).
    progress : callable, optional
        ``progress(n)``: n more ticks compared (every :data:`PROGRESS_EVERY` ticks).
    faults : FaultScenario, optional
        Faults and off-nominal conditions of the flight (host_sim/plant/faults.py).

    Returns
    -------
    CompareResult
    """
    from arva_es.host_sim.loops.closed_loop import simulate
    from arva_es.host_sim.loops.locate_run import LocateFeed

    comp = _Comparator.of(controllers)

    def step_and_tell(k, inp, out):
        comp.step(k, inp, out)
        if (k + 1) % PROGRESS_EVERY == 0:
            progress(PROGRESS_EVERY)

    simulate(design, comp.driver, duration_s, seed=seed, on_tick=comp.step if progress is None else step_and_tell,
             locate=LocateFeed(design), start_ned=start_ned, faults=faults)
    return CompareResult(comp.ticks, comp.pairs)


# --------------------------------------------------------------------------- synthetic inputs

def synthetic_inputs(design, n_ticks: int, seed: int = 0) -> np.ndarray:
    """A deterministic input sequence that exercises every path of the controller.

    Not a flight: the position and velocity follow the reference of a float32 reference run
    (``pos = previous ref + small noise``, ``vel = the reference's last finite-difference
    velocity + small noise``: the loops feed the velocity error back), attitude and rates
    small noise, so the
    loops mostly run unsaturated and the internal models move; the ES steps' reference
    jumps saturate briefly), and scheduled events cover the first ticks without a valid
    position, 1 Hz ARVA samples (NaN, Inf, zero, negative, too small, too large and the
    exact window edges among them), a signal loss long enough for HOLD followed by recovery
    to SEEK, position offsets and rates that saturate every loop, yaw beyond +-pi (wrap),
    invalid inputs (NaN, Inf, beyond the plausibility limits) in every group, frozen estimator
    output (blind ticks, one freeze beyond the horizon where the sequence is long enough), and dig
    estimates that enter, follow and leave DIG (NaN, Inf, negative, far, unconfident,
    withdrawn) from SEEK and from HOLD, and the mission frame's events (signalled resets, one
    with a NaN delta; an unsignalled step; an absurd jump; a frozen estimator output).  The
    sequence is computed once; every implementation then receives the same records.

    Parameters
    ----------
    design : design.Design
    n_ticks : int
        Length; events are placed at fractions of it, so 6000 ticks (24 s) or more are
        needed to reach HOLD with the paper's 5 s timeout.
    seed : int
        Seed of the noise.

    Returns
    -------
    ndarray of INPUT_DTYPE, shape (n_ticks,)
    """
    from arva_es.host_sim.controllers.mil import MILController

    n = int(n_ticks)
    if n < 2:
        raise ValueError(f"n_ticks must be at least 2, got {n_ticks}")
    rng = np.random.default_rng(seed)
    fs = design.rates.llc_hz
    t = np.arange(n) / fs
    seq = np.zeros(n, INPUT_DTYPE)
    dpos = rng.normal(0.0, 0.01, (n, 3))
    dvel = rng.normal(0.0, 0.02, (n, 3))
    ang = rng.normal(0.0, 0.01, (n, 3))
    sweep = (t >= 0.30 * t[-1]) & (t < 0.35 * t[-1])         # yaw crosses +-pi both ways
    ang[sweep, 2] = 4.0 * np.sin(np.linspace(0.0, 4.0 * np.pi, np.count_nonzero(sweep)))
    rates = rng.normal(0.0, 0.02, (n, 3))
    field_ = 10.0 ** rng.uniform(-6.5, -3.0, n)              # log-uniform, inside the window
    new = np.zeros(n, np.int32)
    period = design.rates.ticks_per_arva
    new[::period] = 1
    new[period // 2::period * 7] = -3                        # any nonzero value flags a sample
    sat = (t >= 0.20 * t[-1]) & (t < 0.25 * t[-1])           # every loop saturated for a while
    ramp = np.clip(np.minimum(t - 0.20 * t[-1], 0.25 * t[-1] - t) / (0.01 * t[-1]), 0.0, 1.0)
    offset = np.where(sat, ramp, 0.0)[:, None] * np.array([10.0, -10.0, 8.0])
    dpos += offset                                            # ramped in and out, the velocity
    dvel[1:] += np.diff(offset, axis=0) * fs                  # agreeing: not a frame step
    rates[sat] += 20.0 * np.sign(np.sin(5.0 * t[sat]))[:, None]
    new[(t > 0.45 * t[-1]) & (t < 0.85 * t[-1])] = 0         # signal loss: HOLD, then SEEK
    seq["euler_rad"] = ang
    seq["rates_body_rps"] = rates
    seq["field_strength"] = field_
    seq["arva_new"] = new

    overrides: dict[int, list] = {}

    def at(k, name, i, v):
        overrides.setdefault(int(k), []).append((name, i, v))

    at(0, "pos_ned_m", 1, np.nan)                            # no valid position yet: no start
    at(1, "pos_ned_m", 2, np.inf)
    flagged = np.flatnonzero(new != 0)
    bad = [np.nan, np.inf, -np.inf, 0.0, -1e-5, 2.0 * design.arva.max_field,
           0.5 * design.arva.min_field, 1e-44]
    for j, v in enumerate(bad):                              # (tick 0 has no position yet)
        seq["field_strength"][flagged[min(1 + 3 * j, flagged.size - 1)]] = v
    for j, v in enumerate((design.arva.min_field, design.arva.max_field)):
        seq["field_strength"][flagged[min(5 + 6 * j, flagged.size - 1)]] = v
    events = [("pos_ned_m", 0, np.nan), ("vel_ned_mps", 1, np.inf), ("euler_rad", 0, -np.inf),
              ("rates_body_rps", 2, np.nan), ("pos_ned_m", 2, 1.5 * INPUT_LIMITS["position"]),
              ("vel_ned_mps", 0, -1.5 * INPUT_LIMITS["velocity"]),
              ("euler_rad", 2, 1.01 * INPUT_LIMITS["angle"]),
              ("rates_body_rps", 1, 1.5 * INPUT_LIMITS["rate"])]
    for j, (name, i, v) in enumerate(events):
        k = int((0.05 + 0.1 * j) * n) + 3
        at(k, name, i, v)
        at(k + 1, name, i, v)

    # the mission frame: signalled resets (one with a NaN delta, not taken: the step detector
    # sees the jump), an unsignalled step, an absurd jump, a frozen estimator output
    jumps = {int(0.27 * n): (2.0, -1.0, 0.0), int(0.28 * n): (0.0, 0.0, 1.5),
             int(0.29 * n): (-1.0, 3.0, 0.0), int(0.31 * n): (1.2, 0.4, -0.3),
             int(0.32 * n): (9e4, 9e4, 0.0)}
    resets = {int(0.27 * n): ("xy", (2.0, -1.0)), int(0.28 * n): ("z", 1.5),
              int(0.29 * n): ("xy", (np.nan, 3.0))}
    counters = {"xy": 7, "z": 255}

    # frozen estimator output (the 12 navigation words of the tick before, repeated): 6 ticks,
    # 0.1 s, and one longer than the blind-tick horizon where the sequence is long enough
    frozen = np.zeros(n, bool)
    frozen[int(0.33 * n):int(0.33 * n) + 6] = True
    frozen[int(0.12 * n):int(0.12 * n) + 25] = True
    k0, long_freeze = int(0.60 * n), design.rates.blind_ticks + 30
    if k0 + long_freeze < int(0.85 * n):
        frozen[k0:k0 + long_freeze] = True

    dig = _dig_offers(t / t[-1])
    anchors: dict[int, tuple] = {}
    follow = MILController(design)
    ref_hist = np.tile(np.asarray(design.config.scenario.start_ned_m, dtype=float), (n + 1, 1))
    shift_hist = np.zeros((n + 1, 3))
    for k in range(n):
        ref = ref_hist[k]
        seq["pos_ned_m"][k] = ref + dpos[k]
        seq["vel_ned_mps"][k] = (dvel[k] + ((ref - ref_hist[k - 1]) - (shift_hist[k] - shift_hist[k - 1])) * fs
                                 if k > 0 else dvel[k])
        if k in jumps:
            seq["pos_ned_m"][k] += np.asarray(jumps[k])
        if k in resets:
            axis, delta = resets[k]
            counters[axis] = (counters[axis] + 1) % 256          # PX4's counters are 8 bits wide
            seq["delta_xy_m" if axis == "xy" else "delta_z_m"][k] = delta
        seq["xy_reset_counter"][k] = counters["xy"]
        seq["z_reset_counter"][k] = counters["z"]
        if frozen[k]:
            for name in ("pos_ned_m", "vel_ned_mps", "euler_rad", "rates_body_rps"):
                seq[name][k] = seq[name][k - 1]
        for name, i, v in overrides.get(k, ()):
            seq[name][k, i] = v
        if dig[k] is not None:                               # a dig estimate near the reference
            group, valid, offset, radius = dig[k]
            if group not in anchors:
                anchors[group] = follow.ned_to_plane(tuple(np.float32(v) for v in ref))
            xy = anchors[group]
            seq["dig_valid"][k] = valid
            seq["dig_plane_m"][k] = (float(xy[0]) + offset[0], float(xy[1]) + offset[1])
            seq["dig_radius_m"][k] = radius
        out = follow.tick(seq[k:k + 1].reshape(()))
        ref_hist[k + 1] = out["ref_ned_m"] if out["ref_ned_m"].any() else ref
        shift_hist[k + 1] = out["nav_shift_ned_m"]
    return seq


def _dig_offers(frac: np.ndarray) -> list:
    """Per tick ``None`` or (group, dig_valid, offset on the plane from the reference at the
    group's first tick, radius): DIG entered from SEEK, held through a less confident
    estimate, refined, left on NaN, on a jump, on withdrawal; refused NaN; then, during the
    signal loss, entered from HOLD and left on a far point and on a large radius, with Inf
    and negative radii refused."""
    nan, inf = float("nan"), float("inf")
    windows = [(0.36, 0.39, (0, 1, (3.0, -2.0), 0.3)), (0.39, 0.40, (0, 1, (2.5, -2.0), 0.8)),
               (0.40, 0.41, (0, 1, (2.8, -1.8), 0.2)), (0.41, 0.42, (0, 1, (2.8, -1.8), nan)),
               (0.42, 0.43, (0, 1, (2.0, 1.0), 0.2)), (0.43, 0.435, (0, 1, (4.5, 1.0), 0.1)),
               (0.435, 0.44, (0, 1, (2.0, 1.0), 0.2)), (0.44, 0.445, (0, 0, (2.0, 1.0), 0.2)),
               (0.445, 0.45, (0, 1, (nan, 1.0), 0.1)),
               (0.60, 0.65, (1, 1, (1.0, 1.0), 0.1)), (0.65, 0.66, (1, 1, (100.0, 0.0), 0.1)),
               (0.66, 0.67, (1, 1, (1.0, 1.0), inf)), (0.67, 0.68, (1, 1, (1.0, 1.0), -0.1)),
               (0.68, 0.70, (1, 1, (1.0, 1.0), 0.3)), (0.70, 0.72, (1, 1, (1.0, 1.0), 5.0))]
    out = [None] * len(frac)
    for lo, hi, offer in windows:
        for k in np.flatnonzero((frac >= lo) & (frac < hi)):
            out[k] = offer
    return out


# --------------------------------------------------------------------------- implementations

def _factory(mode: str):
    """The controller class of one mode, imported lazily (PIL needs unicorn and the ARM build)."""
    if mode == "mil":
        from arva_es.host_sim.controllers.mil import MILController
        return MILController
    if mode == "sil":
        from arva_es.host_sim.controllers.sil import SILController
        return SILController
    if mode == "pil":
        try:
            from arva_es.firmware.pil import PILController
        except ImportError as exc:
            raise ToolMissing(f"PIL is not available in this installation ({exc})") from exc
        return PILController
    raise InputError(f"unknown mode {mode!r}")


def _make(mode: str, design):
    return _factory(mode)(design)


def parse_modes(text: str) -> list[str]:
    """The ``--modes`` list, checked (two or more distinct names of :data:`MODES`) and each
    implementation importable, before any expensive work.

    Raises
    ------
    InputError
        If the list is not two or more distinct known names.
    ToolMissing
        If an implementation cannot be imported in this installation.
    """
    modes = [m.strip() for m in str(text).split(",") if m.strip()]
    if any(m not in MODES for m in modes) or len(modes) < 2 or len(set(modes)) != len(modes):
        raise InputError(f"--modes needs two or more distinct names of {', '.join(MODES)}, "
                         f"got {text!r}")
    for m in modes:
        _factory(m)
    return modes


def compare_modes(design, modes, duration_s: float, seed: int = 1, start_ned=None,
                  progress=None) -> CompareResult:
    """:func:`compare_closed_loop` of the named implementations (the first drives the loop)."""
    return compare_closed_loop(design, [_make(m, design) for m in modes], duration_s, seed=seed,
                               start_ned=start_ned, progress=progress)


def format_report(result: CompareResult, dt_s: float) -> str:
    """Human-readable summary: one line per pair and the first mismatch of each failing pair.

    Parameters
    ----------
    result : CompareResult
    dt_s : float
        Tick period, for the times printed.
    """
    lines = [f"compared {result.ticks} ticks ({result.ticks * dt_s:g} s), "
             f"{len(WORD_NAMES)} words per tick"]
    for p in result.pairs:
        verdict = "OK" if p.ok else "MISMATCH"
        lines.append(f"  {p.a} vs {p.b}: {p.mismatched_words} mismatched words of "
                     f"{p.compared_words} ({p.mismatched_ticks} ticks) {verdict}")
        if p.first is not None:
            m = p.first
            lines.append(f"    first at tick {m.tick} (t = {m.tick * dt_s:.3f} s) {m.word}: "
                         f"{p.a} 0x{m.a_bits:08x} ({m.value(m.a_bits)!r}), "
                         f"{p.b} 0x{m.b_bits:08x} ({m.value(m.b_bits)!r})")
    return "\n".join(lines)


__all__ = ["CompareResult", "Mismatch", "PairResult", "WORD_NAMES", "compare_closed_loop",
           "compare_modes", "compare_sequences", "format_report", "parse_modes",
           "synthetic_inputs"]
