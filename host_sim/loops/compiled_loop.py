"""The whole closed loop of one run in compiled C: Python only draws the noise and reads the records.

:func:`arva_es.host_sim.loops.closed_loop.simulate` ticks the plant (casadi C) and the controller
through Python, about 1.3 s per 600 s run.  Campaigns fly thousands of runs, so here the
plant tick, the ARVA receiver, the estimator noise, the faults of
:mod:`arva_es.host_sim.plant.faults` and the generated controller (``arva_es_tick``) run in one C
function (``host_sim/loops/closed_loop.c``) over the whole run.  The random numbers are drawn by
numpy beforehand in the order the Python loop draws them, the plant is casadi's C of the same
expression graph, compiled with the same flags, and the receiver does its double arithmetic
in numpy's order; so for the same seed and scenario the controller receives and returns the
same bits as in the Python loop with the SIL controller (tests/host_sim/loops/test_compiled_loop.py).

The extension (plant + controller library + loop) is built once per design and plant into
``$ARVA_ES_CACHE/loop/<key>`` (arva_es/build_cache.py).
"""

from __future__ import annotations

import math
import sys
import sysconfig
import threading
import time
from importlib import resources
from pathlib import Path

import numpy as np

from arva_es.build_cache import cached_build, compile_cffi, digest, load_extension
from arva_es.codegen import toolchain
from arva_es.codegen.generator import generate_sources

from arva_es.host_sim.plant.receiver import detection_field, uniform_in_ball_from
from .closed_loop import NOISE_CHUNK, SimResult, sensor_noise_sigma
from arva_es.host_sim.controllers.protocol import INPUT_DTYPE, OUTPUT_DTYPE
from arva_es.host_sim.plant.faults import KINDS, MAX_TILT_RAD, OUTLIER_VARIANTS, FaultScenario
from arva_es.host_sim.plant.quadrotor import N_MEAS, PLANT_CFLAGS, PlantParameters, Quadrotor, initial_state, plant_c_source
from .locate_run import ESTIMATE_DTYPE, LocateTrack
from arva_es.host_sim.plant.plant_pair import pair_source
from arva_es.host_sim.controllers.sil import cdef, compile_library_objects, locate_cdef

#: Fault kinds and outlier variants as C enumerators, in the order of faults.py.
_KIND_CODES = {kind: i for i, kind in enumerate(KINDS)}
_VARIANT_CODES = {v: i for i, v in enumerate(OUTLIER_VARIANTS)}
#: C abort codes of a run (``cl_run_t.aborted``) and the Python loop's ``SimResult.aborted``.
_ABORTS = (("NONE", None), ("FLIPPED", "flipped"), ("COMMAND", "non-finite actuator command"))
#: Roll and pitch below this (in magnitude) pass the flip test ``cos(roll) cos(pitch) >
#: cos(MAX_TILT_RAD)`` for sure: the product is then at least ``cos(MAX_TILT_RAD / 2)**2 =
#: (1 + cos(MAX_TILT_RAD)) / 2``, far above ``cos(MAX_TILT_RAD)`` (closed_loop.c skips cos there).
FLIP_FREE_RAD = MAX_TILT_RAD / 2


#: The loop's compiler flags: the plant's, and calls inside the extension bound at link time
#: (the plant's helpers and ticks are not interposable: no PLT, inlinable; the same arithmetic).
LOOP_CFLAGS = [*PLANT_CFLAGS, "-fno-semantic-interposition"]


def _enum(prefix: str, names) -> str:
    return "".join(f"#define CL_{prefix}{n.upper()} {i}\n" for i, n in enumerate(names))


