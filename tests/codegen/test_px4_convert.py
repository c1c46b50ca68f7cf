"""The PX4 glue conversions (arva_px4_convert.c), compiled on the host and called through cffi.

Hand-computed cases: quaternion <-> ZYX angles, NaN/stale handling of the estimate, thrust and
torque normalisation with saturation, the trajectory setpoint, the mode supervisor and the
dig-point input (latest fit of this flight, withdrawn when the localisation stops publishing).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from arva_es.codegen import px4
from arva_es.build_cache import cached_build, compile_cffi, digest, load_extension
from arva_es.codegen.toolchain import compile_object
from arva_es.design.geometry import rotation_from_rpy
from tests.conftest import require_module, require_tool

CDEF = """
typedef struct { uint64_t lpos_timestamp_us; int xy_valid, z_valid, v_xy_valid, v_z_valid;
  float x, y, z, vx, vy, vz; float delta_xy[2]; uint8_t xy_reset_counter; float delta_z;
  uint8_t z_reset_counter; uint64_t att_timestamp_us; float q[4];
  uint64_t rates_timestamp_us; float xyz[3]; } arva_px4_estimate_t;
typedef struct { float pos_ned_m[3]; float vel_ned_mps[3]; float euler_rad[3];
  float rates_body_rps[3]; uint32_t xy_reset_counter; float delta_xy_m[2]; uint32_t z_reset_counter;
  float delta_z_m; } arva_px4_state_t;
typedef struct { uint64_t local_position_us; uint64_t attitude_us; uint64_t rates_us; } arva_px4_max_age_t;
typedef struct { float position[3]; float velocity[3]; float acceleration[3]; float jerk[3];
  float yaw; float yawspeed; } arva_px4_trajectory_t;
typedef enum { ARVA_PX4_IDLE = 0, ARVA_PX4_START = 1, ARVA_PX4_RUN = 2, ARVA_PX4_STOP = 3 } arva_px4_action_t;
typedef struct { int active; } arva_px4_supervisor_t;
int arva_px4_is_fresh(uint64_t now_us, uint64_t stamp_us, uint64_t max_age_us);
uint32_t arva_px4_quat_to_euler(const float q[4], float euler[3]);
void arva_px4_euler_to_quat(const float euler[3], float q[4]);
uint32_t arva_px4_convert_estimate(const arva_px4_estimate_t *est, uint64_t now_us,
                                   const arva_px4_max_age_t *max_age, arva_px4_state_t *out);
uint32_t arva_px4_thrust_normalise(float thrust_n, float fallback_n, float thrust_max_n, float xyz[3]);
uint32_t arva_px4_torque_normalise(const float torque_nm[3], const float scale_nm[3], float xyz[3]);
void arva_px4_reference_feedforward(const float vel_plane[3], const float acc_plane[3],
                                    const float plane_x_ned[3], const float plane_y_ned[3],
                                    const float plane_z_ned[3], float vel_ned[3], float acc_ned[3]);
uint32_t arva_px4_trajectory_reference(const float ref_ned_m[3], const float vel_ned[3],
                                       const float acc_ned[3], float yaw_rad, float z_max_ned_m,
                                       arva_px4_trajectory_t *out);
int arva_px4_params_match(const float plane_rpy_rad[3], const float plane_origin_m[3], float alpha_max,
                          const float compiled_rpy_rad[3], const float compiled_origin_m[3],
                          float compiled_alpha_max, float tol_rad, float tol_m, float tol_alpha);
arva_px4_action_t arva_px4_supervise(arva_px4_supervisor_t *sup, int mode_selected, int armed);
typedef struct { int bad; uint64_t bad_since_us; } arva_px4_estimator_gate_t;
int arva_px4_estimator_gate(arva_px4_estimator_gate_t *gate, uint32_t convert_flags, int active,
                            uint64_t now_us, uint64_t hold_us);
typedef struct { uint64_t timestamp_us; int valid; unsigned flight; uint32_t cycle; float dig_plane[2];
  float confidence_radius; float depth; } arva_px4_dig_point_t;
typedef struct { int32_t dig_valid; float dig_plane_m[2]; float dig_radius_m; float dig_depth_m; uint32_t cycle; }
  arva_px4_dig_input_t;
uint32_t arva_px4_dig_input(const arva_px4_dig_point_t *dp, unsigned flight, uint64_t now_us,
                            uint64_t max_age_us, arva_px4_dig_input_t *out);
typedef struct { uint64_t next_us; uint32_t skipped; } arva_px4_pacer_t;
int arva_px4_local_to_global(double ref_lat_deg, double ref_lon_deg, double x_m, double y_m,
                             double *lat_deg, double *lon_deg);
