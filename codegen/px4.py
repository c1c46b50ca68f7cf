"""PX4 drop-in module: one :class:`design.Design` in, a complete ``src/modules/<name>/`` folder out.

The folder holds the generated C99 controller library (``lib/``, from
:func:`codegen.generator.generate_sources`), the frame and unit conversions between PX4's
uORB messages and the controller (``arva_px4_convert.[ch]``, plain C so the host tests call
them directly), a thin ``ModuleBase`` + ``ScheduledWorkItem`` C++ class, ``CMakeLists.txt``,
``Kconfig``, ``module.yaml``, the uORB messages (the ARVA measurement in, the localisation's
sample hand-off, the dig point, the search status and the library's words of each tick out),
the logger's topic lines (``logging/``: a flight and a replay profile) and a README.  The localisation unit of ``lib/`` runs on
its own low-priority work item (``<name>_locate.cpp``).  Everything is
rendered from ``codegen/templates/px4/``; every number comes from the design.

Runtime parameters never change what the compiled library does: the plane geometry and
alpha_max are compiled into it, so their parameters are *verification only* (the module
refuses the search mode when they differ from the compiled values).
"""

from __future__ import annotations

import keyword
import re
from dataclasses import dataclass
from pathlib import Path

from arva_es.design.config import schema_range
from arva_es.design.vehicle import allocator_torque_per_unit
from arva_es.errors import InputError, require_passing
from arva_es.files import check_output_dir, replace_folder

from .generator import generate_sources, make_environment, version
from .layout import (INPUT_FIELDS, MODE_DIG, MODE_HOLD, MODE_SEEK, MODE_STRIP, OUTPUT_FIELDS,
                     STATUS_INPUT_INVALID, STATUS_MODE_BITS, STATUS_MODE_SHIFT)

#: Module name used when ``--name`` is not given.
DEFAULT_NAME = "arva_search"

#: Longest accepted module name (PX4 task names are truncated to 24 characters).
MAX_NAME_LENGTH = 24

#: C and C++ keywords a module name must not be (it becomes a function and file name).
_C_KEYWORDS = frozenset("""
auto break case char const continue default do double else enum extern float for goto if
inline int long register restrict return short signed sizeof static struct switch typedef
union unsigned void volatile while _Bool _Complex _Imaginary alignas alignof and and_eq asm
bitand bitor bool catch class compl concept constexpr consteval constinit const_cast
decltype delete dynamic_cast explicit export false friend mutable namespace new noexcept not
not_eq nullptr operator or or_eq private protected public reinterpret_cast requires
static_assert static_cast template this thread_local throw true try typeid typename using
virtual wchar_t xor xor_eq main
""".split())

#: Age limits of the estimator topics before the module treats them as lost, microseconds.
#: Chosen from PX4's publication rates (attitude and rates at the IMU rate, local position
#: at >= 50 Hz) and measured on the samples' own time (timestamp_sample): a few missed
#: publications are tolerated, a stalled estimator is not; the rates no older than three of
#: the controller's 4 ms ticks (full control ticks on a fresh gyro sample anyway).
MAX_AGE_US = {"rates": 12_000, "attitude": 50_000, "local_position": 100_000}

#: Reference-only mode ticks on vehicle_local_position: at most this many 4 ms slots on one
#: sample (EKF2 publishes at 50-250 Hz: 1-5 slots); after a longer gap the rest are skipped
#: (counted) rather than flown in a burst.
MAX_TICKS_PER_SAMPLE = 8

#: Outside the mode the work item wakes on the commander's requests and the receiver's
#: samples, and for housekeeping (registration retries, parameters, `stop`) at IDLE_HZ.
IDLE_HZ = 10

#: setpoint_config.timeout_ms: 25 of the controller's ticks without a setpoint.  PX4 documents
#: the field as its setpoint watchdog; the commander at PX4_COMMIT does not read it, and there
#: the arming-check timeout (3 missed 300 ms requests) is what catches a silent module.
SETPOINT_TIMEOUT_MS = 100