#: The run description shared by C and Python (cffi parses it, the C file is compiled after it).
RUN_CDEF = """
typedef struct {
    int32_t kind;
    int32_t variant;
    double onset_s;
    double duration_s;
    double magnitude;
    double offset_ned[3];
} cl_fault_t;

typedef struct {
    double x[22];
    double meas[12];
    double last[12];
    int32_t have_last;
    int32_t sample;
    double last_t;
    double sensor_held;
    double delivered_held;
    arva_es_state_t state;
} cl_world_t;

typedef struct {
    int32_t n_ticks;
    int32_t ticks_per_arva;
    int32_t stop_when_flipped;
    int32_t n_faults;
    double dt;
    double cos_flip;
    double four_pi;
    double victim_ned[3];
    double moment_dir[3];
    double arva_bias[3];
    double wind_ned[3];
    double min_field;
    double max_field;
    double detect_field;
    double x0[22];
    double meas0[12];
    const double *nav_noise;
    double noise_sigma[12];
    const double *arva_ball;
    const cl_fault_t *faults;
    double *true_state;
    arva_es_input_t *inputs;
    arva_es_output_t *outputs;
    int32_t aborted;
    int32_t locate_every;
    arva_es_locate_estimate_t *estimates;
    int32_t *estimate_tick;
    int32_t n_estimates;
    int32_t locate_calls;
    int32_t first_sample_tick;
    arva_es_locate_tracks_t *locate_state;
    double flip_free_rad;
    int32_t es_only;
    double *es_true_state;
    arva_es_input_t *es_inputs;
    arva_es_output_t *es_outputs;
    int32_t es_ticks;
    int32_t es_aborted;
    int32_t split_tick;
    int32_t signals_resets;
} cl_run_t;

int32_t cl_run(cl_run_t *r);
void cl_plant_ticks(const double *wind, const double *x0, const double *u0, const double *x1, const double *u1,
                    double *x_next0, double *meas0, double *x_next1, double *meas1, int32_t pair);
"""


def _loop_source() -> str:
    return resources.files("arva_es.host_sim.loops").joinpath("closed_loop.c").read_text()


def _pair_rewrite_source() -> str:
    """The text of the 2-lane plant rewrite (its output depends on it: part of the build key)."""
    return resources.files("arva_es.host_sim.plant").joinpath("plant_pair.py").read_text()


def _defines(n_iw: int, n_w: int) -> str:
    return (_enum("", KINDS) + _enum("OUTLIER_", OUTLIER_VARIANTS)
            + "".join(f"#define CL_ABORT_{c} {i}\n" for i, (c, _) in enumerate(_ABORTS))
            + f"#define CL_PLANT_IW {n_iw}\n#define CL_PLANT_W {n_w}\n")


def _build_key(design, par: PlantParameters, sources: dict[str, str]) -> str:
    parts = [design.config_hash, par.key(), toolchain.HOST_CC, " ".join(toolchain.HOST_CFLAGS),
             " ".join(LOOP_CFLAGS), cdef(sources), locate_cdef(sources), RUN_CDEF, _loop_source(),
             _pair_rewrite_source(), repr(KINDS), repr(OUTLIER_VARIANTS), sys.version, sysconfig.get_config_var("EXT_SUFFIX") or ""]
    return digest(*parts, *(f"{name}\0{text}" for name, text in sorted(sources.items())), length=20)


def _compile(design, par: PlantParameters, sources: dict[str, str], build_dir: Path, name: str) -> None:
    src, objects = compile_library_objects(sources, build_dir)
    plant, n_iw, n_w = plant_c_source(par)
    source = ('#include <stdint.h>\n#include "arva_es.h"\n#include "arva_es_locate.h"\n' + pair_source(plant)
              + _defines(n_iw, n_w) + RUN_CDEF + _loop_source())
    compile_cffi(build_dir, name, cdef(sources) + locate_cdef(sources) + RUN_CDEF, source, include_dirs=[str(src)],
                 extra_objects=objects, extra_compile_args=LOOP_CFLAGS)


#: Loaded extensions by configuration hash (generating the sources for the key costs ~0.1 s).
_LOADED: dict[str, object] = {}