uint32_t arva_px4_pace(arva_px4_pacer_t *pacer, uint64_t sample_us, uint32_t period_us,
                       uint32_t max_ticks);
"""

BAD_POSITION, BAD_VELOCITY, BAD_ATTITUDE, BAD_RATES = 1, 2, 4, 8
SATURATED, NONFINITE, HEIGHT_LIMITED = 16, 32, 64


@pytest.fixture(scope="module")
def module_files(paper_design):
    return px4.render_module(paper_design)


@pytest.fixture(scope="module")
def conv(module_files, tmp_path_factory):
    """(ffi, lib) of arva_px4_convert.c built with the project's C flags, cached by content."""
    require_tool("gcc")
    require_module("cffi")

    src = tmp_path_factory.mktemp("px4conv")
    for name in ("arva_px4_convert.c", "arva_px4_convert.h"):
        (src / name).write_text(module_files[name])
    obj = compile_object(src / "arva_px4_convert.c", extra_flags=["-fPIC"])
    key = digest(obj.read_bytes(), CDEF, length=16)
    mod_name = f"_arva_px4_convert_{key}"
    folder = cached_build("cffi", mod_name, lambda d: compile_cffi(
        d, mod_name, CDEF, '#include "arva_px4_convert.h"', include_dirs=[str(src)],
        extra_objects=[str(obj)], libraries=["m"]))
    mod = load_extension(folder, mod_name)
    return mod.ffi, mod.lib


def f3(ffi, values):
    return ffi.new("float[]", [float(v) for v in values])


def quat_to_euler(ffi, lib, q):
    e = ffi.new("float[3]")
    flags = lib.arva_px4_quat_to_euler(f3(ffi, q), e)
    return flags, np.array(list(e))


def quat_matrix(q):
    """Rotation matrix of a Hamilton quaternion (w, x, y, z), body to NED."""
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


