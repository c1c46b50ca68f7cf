"""A flown log run through the library again: every output word against the logged one, the
localisation and the ES with another configuration, and the mission figure of the flight.

The module publishes the exact words of each tick (:mod:`host_sim.flights.ulog`), so the host
build of the library (SIL, the same bits as the target: firmware/CONTROLLER.md), reset where
the module reset it (``tick`` 0, the entry into Search) and given the logged inputs, must
give the logged outputs word for word.  A tick the log lost breaks the chain: the ticks after
it, up to the next entry, are counted as unchecked, never compared against a state the
vehicle did not have.

With another configuration the flight cannot be flown again (the vehicle would have moved
elsewhere), so :func:`what_if` answers what can be answered from the log: the localisation
run on the logged samples, and the ES in open loop on the logged inputs with that
localisation's dig points, against what the vehicle did.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from arva_es.codegen.layout import MODE_DIG, status_mode
from arva_es.codegen.locate import ESTIMATE_DTYPE, STEP_BITS
from arva_es.codegen.px4 import config_id
from arva_es.errors import InputError, LogError
from arva_es.host_sim.controllers.protocol import OUTPUT_DTYPE, word_names
from arva_es.host_sim.loops.closed_loop import SimResult
from arva_es.host_sim.loops.locate_run import LocateTrack

#: The compared words of one tick, in struct order.
OUTPUT_WORDS = tuple(word_names(OUTPUT_DTYPE))
_INT_WORDS = frozenset(i for i, name in enumerate(OUTPUT_WORDS)
                       if OUTPUT_DTYPE.fields[name.split("[")[0]][0].base.kind in "iu")


def _words(records: np.ndarray) -> np.ndarray:
    """(n, words) uint32 view of OUTPUT_DTYPE records (every field is 4 bytes wide)."""
    return np.ascontiguousarray(records).view(np.uint32).reshape(len(records), len(OUTPUT_WORDS))


@dataclass(frozen=True)
class TickMismatch:
    """The first differing output word: the log entry, the tick count, its time, both words."""

    index: int
    tick: int
    time_s: float
    word: str
    logged: int
    replayed: int

    def value(self, bits: int):
        if OUTPUT_WORDS.index(self.word) in _INT_WORDS:
            return bits
        v = float(np.uint32(bits).view(np.float32))
        return v if math.isfinite(v) else repr(v)

    def as_dict(self) -> dict:
        return {"index": self.index, "tick": self.tick, "time_s": self.time_s, "word": self.word,
                "logged_hex": f"0x{self.logged:08x}", "replayed_hex": f"0x{self.replayed:08x}",
                "logged": self.value(self.logged), "replayed": self.value(self.replayed)}


@dataclass
class ReplayResult:
    """Totals of one replay of the logged ticks."""

    logged_ticks: int
    entries: int                  # entries into Search (ticks with tick count 0)
    compared_ticks: int = 0
    unchecked_ticks: int = 0      # before the first entry in the log, or after a lost tick
    gaps: int = 0                 # places where ticks were lost
    compared_words: int = 0
    mismatched_words: int = 0
    mismatched_ticks: int = 0
    first: TickMismatch | None = None
    replayed: np.ndarray | None = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        """Every logged tick compared and no word different."""
        return self.compared_ticks > 0 and self.unchecked_ticks == 0 and self.mismatched_words == 0

    def as_dict(self) -> dict:
        return {"ok": self.ok, "logged_ticks": self.logged_ticks, "entries": self.entries,
                "compared_ticks": self.compared_ticks, "unchecked_ticks": self.unchecked_ticks,
                "gaps": self.gaps, "words_per_tick": len(OUTPUT_WORDS),
                "compared_words": self.compared_words, "mismatched_words": self.mismatched_words,
                "mismatched_ticks": self.mismatched_ticks,
                "first_mismatch": None if self.first is None else self.first.as_dict()}


def check_config(design, log) -> None:
    """Refuse a replay with another library than the one that flew (``arva_tick.config_id``)."""
    ids = sorted({int(v) for v in np.unique(log.config_id)})
    want = config_id(design)
    if ids != [want]:
        flown = ", ".join(f"0x{v:08x}" for v in ids)
        raise InputError(f"{log.path} was flown with config {flown}; {design.config.source} is "
                         f"0x{want:08x} (config hash {design.config_hash}): name the flown "
                         "configuration with --flown")


def checkable(tick: np.ndarray) -> np.ndarray:
    """True where a logged tick follows a reset (tick 0) with no tick lost since."""
    tick = np.asarray(tick, np.int64)
    ok = np.zeros(len(tick), bool)
    for k in range(len(tick)):
        ok[k] = tick[k] == 0 or (k > 0 and ok[k - 1] and tick[k] == tick[k - 1] + 1)
    return ok


def entry_time_us(log) -> int:
    """Time of the first entry into Search (the first tick 0), else of the first tick."""
    zero = np.flatnonzero(log.tick == 0)
    return int(log.time_us[zero[0] if len(zero) else 0])


def replay_ticks(design, log, controller=None, progress=None) -> ReplayResult:
    """Run the logged inputs through the library and compare every output word.

    Parameters
    ----------
    design : design.Design
        The configuration the module was generated from (:func:`check_config`).
    log : host_sim.flights.ulog.FlightLog
    controller : optional
        A Controller (``reset``, ``tick``); default the host build (SIL).
    progress : callable, optional
        ``progress(n)`` every 1000 ticks.

    Returns
    -------
    ReplayResult
    """
    check_config(design, log)
    if controller is None:
        from arva_es.host_sim.controllers.sil import SILController
        controller = SILController(design)
    n = len(log.tick)
    ok = checkable(log.tick)
    res = ReplayResult(logged_ticks=n, entries=int(np.count_nonzero(log.tick == 0)))
    res.unchecked_ticks = int(n - np.count_nonzero(ok))
    res.gaps = int(np.count_nonzero(~ok[1:] & ok[:-1])) + int(n > 0 and not ok[0])
    replayed = np.zeros(n, OUTPUT_DTYPE)
    for k in np.flatnonzero(ok):
        if log.tick[k] == 0:
            controller.reset()
        replayed[k] = controller.tick(log.inputs[k])
        if progress is not None and k % 1000 == 999:
            progress(1000)
    a, b = _words(log.outputs[ok]), _words(replayed[ok])
    diff = a != b
    res.compared_ticks = int(np.count_nonzero(ok))
    res.compared_words = int(diff.size)
    res.mismatched_words = int(np.count_nonzero(diff))
    res.mismatched_ticks = int(np.count_nonzero(diff.any(axis=1)))
    if res.mismatched_words:
        row = int(np.flatnonzero(diff.any(axis=1))[0])
        col = int(np.flatnonzero(diff[row])[0])
        index = int(np.flatnonzero(ok)[row])
        res.first = TickMismatch(index=index, tick=int(log.tick[index]),
                                 time_s=(int(log.time_us[index]) - entry_time_us(log)) * 1e-6,
                                 word=OUTPUT_WORDS[col], logged=int(a[row, col]), replayed=int(b[row, col]))
    res.replayed = replayed
    return res


def format_replay(res: ReplayResult) -> str:
    """The totals and the first mismatch in words."""
    lines = [f"replayed {res.compared_ticks} of {res.logged_ticks} logged ticks ({res.entries} "
             f"entries into Search): {res.mismatched_words} of {res.compared_words} output words "
             f"differ, in {res.mismatched_ticks} ticks"]
    if res.unchecked_ticks:
        lines.append(f"  {res.unchecked_ticks} ticks not checked: {res.gaps} place(s) where the log "
                     "lost ticks (or starts after the entry); log every tick "
                     "(logging/logger_topics_replay.txt of the module folder)")
    if res.first is not None:
        m = res.first
        lines.append(f"  first mismatch: log entry {m.index} (tick {m.tick} of its entry, t = "
                     f"{m.time_s:.3f} s), output.{m.word}: logged {m.value(m.logged)} "
                     f"(0x{m.logged:08x}), replayed {m.value(m.replayed)} (0x{m.replayed:08x})")
    lines.append("replay: " + ("0 mismatched words, every tick checked" if res.ok else "FAILED"))
    return "\n".join(lines)


# ---------------------------------------------------------------------------- the figure


def logged_track(log, t0_us: int) -> LocateTrack | None:
    """The fits the module published (``arva_dig_point``, one per fit cycle), times from ``t0_us``."""
    dig = log.topics.get("arva_dig_point")
    if dig is None or not len(dig["timestamp"]):
        return None
    valid = np.asarray(dig["valid"]).astype(bool)
    _, first = np.unique(np.asarray(dig["cycle"])[valid], return_index=True)
    rows = np.flatnonzero(valid)[first]
    est = np.zeros(len(rows), ESTIMATE_DTYPE)
    for k, i in enumerate(rows):
        est[k]["cycle"] = dig["cycle"][i]
        est[k]["samples"] = dig["samples"][i]
        est[k]["dig_ned_m"] = [dig[f"dig_point[{j}]"][i] for j in range(3)]
        est[k]["dig_plane_m"] = [dig[f"dig_plane[{j}]"][i] for j in range(2)]
        est[k]["transmitter_ned_m"] = [dig[f"transmitter[{j}]"][i] for j in range(3)]
        est[k]["depth_m"] = dig["depth"][i]
        est[k]["radius_m"] = dig["confidence_radius"][i]
    t_fit = (np.asarray(dig["timestamp_fit"], np.float64)[rows] - t0_us) * 1e-6
    return LocateTrack(t_fit, est, 0, None)


def flight_result(design, log) -> SimResult:
    """The logged ticks as a :class:`SimResult` (the measured state in place of the true one,
    times from the first entry into Search), for the figures of host_sim/judging."""
    t0 = entry_time_us(log)
    inp = log.inputs
    state = np.column_stack([inp["pos_ned_m"], inp["vel_ned_mps"], inp["euler_rad"],
                             inp["rates_body_rps"]]).astype(float)
    result = SimResult(design=design, controller="log", seed=0, dt=design.rates.ts_llc,
                       time_s=(log.time_us.astype(np.float64) - t0) * 1e-6, true_state=state,
                       inputs=inp, outputs=log.outputs, wall_s=0.0)
    result.extra["locate"] = logged_track(log, t0)
    return result


def save_log_figure(design, log, path, title: str = ""):
    """The nine-panel mission figure of the logged flight (PNG at ``path``)."""
    from arva_es.host_sim.judging.figures import save_paper_figure
    return save_paper_figure(flight_result(design, log), path, title=title)


# ---------------------------------------------------------------------------- another configuration


def _samples(log, t0_us: int):
    """The samples of the last flight the log has (times from ``t0_us``), or None."""
    s = log.topics.get("arva_locate_sample")
    if s is None or not len(s["timestamp"]):
        return None
    flight = np.asarray(s["flight"])
    keep = flight == flight[-1]
    t = (np.asarray(s["timestamp"], np.float64)[keep] - t0_us) * 1e-6
    pos = np.column_stack([np.asarray(s[f"position[{i}]"])[keep] for i in range(3)]).astype(np.float32)
    return t, pos, np.asarray(s["field_strength"], np.float32)[keep]


def relocalise(design, t, pos, field_strength, t_end: float, unit=None) -> LocateTrack:
    """The localisation of ``design`` on logged samples: each pushed at its time, the work step
    at ``locate.work_hz`` from the first sample to ``t_end`` (as the module's work item)."""
    if unit is None:
        from arva_es.host_sim.controllers.locate_sil import LocateSIL
        unit = LocateSIL(design)
    unit.init()
    period = 1.0 / design.config.locate.work_hz
    estimate = np.zeros((), ESTIMATE_DTYPE)
    times, published = [], []
    k = 0
    steps = int(max(0.0, t_end - t[0]) / period) + 1 if len(t) else 0
    published_bit = 1 << STEP_BITS["PUBLISHED"]
    for i in range(steps):
        now = t[0] + i * period
        while k < len(t) and t[k] <= now:
            unit.push(pos[k], field_strength[k])
            k += 1
        if unit.step(estimate) & published_bit:
            times.append(now)
            published.append(estimate.copy())
    return LocateTrack(np.asarray(times), np.asarray(published, dtype=ESTIMATE_DTYPE), steps,
                       float(t[0]) if len(t) else None)


def _first_confident(track: LocateTrack | None, radius_m: float) -> float | None:
    if track is None or not len(track.estimates):
        return None
    ok = track.estimates["radius_m"] <= np.float32(radius_m)
    return float(track.time_s[ok][0]) if ok.any() else None


def _fit_summary(track: LocateTrack | None, dig_radius_m: float) -> dict:
    if track is None or not len(track.estimates):
        return {"fits": 0, "dig_plane_m": None, "radius_m": None, "confident_at_s": None}
    last = track.estimates[-1]
    return {"fits": int(len(track.estimates)), "dig_plane_m": [float(v) for v in last["dig_plane_m"]],
            "radius_m": float(last["radius_m"]), "confident_at_s": _first_confident(track, dig_radius_m)}


def _mission_summary(times_s, outputs) -> dict:
    mode = status_mode(outputs["status"])
    dig = mode == MODE_DIG
    return {"dig_at_s": float(times_s[dig][0]) if dig.any() else None,
            "dig_entries": int(np.count_nonzero(dig[1:] & ~dig[:-1]) + (1 if len(dig) and dig[0] else 0)),
            "in_dig_at_end": bool(len(dig) and dig[-1]),
            "held_dig_plane_m": [float(v) for v in outputs["dig_plane_m"][-1]] if len(dig) and dig[-1] else None}


def open_loop(design, log, track: LocateTrack | None, controller=None) -> np.ndarray:
    """The ES of ``design`` on the logged inputs, reset where the module reset it, with the dig
    input of each tick taken from ``track`` (its latest fit by then), in open loop."""
    if controller is None:
        from arva_es.host_sim.controllers.sil import SILController
        controller = SILController(design)
    t0 = entry_time_us(log)
    t = (log.time_us.astype(np.float64) - t0) * 1e-6
    inputs = log.inputs.copy()
    if track is not None and len(track.estimates):
        latest = np.searchsorted(track.time_s, t, side="right") - 1
        have = latest >= 0
        inputs["dig_valid"] = have.astype(np.int32)
        est = track.estimates[np.maximum(latest, 0)]
        inputs["dig_plane_m"] = np.where(have[:, None], est["dig_plane_m"], np.float32(0.0))
        inputs["dig_radius_m"] = np.where(have, est["radius_m"], np.float32(0.0))
    else:
        inputs["dig_valid"], inputs["dig_plane_m"], inputs["dig_radius_m"] = 0, 0.0, 0.0
    out = np.zeros(len(inputs), OUTPUT_DTYPE)
    started = False
    for k in range(len(inputs)):
        if log.tick[k] == 0 or not started:
            controller.reset()
            started = True
        out[k] = controller.tick(inputs[k])
    return out


def what_if(flown, other, log) -> dict:
    """What the flight's localisation and mission would have been with configuration ``other``.

    The localisation of both configurations is run on the logged samples (so that the
    difference is the configuration's, not the work item's timing), the ES of ``other`` in
    open loop on the logged inputs with its own localisation's dig points; beside them what
    the module logged.  Times are from the first entry into Search.

    Raises
    ------
    InputError
        ``other`` runs the library at another rate than the log's (its ticks would not be
        the logged ones).
    """
    if other.rates.llc_hz != flown.rates.llc_hz:
        raise InputError(f"{other.config.source} runs the library at {other.rates.llc_hz} Hz, the "
                         f"log at {flown.rates.llc_hz} Hz: an open-loop replay needs the logged ticks")
    t0 = entry_time_us(log)
    t_ticks = (log.time_us.astype(np.float64) - t0) * 1e-6
    samples = _samples(log, t0)
    if samples is None:
        raise LogError(f"{log.path} has no arva_locate_sample messages: the localisation cannot be re-run")
    t, pos, h = samples
    t_end = float(max(t_ticks[-1], t[-1]))
    logged = logged_track(log, t0)
    rerun = relocalise(flown, t, pos, h, t_end)
    alt = relocalise(other, t, pos, h, t_end)
    out_alt = open_loop(other, log, alt)
    r_flown, r_other = flown.config.mission.dig_radius_m, other.config.mission.dig_radius_m
    result = {
        "flown_config": flown.config.source, "flown_config_hash": flown.config_hash,
        "config": other.config.source, "config_hash": other.config_hash, "samples": int(len(t)),
        "localisation": {"logged": _fit_summary(logged, r_flown), "flown_config": _fit_summary(rerun, r_flown),
                         "config": _fit_summary(alt, r_other)},
        "mission": {"logged": _mission_summary(t_ticks, log.outputs),
                    "config_open_loop": _mission_summary(t_ticks, out_alt)},
    }
    a, b = result["localisation"]["flown_config"]["dig_plane_m"], result["localisation"]["config"]["dig_plane_m"]
    result["dig_point_moved_m"] = (None if a is None or b is None
                                   else float(np.hypot(b[0] - a[0], b[1] - a[1])))
    return result


def _xy(v) -> str:
    return "none" if v is None else f"({v[0]:.2f}, {v[1]:.2f}) m"


def _s(v) -> str:
    return "never" if v is None else f"{v:.1f} s"


def _r(v) -> str:
    return "-" if v is None else (f"{v:.2f} m" if v < 1e3 else "unknown")


def format_what_if(w: dict) -> str:
    """What would have changed, in lines: the localisation, then the mission."""
    loc, mis = w["localisation"], w["mission"]
    flown, other = Path(w["flown_config"]).stem, Path(w["config"]).stem
    lines = [f"with {other} (config {w['config_hash']}) instead of {flown} ({w['flown_config_hash']}), "
             f"on the {w['samples']} logged samples:"]
    for key, label in (("logged", "logged by the module"), ("flown_config", f"re-run with {flown}"),
                       ("config", f"re-run with {other}")):
        f = loc[key]
        lines.append(f"  localisation, {label}: dig point {_xy(f['dig_plane_m'])}, radius {_r(f['radius_m'])}, "
                     f"{f['fits']} fits, confident enough for DIG at {_s(f['confident_at_s'])}")
    moved = w["dig_point_moved_m"]
    lines.append("  the dig point moves " + ("-" if moved is None else f"{moved:.2f} m")
                 + f" from {flown} to {other}")
    for key, label in (("logged", "as flown"), ("config_open_loop", f"{other} in open loop")):
        m = mis[key]
        lines.append(f"  mission, {label}: DIG at {_s(m['dig_at_s'])} ({m['dig_entries']} entries), "
                     f"held at the end {_xy(m['held_dig_plane_m'])}")
    return "\n".join(lines)