#: `stop` while the mode flies: the module asks the commander for Hold and flies on until the
#: switch, at most this long, then exits anyway (the arming-check timeout takes over).
HOLD_WAIT_US = 1_000_000

#: The module's own watchdog: Hold once the controller has not ticked in the mode for this
#: long (10 ticks; checked by the localisation's work item on every run, 20 ms at 50 Hz).
TICK_WATCHDOG_US = 40_000

#: The dig point goes to the ground station on entering DIG and then on every refinement that
#: moves it this far (less is below what a probe line can use; the refinements while hovering
#: in the SITL check moved it 0-16 mm, docs/results/2026-12-22-px4-real-vehicle.md), m.
DIG_REPORT_MOVE_M = 0.05

#: Tolerances of the verification-only parameters against the compiled values (parameters
#: are float32; these are far above one ULP and far below anything that matters in flight).
PLANE_TOL_RAD = 1e-4
PLANE_TOL_M = 1e-3
ALPHA_TOL = 1e-4

#: The PX4 commit the module is built and flown against (tests: ``shared/px4-api``, the
#: SITL check: ``shared/px4-sitl``), and the range it supports.
PX4_COMMIT = "bb59c637cd74e04c000a0b8e35aac184251150d6"
PX4_COMMIT_DATE = "2026-08-13"
SUPPORTED_PX4 = (
    f"PX4 main at {PX4_COMMIT[:12]} ({PX4_COMMIT_DATE}), the commit it is compiled, linked and "
    "flown against; any later PX4 that keeps the two APIs it needs: external modes that send "
    "setpoint_config on activation (config_control_setpoints and vehicle_control_mode.source_id "
    "are gone) and the descriptor-based ModuleBase. Releases without either are not supported")

#: The PX4 message files whose fields the module uses (paths in PX4-Autopilot at PX4_COMMIT).
PX4_MESSAGES = {
    "vehicle_local_position": "msg/versioned/VehicleLocalPosition.msg",
    "vehicle_attitude": "msg/versioned/VehicleAttitude.msg",
    "vehicle_angular_velocity": "msg/versioned/VehicleAngularVelocity.msg",
    "vehicle_thrust_setpoint": "msg/VehicleThrustSetpoint.msg",
    "vehicle_torque_setpoint": "msg/VehicleTorqueSetpoint.msg",
    "trajectory_setpoint": "msg/versioned/TrajectorySetpoint.msg",
    "register_ext_component_request": "msg/versioned/RegisterExtComponentRequest.msg",
    "register_ext_component_reply": "msg/versioned/RegisterExtComponentReply.msg",
    "unregister_ext_component": "msg/versioned/UnregisterExtComponent.msg",
    "setpoint_config": "msg/versioned/SetpointConfig.msg",
    "setpoint_config_reply": "msg/versioned/SetpointConfigReply.msg",
    "vehicle_control_mode": "msg/VehicleControlMode.msg",
    "arming_check_request": "msg/versioned/ArmingCheckRequest.msg",
    "arming_check_reply": "msg/versioned/ArmingCheckReply.msg",
    "vehicle_status": "msg/versioned/VehicleStatus.msg",
    "vehicle_local_position_groundtruth": "msg/versioned/VehicleLocalPosition.msg",
}

#: Flags after PX4's own for the controller library: strict C99 and IEEE semantics restored
#: against PX4's global ``-fno-signed-zeros -fno-trapping-math -freciprocal-math``.
LIB_COMPILE_OPTIONS = ("-std=c99", "-ffp-contract=off", "-fno-math-errno", "-fsigned-zeros",
                       "-ftrapping-math", "-fno-reciprocal-math")

#: Least rate of the arva_dig_point topic, Hz (it is also published on every new fit): a dig
#: point moves by centimetres between fits; this is the heartbeat that tells the controller
#: the localisation is still running.
DIG_POINT_HZ = 1