@pytest.mark.parametrize("q, expected", [
    ((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
    ((math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)), (0.0, 0.0, math.pi / 2)),
    ((math.cos(math.pi / 12), math.sin(math.pi / 12), 0.0, 0.0), (math.pi / 6, 0.0, 0.0)),
    ((math.cos(-math.pi / 8), 0.0, math.sin(-math.pi / 8), 0.0), (0.0, -math.pi / 4, 0.0)),
    ((0.0, 0.0, 0.0, 1.0), (0.0, 0.0, math.pi)),          # 180 deg yaw: atan2(0+, -1) = pi
    ((2.0, 0.0, 0.0, 0.0), None),                          # |q| = 2: rejected
])
def test_quaternion_to_zyx_hand_cases(conv, q, expected):
    ffi, lib = conv
    flags, e = quat_to_euler(ffi, lib, q)
    if expected is None:
        assert flags == BAD_ATTITUDE and np.all(np.isnan(e))
    else:
        assert flags == 0
        np.testing.assert_allclose(e, expected, atol=2e-7)


def test_quaternion_of_known_angles_matches_zyx_matrix(conv):
    """q -> angles reproduces iR_b = Rz(yaw) Ry(pitch) Rx(roll) of design.geometry."""
    ffi, lib = conv
    rng = np.random.default_rng(3)
    for _ in range(200):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        flags, e = quat_to_euler(ffi, lib, q)
        assert flags == 0
        np.testing.assert_allclose(rotation_from_rpy(e), quat_matrix(q), atol=3e-6)
        assert -math.pi / 2 <= e[1] <= math.pi / 2


def test_euler_to_quaternion_and_back(conv):
    ffi, lib = conv
    q = ffi.new("float[4]")
    for rpy in [(0.1, -0.2, 0.3), (-2.5, 1.2, -3.0), (0.0, 0.0, -math.pi + 1e-3), (3.0, -1.5, 2.0)]:
        lib.arva_px4_euler_to_quat(f3(ffi, rpy), q)
        qn = np.array(list(q))
        assert qn[0] >= 0.0 and abs(np.linalg.norm(qn) - 1.0) < 1e-6
        np.testing.assert_allclose(quat_matrix(qn), rotation_from_rpy(rpy), atol=2e-6)
        flags, e = quat_to_euler(ffi, lib, qn)
        assert flags == 0
        np.testing.assert_allclose(e, rpy, atol=2e-5)
    # hand case: roll 90 deg -> q = (cos 45, sin 45, 0, 0)
    lib.arva_px4_euler_to_quat(f3(ffi, (math.pi / 2, 0, 0)), q)
    np.testing.assert_allclose(list(q), [math.sqrt(0.5), math.sqrt(0.5), 0, 0], atol=1e-7)


def test_quaternion_normalised_and_rejected(conv):
    ffi, lib = conv
    q = np.array([math.cos(0.2), 0.0, 0.0, math.sin(0.2)])
    flags, e = quat_to_euler(ffi, lib, q * 1.005)    # within the 1 % tolerance: normalised
    assert flags == 0 and abs(e[2] - 0.4) < 1e-6
    for bad in (q * 1.05, (0, 0, 0, 0), (float("nan"), 0, 0, 1), (float("inf"), 0, 0, 0)):
        flags, e = quat_to_euler(ffi, lib, bad)
        assert flags == BAD_ATTITUDE and np.all(np.isnan(e))


def make_estimate(ffi, now=1_000_000):
    est = ffi.new("arva_px4_estimate_t *")
    est.lpos_timestamp_us = est.att_timestamp_us = est.rates_timestamp_us = now - 1000
    est.xy_valid = est.z_valid = est.v_xy_valid = est.v_z_valid = 1
    est.x, est.y, est.z = 1.0, -2.0, -6.0
    est.vx, est.vy, est.vz = 0.5, 0.25, -0.125
    est.q = [math.cos(0.25), 0.0, 0.0, math.sin(0.25)]  # yaw 0.5 rad
    est.xyz = [0.01, -0.02, 0.03]
    return est


def convert(ffi, lib, est, now=1_000_000):
    age = ffi.new("arva_px4_max_age_t *", {"local_position_us": 100_000, "attitude_us": 50_000,
                                          "rates_us": 20_000})
    out = ffi.new("arva_px4_state_t *")
    flags = lib.arva_px4_convert_estimate(est, now, age, out)
    return flags, out


def test_estimate_conversion_valid(conv):
    ffi, lib = conv
    flags, out = convert(ffi, lib, make_estimate(ffi))
    assert flags == 0
    assert list(out.pos_ned_m) == [1.0, -2.0, -6.0]
    assert (out.xy_reset_counter, out.z_reset_counter) == (0, 0)
    assert list(out.vel_ned_mps) == [0.5, 0.25, -0.125]
    np.testing.assert_allclose(list(out.euler_rad), [0, 0, 0.5], atol=1e-6)
    np.testing.assert_allclose(list(out.rates_body_rps), [0.01, -0.02, 0.03], rtol=1e-7)


def test_reset_words_pass_through_whatever_the_validity(conv):
    """PX4's 8-bit counters widened, the deltas as they are (NaN too: the library refuses it)."""
    ffi, lib = conv
    est = make_estimate(ffi)
    est.xy_reset_counter, est.z_reset_counter = 255, 3
    est.delta_xy, est.delta_z = [1.5, -2.25], float("nan")
    est.xy_valid = 0
    flags, out = convert(ffi, lib, est)
    assert flags == BAD_POSITION and np.all(np.isnan(list(out.pos_ned_m)))
    assert (out.xy_reset_counter, out.z_reset_counter) == (255, 3)
    assert list(out.delta_xy_m) == [1.5, -2.25] and math.isnan(out.delta_z_m)


@pytest.mark.parametrize("field, value, bit, nan_group", [
    ("xy_valid", 0, BAD_POSITION, "pos_ned_m"),
    ("z_valid", 0, BAD_POSITION, "pos_ned_m"),
    ("v_xy_valid", 0, BAD_VELOCITY, "vel_ned_mps"),
    ("v_z_valid", 0, BAD_VELOCITY, "vel_ned_mps"),
    ("z", float("nan"), BAD_POSITION, "pos_ned_m"),
    ("vy", float("inf"), BAD_VELOCITY, "vel_ned_mps"),
    ("lpos_timestamp_us", 1_000_000 - 100_001, BAD_POSITION | BAD_VELOCITY, "pos_ned_m"),
    ("lpos_timestamp_us", 0, BAD_POSITION | BAD_VELOCITY, "vel_ned_mps"),
    ("att_timestamp_us", 1_000_000 - 50_001, BAD_ATTITUDE, "euler_rad"),
    ("rates_timestamp_us", 1_000_000 - 20_001, BAD_RATES, "rates_body_rps"),
])
def test_estimate_conversion_invalid_groups_become_nan(conv, field, value, bit, nan_group):
    ffi, lib = conv
    est = make_estimate(ffi)
    setattr(est, field, value)
    flags, out = convert(ffi, lib, est)
    assert flags == bit
    assert all(math.isnan(v) for v in getattr(out, nan_group))
    for group, g_bit in (("pos_ned_m", BAD_POSITION), ("vel_ned_mps", BAD_VELOCITY),
                         ("euler_rad", BAD_ATTITUDE), ("rates_body_rps", BAD_RATES)):
        if not bit & g_bit:
            assert all(math.isfinite(v) for v in getattr(out, group)), group


def test_freshness_limits(conv):
    _, lib = conv
    assert lib.arva_px4_is_fresh(1000, 1000, 0) == 1
    assert lib.arva_px4_is_fresh(1100, 1000, 100) == 1
    assert lib.arva_px4_is_fresh(1101, 1000, 100) == 0
    assert lib.arva_px4_is_fresh(1000, 0, 10**12) == 0         # never received
    assert lib.arva_px4_is_fresh(1000, 1050, 100) == 1         # stamped slightly ahead
    assert lib.arva_px4_is_fresh(1000, 1200, 100) == 0


DIG_INPUT = {name: value for name, value, _ in px4.DIG_INPUTS}


def dig_input(conv, now, flight=3, **fields):
    """arva_px4_dig_input of one arva_dig_point (a fit of flight 3, 1 s old by default)."""
    ffi, lib = conv
    dp = ffi.new("arva_px4_dig_point_t *", {"timestamp_us": 9_000_000, "valid": 1, "flight": 3, "cycle": 17,
                                            "dig_plane": [12.5, -3.25], "confidence_radius": 0.21, "depth": 13.5,
                                            **fields})
    out = ffi.new("arva_px4_dig_input_t *", {"dig_valid": 7, "dig_plane_m": [1.0, 2.0], "dig_radius_m": 3.0})
    source = lib.arva_px4_dig_input(dp, flight, now, px4.DIG_POINT_MAX_AGE_S * 1_000_000, out)
    return source, out


def test_dig_input_is_the_latest_fit_of_this_flight(conv):
    source, out = dig_input(conv, 10_000_000)
    assert source == DIG_INPUT["FIT"]
    assert (out.dig_valid, list(out.dig_plane_m), out.dig_radius_m, out.dig_depth_m, out.cycle) == (
        1, [12.5, -3.25], np.float32(0.21), np.float32(13.5), 17)
    # copied as it is: the controller refuses a non-finite or unconfident fit itself
    source, out = dig_input(conv, 10_000_000, dig_plane=[float("nan"), 1.0], confidence_radius=1e30)
    assert source == DIG_INPUT["FIT"] and out.dig_valid == 1 and math.isnan(out.dig_plane_m[0])
    assert out.dig_radius_m == np.float32(1e30)


@pytest.mark.parametrize("now, fields, flight, expected", [
    (10_000_000, {"valid": 0}, 3, "NONE"),                   # the localisation has no fit yet
    (10_000_000, {}, 4, "NONE"),                             # a fit of the last flight
    (10_000_000, {"timestamp_us": 0}, 3, "NONE"),            # nothing received
    (9_000_000 + 3_000_000, {}, 3, "FIT"),                   # exactly the age limit
    (9_000_000 + 3_000_001, {}, 3, "STALE"),                 # the localisation stopped publishing
    (9_000_000 + 3_000_001, {}, 4, "STALE"),                 # stale is stale, whichever flight
    (60_000_000, {"valid": 0}, 3, "STALE"),
])
def test_dig_input_withdrawn(conv, now, fields, flight, expected):
    source, out = dig_input(conv, now, flight, **fields)
    assert source == DIG_INPUT[expected]
    if expected != "FIT":
        assert out.dig_valid == 0 and out.cycle == 0
        assert all(math.isnan(v) for v in (out.dig_plane_m[0], out.dig_plane_m[1], out.dig_radius_m,
                                           out.dig_depth_m))


def test_thrust_normalisation(conv, paper_design):
    ffi, lib = conv
    t_max = 4 * paper_design.limits.rotor_max_n  # 28.2656 N
    hover = paper_design.limits.hover_thrust_n   # 14.715 N
    xyz = ffi.new("float[3]")
    assert lib.arva_px4_thrust_normalise(hover, hover, t_max, xyz) == 0
    assert list(xyz)[:2] == [0.0, 0.0]
    assert xyz[2] == pytest.approx(-14.715 / 28.2656, rel=1e-6)   # -0.52060...
    assert lib.arva_px4_thrust_normalise(t_max, hover, t_max, xyz) == 0 and xyz[2] == -1.0
    assert lib.arva_px4_thrust_normalise(40.0, hover, t_max, xyz) == SATURATED and xyz[2] == -1.0
    assert lib.arva_px4_thrust_normalise(-3.0, hover, t_max, xyz) == SATURATED and xyz[2] == 0.0
    assert lib.arva_px4_thrust_normalise(float("nan"), hover, t_max, xyz) == NONFINITE
    assert xyz[2] == pytest.approx(-hover / t_max, rel=1e-6)


def test_torque_normalisation(conv):
    ffi, lib = conv
    scale = f3(ffi, (2.0, 2.0, 1.0))
    xyz = ffi.new("float[3]")
    assert lib.arva_px4_torque_normalise(f3(ffi, (1.0, -0.5, 0.25)), scale, xyz) == 0
    assert list(xyz) == [0.5, -0.25, 0.25]
    assert lib.arva_px4_torque_normalise(f3(ffi, (5.0, -4.5, 0.0)), scale, xyz) == SATURATED
    assert list(xyz) == [1.0, -1.0, 0.0]
    flags = lib.arva_px4_torque_normalise(f3(ffi, (float("nan"), 0.5, float("-inf"))), scale, xyz)
    assert flags == NONFINITE and list(xyz) == [0.0, 0.25, 0.0]


def test_torque_scale_is_pseudo_inverse_consistent(paper_design):
    """1/scale is the torque PX4's normalised pseudo-inverse yields per unit setpoint."""
    d = paper_design
    b = d.mixer * d.limits.rotor_max_n
    p = np.linalg.pinv(b[[1, 2, 3, 0]])
    s = px4.px4_torque_per_unit(d)
    # roll/pitch share one scale: the larger column norm over sqrt(n/2)
    rp = math.sqrt(max(p[:, 0] @ p[:, 0], p[:, 1] @ p[:, 1]) / 2.0)
    assert s[0] == s[1] == pytest.approx(1.0 / rp)
    assert s[2] == pytest.approx(1.0 / p[:, 2].max())
    # the controller's own limits stay inside PX4's normalised range
    assert all(t < sc for t, sc in zip(d.limits.torque_max_nm, s))


def test_trajectory_reference(conv):
    ffi, lib = conv
    out = ffi.new("arva_px4_trajectory_t *")
    flags = lib.arva_px4_trajectory_reference(f3(ffi, (3.0, -4.0, -6.5)), f3(ffi, (1.0, 2.0, 0.5)),
                                              f3(ffi, (-0.5, 0.25, 0.125)), 0.0, math.nan, out)
    assert flags == 0
    assert list(out.position) == [3.0, -4.0, -6.5] and out.yaw == 0.0
    assert list(out.velocity) == [1.0, 2.0, 0.5] and list(out.acceleration) == [-0.5, 0.25, 0.125]
    assert all(math.isnan(v) for v in out.jerk) and math.isnan(out.yawspeed)


@pytest.mark.parametrize("z, vz, az, expected", [
    (-6.5, 0.5, 0.1, (-6.5, 0.5, 0.1, 0)),                 # above the limit: untouched
    (-2.0, -0.3, -0.1, (-2.0, -0.3, -0.1, 0)),             # exactly at the limit: untouched
    (-1.0, 0.5, 0.2, (-2.0, 0.0, 0.0, HEIGHT_LIMITED)),    # below, moving down: held, no descent
    (-1.0, -0.5, -0.2, (-2.0, -0.5, -0.2, HEIGHT_LIMITED)),  # below, climbing: climb kept
])
def test_trajectory_reference_minimum_height(conv, z, vz, az, expected):
    ffi, lib = conv
    out = ffi.new("arva_px4_trajectory_t *")
    flags = lib.arva_px4_trajectory_reference(f3(ffi, (0.0, 0.0, z)), f3(ffi, (0.0, 0.0, vz)),
                                              f3(ffi, (0.0, 0.0, az)), 0.0, -2.0, out)
    assert (out.position[2], out.velocity[2], out.acceleration[2], flags) == pytest.approx(expected)


def test_trajectory_reference_nonfinite_feedforward_is_zero(conv):
    ffi, lib = conv
    out = ffi.new("arva_px4_trajectory_t *")
    flags = lib.arva_px4_trajectory_reference(f3(ffi, (1.0, 1.0, -5.0)), f3(ffi, (math.nan, 1.0, 0.0)),
                                              f3(ffi, (0.0, math.inf, 0.0)), 0.0, -2.0, out)
    assert flags == NONFINITE and list(out.velocity) == [0.0, 0.0, 0.0]   # per axis
    assert list(out.acceleration) == [0.0, 0.0, 0.0]


@pytest.mark.slow
def test_feedforward_is_the_motion_of_the_reference(conv, paper_design):
    """trajectory_setpoint's velocity and acceleration are the motion of its position: the
    shaper integrates pos += Ts vel (after vel += Ts acc), so the finite differences of the
    recorded reference equal the next tick's feed-forward up to binary32 rounding."""
    from arva_es.host_sim.loops.closed_loop import simulate
    from arva_es.host_sim.controllers.sil import SILController

    ffi, lib = conv
    d = paper_design
    r_p = np.asarray(d.geometry.plane_rotation, dtype=float)
    ex, ey, ez = f3(ffi, r_p[:, 0]), f3(ffi, r_p[:, 1]), f3(ffi, r_p[:, 2])
    ctrl = SILController(d)
    rec = []

    def on_tick(k, inp, out):
        s = ctrl.state()
        rec.append((np.array(s["sh_vel"], np.float32), np.array(s["sh_acc"], np.float32),
                    np.array(out["ref_ned_m"], float)))

    simulate(d, ctrl, 60.0, seed=1, on_tick=on_tick)
    dt = 1.0 / d.rates.llc_hz
    vel, acc = ffi.new("float[3]"), ffi.new("float[3]")
    v_ff, a_ff = [], []
    for sv, sa, _ in rec:
        lib.arva_px4_reference_feedforward(f3(ffi, sv), f3(ffi, sa), ex, ey, ez, vel, acc)
        v_ff.append(list(vel))
        a_ff.append(list(acc))
    v_ff, a_ff = np.array(v_ff), np.array(a_ff)
    ref = np.array([r for _, _, r in rec])
    assert np.max(np.linalg.norm(v_ff, axis=1)) > 0.5 * d.config.vehicle.v_max_mps   # it moves
    # rounding: two binary32 positions (and the NED conversion) per difference, over dt
    pos_ulp = float(np.spacing(np.float32(np.max(np.abs(ref)))))
    np.testing.assert_allclose((ref[1:] - ref[:-1]) / dt, v_ff[1:], atol=8 * pos_ulp / dt)
    # where the speed limit clips the integrated velocity, sh_acc is the commanded, not the
    # realised, acceleration: compare on the ticks the limit leaves alone
    vel_ulp = float(np.spacing(np.float32(np.max(np.abs(v_ff)))))
    free = np.linalg.norm(v_ff, axis=1) < d.config.vehicle.v_max_mps * (1.0 - 1e-4)
    free = free[1:] & free[:-1]
    assert free.mean() > 0.9
    np.testing.assert_allclose(((v_ff[1:] - v_ff[:-1]) / dt)[free], a_ff[1:][free],
                               atol=8 * vel_ulp / dt)


def test_verification_parameters_match(conv):
    ffi, lib = conv
    rpy, org = (0.0, 0.6162, 0.7854), (0.0, 0.0, -6.1268)

    def match(p_rpy, p_org, alpha):
        return lib.arva_px4_params_match(f3(ffi, p_rpy), f3(ffi, p_org), alpha, f3(ffi, rpy),
                                         f3(ffi, org), 20.0, 1e-4, 1e-3, 1e-4)

    assert match(rpy, org, 20.0) == 1
    assert match((0.0, 0.6162 + 5e-5, 0.7854), org, 20.0) == 1
    assert match((0.0, 0.6172, 0.7854), org, 20.0) == 0
    assert match(rpy, (0.0, 0.0, -6.0), 20.0) == 0
    assert match(rpy, org, 10.0) == 0
    assert match(rpy, (float("nan"), 0.0, -6.1268), 20.0) == 0


def test_supervisor_transitions(conv):
    ffi, lib = conv
    sup = ffi.new("arva_px4_supervisor_t *")
    seq = [((0, 1), lib.ARVA_PX4_IDLE), ((1, 0), lib.ARVA_PX4_IDLE), ((1, 1), lib.ARVA_PX4_START),
           ((1, 1), lib.ARVA_PX4_RUN), ((1, 0), lib.ARVA_PX4_STOP),   # disarmed
           ((1, 1), lib.ARVA_PX4_START), ((0, 1), lib.ARVA_PX4_STOP),  # mode left
           ((0, 1), lib.ARVA_PX4_IDLE)]
    for (selected, armed), want in seq:
        assert lib.arva_px4_supervise(sup, selected, armed) == want


HOLD_US = 600_000


@pytest.mark.parametrize("active", [0, 1])
def test_estimator_gate_rides_through_a_short_transient_only_in_the_mode(conv, active):
    """Good estimates: the mode may run.  Bad ones: entering is refused at once; in the mode a
    stretch shorter than the hold is ridden through and a longer one ends the mode; good
    estimates again clear the stretch."""
    ffi, lib = conv
    gate = ffi.new("arva_px4_estimator_gate_t *")
    t0 = 10_000_000
    assert lib.arva_px4_estimator_gate(gate, 0, active, t0, HOLD_US) == 1
    assert lib.arva_px4_estimator_gate(gate, BAD_POSITION, active, t0 + 4000, HOLD_US) == active
    assert lib.arva_px4_estimator_gate(gate, BAD_POSITION | BAD_VELOCITY, active, t0 + 4000 + HOLD_US - 1,
                                       HOLD_US) == active
    assert lib.arva_px4_estimator_gate(gate, BAD_RATES, active, t0 + 4000 + HOLD_US, HOLD_US) == 0
    assert lib.arva_px4_estimator_gate(gate, 0, active, t0 + 2 * HOLD_US, HOLD_US) == 1
    assert gate.bad == 0
    # a new stretch counts from its own start
    assert lib.arva_px4_estimator_gate(gate, BAD_ATTITUDE, active, t0 + 3 * HOLD_US, HOLD_US) == active
    assert lib.arva_px4_estimator_gate(gate, BAD_ATTITUDE, active, t0 + 3 * HOLD_US + HOLD_US // 2,
                                       HOLD_US) == active


def test_estimator_gate_at_time_zero_and_a_clock_going_back(conv):
    """A stretch may start at t = 0; a clock that goes back is no time elapsed (no wrap)."""
    ffi, lib = conv
    gate = ffi.new("arva_px4_estimator_gate_t *")
    assert lib.arva_px4_estimator_gate(gate, BAD_POSITION, 1, 0, HOLD_US) == 1
    assert lib.arva_px4_estimator_gate(gate, BAD_POSITION, 1, HOLD_US - 1, HOLD_US) == 1
    assert lib.arva_px4_estimator_gate(gate, BAD_POSITION, 1, HOLD_US, HOLD_US) == 0
    gate = ffi.new("arva_px4_estimator_gate_t *")
    assert lib.arva_px4_estimator_gate(gate, BAD_POSITION, 1, 5_000_000, HOLD_US) == 1
    assert lib.arva_px4_estimator_gate(gate, BAD_POSITION, 1, 4_000_000, HOLD_US) == 1


def test_module_rides_through_transients_and_refuses_arming_into_search(module_files):
    cpp = module_files["arva_search.cpp"]
    assert "arva_px4_estimator_gate(&_estimator_gate, _last_convert_flags" in cpp
    assert "reply.mode_req_prevent_arming = true;" in cpp
    assert f"#define ARVA_PX4_ESTIMATOR_HOLD_US {HOLD_US}u" in module_files["arva_px4_design.h"]


def _pace(ffi, lib, stamps, max_ticks, period=4000):
    pacer = ffi.new("arva_px4_pacer_t *")
    ticks = [lib.arva_px4_pace(pacer, t, period, max_ticks) for t in stamps]
    return ticks, pacer


def test_pace_gyro_at_the_design_rate_ticks_once_a_sample(conv):
    ffi, lib = conv
    t0 = 10_000_000
    ticks, pacer = _pace(ffi, lib, [t0 + 4000 * k for k in range(1000)], 1)
    assert ticks == [1] * 1000 and pacer.skipped == 0 and pacer.next_us == t0 + 4000 * 1000


def test_pace_faster_gyro_keeps_the_average_rate(conv):
    """400 Hz samples: 250 ticks a second, each on the first sample in its slot."""
    ffi, lib = conv
    t0 = 2_500
    stamps = [t0 + 2500 * k for k in range(400)]
    ticks, pacer = _pace(ffi, lib, stamps, 1)
    assert sum(ticks) == 250 and pacer.skipped == 0
    ticked = [t for t, n in zip(stamps, ticks) if n]
    slots = [t0 + 4000 * k for k in range(250)]
    lateness = [t - s for t, s in zip(ticked, slots)]
    assert min(lateness) == 0 and max(lateness) < 2500     # never early, less than a sample late


def test_pace_position_at_100_hz_runs_the_slots_since_the_last_sample(conv):
    ffi, lib = conv
    stamps = [1_000_000 + 10_000 * k for k in range(100)]
    ticks, pacer = _pace(ffi, lib, stamps, 8)
    assert ticks[0] == 1 and set(ticks[1:]) == {2, 3} and sum(ticks) == 1 + (stamps[-1] - stamps[0]) // 4000
    assert pacer.skipped == 0


def test_pace_gap_skips_instead_of_bursting(conv):
    ffi, lib = conv
    # a 50 ms gap in the gyro: the late sample ticks its slot (56 ms), the 11 before it passed
    # over (12-52 ms) are skipped, and the grid goes on at 60 ms
    ticks, pacer = _pace(ffi, lib, [4000, 8000, 58_000, 62_000], 1)
    assert ticks == [1, 1, 1, 1] and pacer.skipped == 11 and pacer.next_us == 64_000
    # reference only: at most 8 on one sample
    ticks, pacer = _pace(ffi, lib, [4000, 4000 + 20 * 4000], 8)
    assert ticks == [1, 8] and pacer.skipped == 12


def test_pace_repeated_early_and_zero_stamps_tick_nothing(conv):
    ffi, lib = conv
    ticks, pacer = _pace(ffi, lib, [0, 8000, 8000, 9000, 11_999, 12_000, 5_000], 1)
    assert ticks == [0, 1, 0, 0, 0, 1, 0] and pacer.skipped == 0
    pacer = ffi.new("arva_px4_pacer_t *")
    assert lib.arva_px4_pace(pacer, 8000, 0, 1) == 0 and pacer.next_us == 0   # no period
    pacer.skipped = 0xFFFFFFFE                                                  # saturates
    assert lib.arva_px4_pace(pacer, 4000, 4000, 1) == 1
    assert lib.arva_px4_pace(pacer, 4000 + 4000 * 100, 4000, 1) == 1 and pacer.skipped == 0xFFFFFFFF


EARTH_M = 6371000.0


def _project(lat0, lon0, lat, lon):
    """The forward azimuthal equidistant projection (north, east m of the reference): the
    direction PX4 builds vehicle_local_position with, written from the textbook formula."""
    p0, p, dl = np.radians(lat0), np.radians(lat), np.radians(lon - lon0)
    cos_c = np.clip(np.sin(p0) * np.sin(p) + np.cos(p0) * np.cos(p) * np.cos(dl), -1.0, 1.0)
    c = np.arccos(cos_c)
    k = np.where(c > 0, c / np.sin(np.where(c > 0, c, 1.0)), 1.0)
    x = k * (np.cos(p0) * np.sin(p) - np.sin(p0) * np.cos(p) * np.cos(dl)) * EARTH_M
    y = k * np.cos(p) * np.sin(dl) * EARTH_M
    return x, y


def _to_global(ffi, lib, lat0, lon0, x, y):
    lat, lon = ffi.new("double *"), ffi.new("double *")
    ok = lib.arva_px4_local_to_global(lat0, lon0, x, y, lat, lon)
    return ok, lat[0], lon[0]


def test_local_to_global_inverts_the_local_frame_projection(conv):
    """Round trip through the forward projection within a millimetre, up to 20 km out."""
    ffi, lib = conv
    rng = np.random.default_rng(7)
    for _ in range(300):
        lat0, lon0 = rng.uniform(-85, 85), rng.uniform(-180, 180)
        x, y = rng.uniform(-20_000, 20_000, 2) * rng.choice([1e-3, 1.0])
        ok, lat, lon = _to_global(ffi, lib, lat0, lon0, x, y)
        assert ok == 1 and -90 <= lat <= 90 and -180 <= lon <= 180
        back = _project(lat0, lon0, lat, lon)
        assert abs(back[0] - x) < 1e-3 and abs(back[1] - y) < 1e-3, (lat0, lon0, x, y)


def test_local_to_global_known_points(conv):
    ffi, lib = conv
    metre_deg = 180.0 / (math.pi * EARTH_M)
    ok, lat, lon = _to_global(ffi, lib, 46.5, 7.9, 0.0, 0.0)                     # the reference
    assert ok == 1 and lat == pytest.approx(46.5, abs=1e-12) and lon == pytest.approx(7.9, abs=1e-12)
    ok, lat, lon = _to_global(ffi, lib, 46.5, 7.9, 1000.0, 0.0)                  # due north
    assert lat == pytest.approx(46.5 + 1000.0 * metre_deg, abs=1e-12) and lon == pytest.approx(7.9, abs=1e-12)
    ok, lat, lon = _to_global(ffi, lib, 0.0, 10.0, 0.0, -1000.0)                 # due west on the equator
    assert lat == pytest.approx(0.0, abs=1e-12) and lon == pytest.approx(10.0 - 1000.0 * metre_deg, abs=1e-12)
    ok, lat, lon = _to_global(ffi, lib, 10.0, 179.9999, 0.0, 100.0)              # across the antimeridian
    assert ok == 1 and -180.0 < lon < -179.999
    assert _project(10.0, 179.9999, lat, lon)[1] == pytest.approx(100.0, abs=1e-6)


@pytest.mark.parametrize("args", [(math.nan, 0.0, 1.0, 1.0), (0.0, math.inf, 1.0, 1.0), (0.0, 0.0, math.nan, 0.0),
                                  (0.0, 0.0, 0.0, -math.inf), (90.5, 0.0, 1.0, 1.0),
                                  (0.0, 0.0, 0.51 * math.pi * EARTH_M, 0.0)])
def test_local_to_global_refuses_what_it_cannot_place(conv, args):
    ffi, lib = conv
    ok, lat, lon = _to_global(ffi, lib, *args)
    assert ok == 0 and math.isnan(lat) and math.isnan(lon)