def load_module(design):
    """The compiled loop extension (``.ffi``, ``.lib``) of the design's controller and plant."""
    if design.config.sha256 not in _LOADED:
        par = PlantParameters.from_design(design)
        sources = generate_sources(design)
        key = _build_key(design, par, sources)
        name = f"_arva_es_loop_{key}"
        folder = cached_build("loop", key, lambda d: _compile(design, par, sources, d, name))
        _LOADED[design.config.sha256] = load_extension(folder, name)
    return _LOADED[design.config.sha256]


def draw_noise(design, n: int, seed: int, faults: FaultScenario, noise_sigma=None):
    """The random numbers of one run, drawn as :func:`closed_loop.simulate` draws them.

    Returns ``(nav_normals (at least n x 12; a buffer reused by the next call) or None, sigma
    (12,), arva_ball (samples x 3))``: per tick the receiver draws its EMI vector first (on
    sample ticks), then every ``NOISE_CHUNK`` ticks a chunk of standard normals is drawn,
    both from one ``numpy.random.default_rng(seed)``.  The estimator noise of tick k is
    ``nav_normals[k] * sigma`` (the Python loop's product; closed_loop.c forms it as it reads
    the tick).  ``noise_sigma`` (position, velocity, angle, rate) replaces the configuration's
    ``sim.noise_*``.
    """
    rng = np.random.default_rng(seed)
    base = sensor_noise_sigma(design) if noise_sigma is None else np.repeat(np.asarray(noise_sigma, dtype=float), 3)
    sigma = base * faults.noise_scale
    noisy = bool(np.any(sigma > 0))
    radius = float(faults.emi_scale * design.config.sim.arva_noise_max)
    tpa = design.rates.ticks_per_arva
    n_chunks = -(-n // NOISE_CHUNK)
    nav = _BUFFERS.noise_rows(n_chunks * NOISE_CHUNK) if noisy else None
    n_samples = -(-n // tpa)
    directions, radii = np.empty((n_samples, 3)), np.empty(n_samples)
    chunk_ticks = range(0, n, NOISE_CHUNK) if noisy else ()
    events = sorted([(k, 0) for k in range(0, n, tpa)] + [(k, 1) for k in chunk_ticks])
    sample = 0
    for k, is_chunk in events:                   # at a common tick the sample comes first
        if is_chunk:
            chunk = nav[k:k + NOISE_CHUNK]
            rng.standard_normal(out=chunk)       # the same numbers as standard_normal(shape)
        else:                                    # uniform_in_ball's draws, its arithmetic below
            rng.standard_normal(out=directions[sample])
            radii[sample] = rng.random()
            sample += 1
    return nav, sigma, uniform_in_ball_from(directions, radii, radius)


class _Buffers(threading.local):
    """Arrays reused from run to run, per thread: a fresh 14 MB array per run costs its page
    faults (and the kernel's zeroing) again, about 5 % of a campaign run."""

    def __init__(self):
        self.noise = np.empty((0, N_MEAS))
        self.records: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def noise_rows(self, rows: int) -> np.ndarray:
        """A (rows x 12) buffer for the estimator normals (the next draw overwrites it)."""
        if len(self.noise) < rows:
            self.noise = np.empty((rows, N_MEAS))
        return self.noise[:rows]

    def record_arrays(self, role: str, n: int):
        """The (true state, inputs, outputs) arrays of ``role``, ``n`` rows (the next flight overwrites them)."""
        have = self.records.get(role)
        if have is None or len(have[0]) < n:
            have = self.records[role] = _arrays(n)
        return tuple(a[:n] for a in have)


_BUFFERS = _Buffers()


def simulate_compiled(design, duration_s: float, seed: int = 1, faults: FaultScenario | None = None,
                      stop_when_flipped: bool = False, victim_ned=None, moment_dir_ned=None,
                      start_ned=None, noise_sigma=None, locate: bool = False,
                      with_es_only: bool = False, reuse_buffers: bool = False) -> SimResult:
    """Fly the generated controller (SIL) in closed loop, entirely in C.

    Same parameters and result as :func:`arva_es.host_sim.loops.closed_loop.simulate` with a
    :class:`~arva_es.host_sim.controllers.sil.SILController`, plus the transmitter overrides a campaign
    needs.  ``victim_ned`` / ``moment_dir_ned`` replace the design's transmitter position and
    dipole direction (the controller does not know them, so one compiled design flies every
    victim); by default they are the design's.  ``with_es_only`` (with ``locate``) also flies,
    in the same call, the run without the localisation (closed_loop.c), which
    :func:`es_only_flight` returns.  ``reuse_buffers``: the result's arrays are this thread's
    buffers, which the next flight with ``reuse_buffers`` overwrites (a campaign worker,
    which reduces a run to its record before the next; by default they are the result's own).

    Returns
    -------
    SimResult
        ``controller`` is ``"sil"``; ``aborted`` as in the Python loop.
    """
    if not np.isfinite(duration_s) or duration_s <= 0:
        raise ValueError(f"duration must be a positive number of seconds, got {duration_s}")
    fs = faults if faults is not None else FaultScenario()
    fs.require_closed_loop_kinds()
    mod = load_module(design)
    ffi = mod.ffi
    dt = design.rates.ts_llc
    n = int(round(duration_s / dt))
    sim = design.config.sim
    par = PlantParameters.from_design(design)
    geo = design.geometry
    start = np.asarray(design.config.scenario.start_ned_m if start_ned is None else start_ned, dtype=float)
    x0 = initial_state(par, start + np.asarray(fs.start_offset_ned_m, dtype=float),
                       vel_ned=np.asarray(fs.start_velocity_ned_mps, dtype=float))
    nav, sigma, ball = draw_noise(design, n, seed, fs, noise_sigma)
    fault_rows = ffi.new("cl_fault_t[]", max(1, len(fs.faults)))
    for row, f in zip(fault_rows, fs.faults):
        row.kind = _KIND_CODES[f.kind]
        row.variant = _VARIANT_CODES[f.variant]
        row.onset_s = f.onset_s
        row.duration_s = f.duration_s
        row.magnitude = f.magnitude
        row.offset_ned = list(f.offset_ned)
    r = ffi.new("cl_run_t *")
    r.n_ticks, r.ticks_per_arva, r.dt = n, design.rates.ticks_per_arva, dt
    r.stop_when_flipped, r.cos_flip, r.four_pi = int(stop_when_flipped), math.cos(MAX_TILT_RAD), 4.0 * np.pi
    r.flip_free_rad = FLIP_FREE_RAD
    r.victim_ned = list(np.asarray(geo.victim_ned if victim_ned is None else victim_ned, dtype=float))
    r.moment_dir = list(np.asarray(geo.moment_dir_ned if moment_dir_ned is None else moment_dir_ned, dtype=float))
    r.arva_bias = list(fs.emi_scale * np.asarray(sim.arva_bias, dtype=float))
    r.wind_ned = list(np.asarray(sim.wind_ned_mps if fs.wind_ned_mps is None else fs.wind_ned_mps, dtype=float))
    r.min_field, r.max_field = float(design.arva.min_field), float(design.arva.max_field)
    r.detect_field = detection_field(sim.arva_range_m)
    r.x0 = list(x0)
    r.meas0 = list(Quadrotor.measure(x0))
    r.nav_noise = ffi.from_buffer("double[]", nav) if nav is not None else ffi.NULL
    r.noise_sigma = list(sigma)
    r.arva_ball = ffi.from_buffer("double[]", ball)
    r.faults, r.n_faults = fault_rows, len(fs.faults)
    r.signals_resets = int(any(f.kind == "position_reset" for f in fs.faults))
    every = design.rates.llc_hz // design.config.locate.work_hz if locate else 0
    calls = -(-n // every) if every else 1         # a step can publish at most once per call
    estimates = np.zeros(calls, ESTIMATE_DTYPE)
    estimate_tick = np.zeros(calls, np.int32)
    r.locate_every = every
    r.estimates = ffi.from_buffer("arva_es_locate_estimate_t[]", estimates, require_writable=True)
    r.estimate_tick = ffi.from_buffer("int32_t[]", estimate_tick, require_writable=True)
    arrays = _BUFFERS.record_arrays("flight", n) if reuse_buffers else _arrays(n)
    r.true_state, r.inputs, r.outputs = _pointers(ffi, arrays)
    es_arrays = None
    r.es_only = int(bool(with_es_only and every))
    if r.es_only:
        es_arrays = _BUFFERS.record_arrays("es_only", n) if reuse_buffers else _arrays(n)
        r.es_true_state, r.es_inputs, r.es_outputs = _pointers(ffi, es_arrays)
    locate_state = ffi.new("arva_es_locate_tracks_t *") if every else ffi.NULL
    r.locate_state = locate_state
    wall0, cpu0 = time.perf_counter(), time.process_time()
    flown = int(mod.lib.cl_run(r))
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    result = _result(design, seed, faults, arrays, flown, int(r.aborted), wall)
    result.extra["loop_cpu_s"] = cpu
    if every:
        published = int(r.n_estimates)
        first = int(r.first_sample_tick)
        result.extra["locate"] = LocateTrack(estimate_tick[:published] * dt, estimates[:published].copy(),
                                             int(r.locate_calls), first * dt if first >= 0 else None)
    if es_arrays is not None:
        es = _result(design, seed, faults, es_arrays, int(r.es_ticks),
                     int(r.es_aborted), 0.0)
        es.extra["split_tick"] = int(r.split_tick)
        result.extra["es_only"] = es
    return result


def _arrays(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A run's record arrays (true state, inputs, outputs) of ``n`` ticks (closed_loop.c
    writes every word of the rows it flies)."""
    return np.empty((n, N_MEAS)), np.zeros(n, INPUT_DTYPE), np.zeros(n, OUTPUT_DTYPE)


def _pointers(ffi, arrays):
    return tuple(ffi.from_buffer(kind, a, require_writable=True)
                 for kind, a in zip(("double[]", "arva_es_input_t[]", "arva_es_output_t[]"), arrays))


def _result(design, seed: int, faults, arrays, flown: int, aborted_code: int, wall: float) -> SimResult:
    """The :class:`SimResult` of the first ``flown`` ticks of ``arrays``."""
    true_state, inputs, outputs = arrays
    aborted = _ABORTS[aborted_code][1]
    if aborted_code == 2:
        u = outputs[flown - 1]
        aborted = f"non-finite actuator command {np.r_[float(u['thrust_n']), u['torque_nm'].astype(float)]}"
    dt = design.rates.ts_llc
    return SimResult(design=design, controller="sil", seed=seed, dt=dt, time_s=np.arange(flown) * dt,
                     true_state=true_state[:flown], inputs=inputs[:flown], outputs=outputs[:flown], wall_s=wall,
                     faults=faults, aborted=aborted)


def es_only_flight(mission: SimResult) -> SimResult:
    """The run of ``mission`` flown without the localisation: the same bits as
    ``simulate_compiled(..., locate=False)`` with the mission's other arguments.

    ``mission`` comes from ``simulate_compiled(..., locate=True, with_es_only=True)``, which
    flew it alongside (closed_loop.c); ``extra["split_tick"]`` of the result is the first
    tick at which its plant command differs from the mission's (-1: never).
    """
    es = mission.extra.get("es_only")
    if es is None:
        raise ValueError("this run was flown without with_es_only=True")
    return es


__all__ = ["simulate_compiled", "es_only_flight", "draw_noise", "load_module", "RUN_CDEF", "FLIP_FREE_RAD"]