#: Age of the latest arva_dig_point, s, beyond which the controller treats the dig point as
#: withdrawn (dig_valid 0: DIG is left for SEEK): three missed heartbeats, so the
#: localisation's work item has stopped or lp_default is starved.  The fit itself may be
#: older (no new sample, e.g. the receiver is silent over the dig point): that does not
#: withdraw it, the library's DIG rules hold through a signal loss.
DIG_POINT_MAX_AGE_S = 3

#: arva_search_status.dig_input: (name, value, meaning), what the controller put in its
#: dig-point input on a tick.
DIG_INPUTS = (
    ("NONE", 0, "no fit of this flight yet: dig_valid 0"),
    ("FIT", 1, "the latest fit of this flight: dig_valid 1"),
    ("STALE", 2, f"withdrawn, no arva_dig_point for more than {DIG_POINT_MAX_AGE_S} s: dig_valid 0"),
)

#: How long the estimates may stay invalid or stale, while the Search mode runs, before the
#: module's arming check says it cannot run (the commander then takes over with its failsafe).
#: The commander polls every 300 ms, so without it one bad poll ended the search; 0.6 s asks
#: for two polls in a row.  Meanwhile the library receives the bad groups as NaN and flies
#: its defined behaviour for them (firmware/CONTROLLER.md, "Invalid input"); the mode is
#: never entered on bad estimates.
ESTIMATOR_HOLD_US = 600_000

#: Depth of the arva_locate_sample queue (the hand-off from the controller's work queue to the
#: localisation's): at the design's ARVA rate, the seconds the lp_default queue may be starved
#: without a sample being lost (a loss is counted, arva_dig_point.samples_missed).
LOCATE_QUEUE_LENGTH = 8

#: The topic of the library's words: one message per ``arva_es_tick`` with the exact input
#: and output structs, so that a flight's ULog can be run through the library again.
TICK_TOPIC = "arva_tick"

#: Depth of the arva_tick queue: PX4's logger copies one message per topic per loop (every
#: 3.5 ms by default), the controller publishes every tick (4 ms at 250 Hz); a queue lets the
#: logger catch up after a late loop instead of losing a tick.
TICK_QUEUE_LENGTH = 16

#: uORB type of each field kind of codegen/layout.py (``real`` is not in the input or output).
UORB_TYPES = {"f32": "float32", "i32": "int32", "u32": "uint32"}


@dataclass(frozen=True)
class TickField:
    """One field of arva_tick: a word of ``arva_es_input_t`` or ``arva_es_output_t``."""

    struct: str        # "input" or "output"
    name: str          # the C member (codegen/layout.py)
    uorb_type: str
    count: int
    doc: str

    @property
    def msg_name(self) -> str:
        """The uORB field: ``in_`` or ``out_`` and the member's name."""
        return ("in_" if self.struct == "input" else "out_") + self.name

    @property
    def declaration(self) -> str:
        return f"{self.uorb_type}{'' if self.count == 1 else f'[{self.count}]'} {self.msg_name}"


#: The words of arva_tick, input then output, from the one layout of the structs.
TICK_FIELDS = tuple(TickField(struct, f.name, UORB_TYPES[f.kind], f.count, f.doc)
                    for struct, fields in (("input", INPUT_FIELDS), ("output", OUTPUT_FIELDS))
                    for f in fields)

#: Logged topics of the module (``etc/logging/logger_topics.txt`` lines: name, interval in ms,
#: 0 every message).  Everything but the tick words is logged whole: the samples and the fits
#: come at the ARVA rate, the status at the ES rate, a few hundred bytes a second together.
#: arva_tick is 141 bytes a message in the log, 35 kB/s at 250 Hz (measured in the SITL check:
#: some 130 MB an hour, a tenth of that check's whole log): the flight profile logs it every
#: TICK_LOG_MS (1.4 kB/s: the words at the ES rate, to read the controller beside the rest of
#: the log), the replay profile every tick, which ``arva-es replay`` needs to run the library
#: again (a lost tick ends what it can check up to the next entry into Search).
TICK_LOG_MS = 100
LOGGED_TOPICS = (("arva_measurement", 0), ("arva_locate_sample", 0), ("arva_dig_point", 0),
                 ("arva_search_status", 0))


def logger_topics(design, full_rate: bool, name: str = DEFAULT_NAME) -> str:
    """The lines of ``etc/logging/logger_topics.txt`` for module ``name``'s topics, with a
    comment: every tick (``full_rate``, the replay profile) or one every :data:`TICK_LOG_MS`.
    PX4's logger reads the file in lines of at most 79 characters (``fgets`` into 80 bytes)."""
    tick_ms = 0 if full_rate else TICK_LOG_MS
    what = ("every tick: replayable by arva-es replay, about 35 kB/s" if full_rate else
            f"one tick every {TICK_LOG_MS} ms: readable, not replayable")
    return (f"# Generated by arva-es for module {name}, config hash {design.config_hash}\n"
            "# the module's topics: name and interval (ms; 0 every message)\n"
            f"# {TICK_TOPIC}: {what}\n"
            + "".join(f"{topic} {ms}\n" for topic, ms in LOGGED_TOPICS + ((TICK_TOPIC, tick_ms),)))


#: arva_dig_point.phase: (name, value, meaning).  0 while the Search mode is not running,
#: otherwise 1 + the library's mission phase (status bits 8..9, codegen/layout.py).
DIG_POINT_PHASES = (
    ("INACTIVE", 0, "the Search mode is not running"),
    ("STRIP", 1 + MODE_STRIP, "no first signal yet, or it stayed lost: strip search over the area"),
    ("SEEK", 1 + MODE_SEEK, "extremum seeking"),
    ("HOLD", 1 + MODE_HOLD, "signal lost: holding the loiter centre"),
    ("DIG", 1 + MODE_DIG, "confident dig point: flying there and hovering above it"),
)

#: Default of ARVA_MIN_HGT: lowest reference height over the take-off point, m.
MIN_HEIGHT_DEFAULT_M = 2.0

#: Suffix of the receiver-simulator module written by ``arva-es px4 --sim-receiver``.
SIM_SUFFIX = "_sim"


class ModuleNameError(InputError):
    """The requested module name cannot be a PX4 module (not a C identifier, a keyword, ...)."""


def validate_module_name(name: str) -> str:
    """Check that ``name`` can be a PX4 module, C function and file name.

    Parameters
    ----------
    name : str
        Requested module name, e.g. ``arva_search``.

    Returns
    -------
    str
        The name, unchanged.

    Raises
    ------
    ModuleNameError
        If it is not a C identifier of lower-case letters, digits and underscores starting
        with a letter, is a C/C++ keyword, or is longer than :data:`MAX_NAME_LENGTH`.
    """
    if not isinstance(name, str) or not re.fullmatch(r"[a-z][a-z0-9_]*", name):
        raise ModuleNameError(
            f"module name {name!r} is not a valid C identifier of the PX4 kind: use lower-case "
            "letters, digits and underscores, starting with a letter (e.g. arva_search)")
    if len(name) > MAX_NAME_LENGTH:
        raise ModuleNameError(f"module name {name!r} is {len(name)} characters long; "
                              f"at most {MAX_NAME_LENGTH} are allowed (PX4 task names)")
    if name in _C_KEYWORDS or keyword.iskeyword(name):
        raise ModuleNameError(f"module name {name!r} is a C/C++ keyword; choose another name")
    return name


def class_name(name: str) -> str:
    """C++ class name of a module: ``arva_search`` -> ``ArvaSearch``."""
    return "".join(part[:1].upper() + part[1:] for part in name.split("_") if part)


def px4_torque_per_unit(design) -> tuple[float, float, float]:
    """Torque (N m) about each body axis that PX4 produces for a normalised torque setpoint of 1.

    :func:`arva_es.design.vehicle.allocator_torque_per_unit` of the design's mixer and rotor
    thrust (a design value: the design's ``binary32_rounding`` check covers it).

    Parameters
    ----------
    design : design.Design

    Returns
    -------
    tuple of float
        ``(roll, pitch, yaw)`` in N m per unit normalised torque.
    """
    return allocator_torque_per_unit(design.mixer, design.limits.rotor_max_n)


@dataclass(frozen=True)
class ModuleSpec:
    """Every value the templates print, computed once from the design."""

    name: str
    class_name: str
    config_hash: str
    config_source: str
    llc_hz: int
    tick_us: int
    es_hz: int
    arva_hz: int
    n_rotors: int
    rotor_max_n: float
    thrust_max_n: float
    hover_thrust_n: float
    torque_scale_nm: tuple[float, float, float]
    torque_max_nm: tuple[float, float, float]
    plane_rpy_rad: tuple[float, float, float]
    plane_origin_m: tuple[float, float, float]
    alpha_max: float
    lib_timeout_s: float
    sig_timeout_default_s: float
    sig_timeout_max_s: float
    rotors: tuple[tuple[float, float, int], ...]
    moment_constant: float
    max_age_us: dict
    plane_tol_rad: float
    plane_tol_m: float
    alpha_tol: float
    alpha_param_min: float
    alpha_param_max: float
    request_id: int
    min_height_default_m: float
    es_omega: float
    supported_px4: str
    px4_commit: str
    messages: dict
    locate_work_hz: int
    locate_period_us: int
    dig_point_hz: int
    dig_point_interval_us: int
    dig_point_max_age_s: int
    dig_point_max_age_us: int
    locate_queue_length: int
    estimator_hold_us: int
    max_ticks_per_sample: int
    idle_hz: int
    idle_us: int
    setpoint_timeout_ms: int
    hold_wait_us: int
    tick_watchdog_us: int
    dig_report_move_m: float
    dig_point_phases: tuple
    dig_inputs: tuple
    status_input_invalid_bit: int
    status_mode_shift: int
    status_mode_mask: int
    tick_fields: tuple
    tick_queue_length: int
    tick_log_ms: int
    config_id: int


def config_id(design) -> int:
    """The first 32 bits of the configuration hash: arva_tick carries it, so a replay knows
    which library flew (the request id of the mode registration is the same number)."""
    return int(design.config_hash[:8], 16) if design.config_hash else 0x41525641


def module_spec(design, name: str = DEFAULT_NAME) -> ModuleSpec:
    """The values of one module folder (see :class:`ModuleSpec`); validates ``name``."""
    validate_module_name(name)
    cfg = design.config
    rates = design.rates
    if 1_000_000 % rates.llc_hz:
        raise ValueError(f"rates.llc_hz = {rates.llc_hz} Hz has no whole-microsecond period; "
                         "PX4 schedules work items in microseconds")
    work_hz = cfg.locate.work_hz
    if 1_000_000 % work_hz:
        raise ValueError(f"locate.work_hz = {work_hz} Hz has no whole-microsecond period; "
                         "PX4 schedules work items in microseconds")
    lib_timeout = design.es.timeout_steps / rates.es_hz
    rotors = tuple((float(x), float(y), int(s)) for (x, y), s in
                   zip(cfg.vehicle.rotor_xy_m, cfg.vehicle.rotor_spin))
    return ModuleSpec(
        name=name, class_name=class_name(name), config_hash=design.config_hash,
        config_source=Path(cfg.source).name if cfg.source else "<string>",
        llc_hz=rates.llc_hz, tick_us=1_000_000 // rates.llc_hz, es_hz=rates.es_hz,
        arva_hz=rates.arva_hz, n_rotors=len(rotors), rotor_max_n=design.limits.rotor_max_n,
        thrust_max_n=len(rotors) * design.limits.rotor_max_n,
        hover_thrust_n=design.limits.hover_thrust_n,
        torque_scale_nm=px4_torque_per_unit(design),
        torque_max_nm=tuple(float(t) for t in design.limits.torque_max_nm),
        plane_rpy_rad=tuple(float(a) for a in cfg.scenario.plane_rpy_rad),
        plane_origin_m=tuple(float(a) for a in design.geometry.plane_origin),
        alpha_max=design.es.alpha_max, lib_timeout_s=lib_timeout,
        sig_timeout_default_s=max(2.0 * lib_timeout, lib_timeout + 5.0),
        sig_timeout_max_s=max(600.0, 2.0 * lib_timeout + 5.0),
        rotors=rotors, moment_constant=cfg.vehicle.moment_constant,
        max_age_us=dict(MAX_AGE_US), plane_tol_rad=PLANE_TOL_RAD, plane_tol_m=PLANE_TOL_M,
        alpha_tol=ALPHA_TOL, alpha_param_min=schema_range("es.alpha_max")[0],
        alpha_param_max=schema_range("es.alpha_max")[1],
        request_id=config_id(design),
        min_height_default_m=MIN_HEIGHT_DEFAULT_M, es_omega=design.es.omega, supported_px4=SUPPORTED_PX4,
        px4_commit=PX4_COMMIT, messages=dict(PX4_MESSAGES), locate_work_hz=work_hz,
        locate_period_us=1_000_000 // work_hz, dig_point_hz=DIG_POINT_HZ,
        dig_point_interval_us=1_000_000 // DIG_POINT_HZ, dig_point_max_age_s=DIG_POINT_MAX_AGE_S,
        dig_point_max_age_us=1_000_000 * DIG_POINT_MAX_AGE_S, locate_queue_length=LOCATE_QUEUE_LENGTH,
        estimator_hold_us=ESTIMATOR_HOLD_US, max_ticks_per_sample=MAX_TICKS_PER_SAMPLE,
        idle_hz=IDLE_HZ, idle_us=1_000_000 // IDLE_HZ, setpoint_timeout_ms=SETPOINT_TIMEOUT_MS,
        hold_wait_us=HOLD_WAIT_US, tick_watchdog_us=TICK_WATCHDOG_US, dig_report_move_m=DIG_REPORT_MOVE_M,
        dig_point_phases=DIG_POINT_PHASES, dig_inputs=DIG_INPUTS,
        status_input_invalid_bit=STATUS_INPUT_INVALID.bit_length() - 1,
        status_mode_shift=STATUS_MODE_SHIFT, status_mode_mask=(1 << STATUS_MODE_BITS) - 1,
        tick_fields=TICK_FIELDS, tick_queue_length=TICK_QUEUE_LENGTH, tick_log_ms=TICK_LOG_MS,
        config_id=config_id(design))


#: The module's gtest (PX4's ``px4_add_unit_gtest``), rendered when test vectors are given.
TEST_TEMPLATES = {
    "ArvaLibraryTest.cpp.j2": "ArvaLibraryTest.cpp",
    "arva_test_vectors.h.j2": "arva_test_vectors.h",
}


def _words(values) -> str:
    """One C initialiser row: the binary32/int32 words of ``values`` as unsigned hex literals."""
    import numpy as np
    words = np.ascontiguousarray(values).view(np.uint32).ravel()
    return ", ".join(f"0x{int(w):08x}u" for w in words)


def _word_names(fields) -> list[str]:
    """Names of a struct's words in order: ``name`` or ``name[i]`` for an array field."""
    return [f.name if f.count == 1 else f"{f.name}[{i}]" for f in fields for i in range(f.count)]


def test_vector_context(vectors) -> dict:
    """The template values of ``arva_test_vectors.h`` from a set of library vectors.

    Parameters
    ----------
    vectors
        An object with ``inputs`` / ``outputs`` (record arrays of the input and output
        structs, one per tick), ``samples`` (``(n, 4)`` float32: NED position, field),
        ``calls`` (work calls until the first publication) and ``estimate`` (the published
        estimate record): ``arva_es.host_sim.controllers.vectors.LibraryVectors``, which the
        command layer computes (codegen does not fly anything).
    """
    from .layout import INPUT_FIELDS, OUTPUT_FIELDS
    from .locate import ESTIMATE_FIELDS
    n_in = sum(f.count for f in INPUT_FIELDS)
    n_out = sum(f.count for f in OUTPUT_FIELDS)
    n_est = sum(f.count for f in ESTIMATE_FIELDS)
    if vectors.inputs.dtype.itemsize != 4 * n_in or vectors.outputs.dtype.itemsize != 4 * n_out \
            or vectors.estimate.dtype.itemsize != 4 * n_est:
        raise ValueError("test vectors do not have the layout of codegen/layout.py")
    return {"ticks": len(vectors.inputs), "input_words": n_in, "output_words": n_out,
            "estimate_words": n_est, "n_samples": len(vectors.samples), "calls": int(vectors.calls),
            "output_names": _word_names(OUTPUT_FIELDS), "estimate_names": _word_names(ESTIMATE_FIELDS),
            "inputs": [_words(r) for r in vectors.inputs], "outputs": [_words(r) for r in vectors.outputs],
            "samples": [_words(r) for r in vectors.samples], "estimate": _words(vectors.estimate)}


#: Template -> output path (``{name}`` is the module name).
TEMPLATES = {
    "CMakeLists.txt.j2": "CMakeLists.txt",
    "Kconfig.j2": "Kconfig",
    "module.yaml.j2": "module.yaml",
    "README.md.j2": "README.md",
    "ArvaMeasurement.msg.j2": "msg/ArvaMeasurement.msg",
    "ArvaLocateSample.msg.j2": "msg/ArvaLocateSample.msg",
    "ArvaDigPoint.msg.j2": "msg/ArvaDigPoint.msg",
    "ArvaSearchStatus.msg.j2": "msg/ArvaSearchStatus.msg",
    "ArvaTick.msg.j2": "msg/ArvaTick.msg",
    "arva_px4_design.h.j2": "arva_px4_design.h",
    "arva_px4_convert.h.j2": "arva_px4_convert.h",
    "arva_px4_convert.c.j2": "arva_px4_convert.c",
    "module.hpp.j2": "{name}.hpp",
    "module.cpp.j2": "{name}.cpp",
    "module_locate.hpp.j2": "{name}_locate.hpp",
    "module_locate.cpp.j2": "{name}_locate.cpp",
}

#: The module's own uORB messages (files under ``msg/``), in the order PX4 lists them.
MESSAGES = tuple(out.split("/", 1)[1] for out in TEMPLATES.values() if out.startswith("msg/"))


def render_module(design, name: str = DEFAULT_NAME, vectors=None) -> dict[str, str]:
    """Render the whole module folder in memory.

    Parameters
    ----------
    design : design.Design
        A computed design; it must pass its checks (``design.ok``).
    name : str
        Module name (validated by :func:`validate_module_name`).
    vectors : optional
        Library test vectors (see :func:`test_vector_context`); given, the folder also holds
        the gtest ``ArvaLibraryTest.cpp`` with ``arva_test_vectors.h``, and ``CMakeLists.txt``
        declares it with ``px4_add_unit_gtest``.

    Returns
    -------
    dict of str to str
        Path relative to the folder -> file text, sorted by path; includes ``lib/*`` (the
        generated controller library).

    Raises
    ------
    ModuleNameError
        If ``name`` is invalid.
    DesignRefused
        If the design fails a check.
    ValueError
        If the design cannot be expressed for PX4.
    """
    spec = module_spec(design, name)
    require_passing(design, "no flight code generated")
    lib = generate_sources(design)
    env = make_environment()
    ctx = {"m": spec, "version": version(), "lib_files": sorted(lib),
           "lib_sources": sorted(f for f in lib if f.endswith(".c")),
           "lib_compile_options": LIB_COMPILE_OPTIONS, "gtest": vectors is not None}
    files = {f"lib/{fname}": text for fname, text in lib.items()}
    templates = dict(TEMPLATES)
    if vectors is not None:
        ctx["v"] = test_vector_context(vectors)
        templates.update(TEST_TEMPLATES)
    for tmpl, out in templates.items():
        files[out.format(name=name)] = env.get_template(tmpl).render(**ctx)
    files["logging/logger_topics.txt"] = logger_topics(design, False, name)
    files["logging/logger_topics_replay.txt"] = logger_topics(design, True, name)
    return dict(sorted(files.items()))


#: Significant digits of the receiver simulator's computed doubles (the transmitter axis, from
#: libm sin/cos): 12 digits sit far above libm's last-bit differences between machines (1e-16)
#: and far below anything the simulated field notices.
SIM_DIGITS = 12


def libm_safe_decimal(x: float) -> str:
    """``x`` to :data:`SIM_DIGITS` significant digits, a C++ double literal.

    The transmitter axis comes from sin/cos, whose last bit differs between libm builds; its
    17-digit ``repr`` would make the generated simulator depend on the machine.
    """
    text = format(float(x), f".{SIM_DIGITS}g")
    return text + ".0" if text.lstrip("-").isdigit() else text


@dataclass(frozen=True)
class SimReceiverSpec:
    """Values of the receiver-simulator module (host_sim's ARVA model, see :mod:`host_sim.arva_sensor`)."""

    name: str
    class_name: str
    period_us: int
    victim_ned: tuple[str, str, str]
    moment_dir_ned: tuple[str, str, str]
    bias_ned: tuple[str, str, str]
    noise_max: str
    seed: int


def sim_receiver_spec(design, name: str = DEFAULT_NAME) -> SimReceiverSpec:
    """The receiver simulator of module ``name``: module ``name + SIM_SUFFIX``, same victim and EMI."""
    sim_name = validate_module_name(name + SIM_SUFFIX)
    rates = design.rates
    if 1_000_000 % rates.arva_hz:
        raise ValueError(f"rates.arva_hz = {rates.arva_hz} Hz has no whole-microsecond period")
    d = lambda v: tuple(repr(float(x)) for x in v)  # noqa: E731 - configuration values: exact
    seed = (int(design.config_hash[:16], 16) if design.config_hash else 0x41525641) | 1
    return SimReceiverSpec(
        name=sim_name, class_name=class_name(sim_name), period_us=1_000_000 // rates.arva_hz,
        victim_ned=d(design.geometry.victim_ned),
        moment_dir_ned=tuple(libm_safe_decimal(x) for x in design.geometry.moment_dir_ned),
        bias_ned=d(design.config.sim.arva_bias), noise_max=repr(float(design.config.sim.arva_noise_max)),
        seed=seed)


#: Receiver-simulator template -> output path (``{name}`` is the simulator's module name).
SIM_TEMPLATES = {
    "sim/CMakeLists.txt.j2": "CMakeLists.txt",
    "sim/Kconfig.j2": "Kconfig",
    "sim/module.cpp.j2": "{name}.cpp",
}


def render_sim_receiver(design, name: str = DEFAULT_NAME) -> dict[str, str]:
    """Render the receiver-simulator module folder of module ``name`` in memory (path -> text)."""
    spec, sim = module_spec(design, name), sim_receiver_spec(design, name)
    require_passing(design, "no flight code generated")
    env = make_environment()
    return dict(sorted((out.format(name=sim.name),
                        env.get_template(tmpl).render(m=spec, s=sim, version=version()))
                       for tmpl, out in SIM_TEMPLATES.items()))


def write_module(design, out_dir: str | Path, name: str = DEFAULT_NAME, vectors=None) -> list[Path]:
    """Write the module folder atomically: rendered into a temporary folder, then moved.

    An existing ``out_dir`` is replaced only once the new folder is complete; on any error
    the previous content is left as it was and no partial folder remains.

    Parameters
    ----------
    design : design.Design
    out_dir : str or Path
        The module folder to create or replace (e.g. ``PX4-Autopilot/src/modules/arva_search``).
    name : str
        Module name.
    vectors : optional
        Library test vectors for the module's gtest (:func:`render_module`).

    Returns
    -------
    list of Path
        The written files, sorted.
    """
    check_output_dir(out_dir)
    return sorted(replace_folder(out_dir, render_module(design, name, vectors), keep_foreign=False))


def write_sim_receiver(design, out_dir: str | Path, name: str = DEFAULT_NAME) -> list[Path]:
    """Write the receiver-simulator folder of module ``name`` atomically (as :func:`write_module`)."""
    check_output_dir(out_dir)
    return sorted(replace_folder(out_dir, render_sim_receiver(design, name), keep_foreign=False))
