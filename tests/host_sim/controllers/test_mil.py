"""The numpy float32 reference against hand-computed expectations, piece by piece."""

from __future__ import annotations

import math

import numpy as np
import pytest

from arva_es.codegen import mathlib
from arva_es.design.design import INPUT_LIMITS
from arva_es.host_sim.controllers.protocol import (
    INPUT_DTYPE,
    MODE_HOLD,
    MODE_SEEK,
    MODE_STRIP,
    STATE_DTYPE,
    STATUS_ARVA_ACCEPTED,
    STATUS_ARVA_GATED,
    STATUS_ARVA_REJECTED,
    STATUS_GROUP_SHIFT,
    STATUS_ES_RAN,
    STATUS_INPUT_INVALID,
    STATUS_MODE_SHIFT,
    STATUS_SAT_SHIFT,
)
from arva_es.host_sim.controllers.float32 import cbrtf, cosf, sinf
from arva_es.host_sim.controllers.mil import MILController

f32 = np.float32


@pytest.fixture
def mil(paper_design):
    return MILController(paper_design)


def ulp_error(approx: np.ndarray, exact: np.ndarray) -> np.ndarray:
    """|approx - exact| in units of the last place of the binary32 rounding of ``exact``."""
    spacing = np.spacing(np.abs(exact.astype(np.float32))).astype(np.float64)
    return np.abs(approx.astype(np.float64) - exact) / spacing


def hover_input(design, pos=None) -> np.ndarray:
    inp = np.zeros((), INPUT_DTYPE)
    inp["pos_ned_m"] = design.config.scenario.start_ned_m if pos is None else pos
    return inp


# --------------------------------------------------------------------------- math routines

def test_cbrt_within_stated_ulp(paper_design):
    """Over the validity window and far beyond it.

    The Halley step loses precision in the subnormals below about 2^-100 and overflows from
    2^95 on, so the routine is accurate on about [1e-30, 1e27]; the config keeps the
    window (at most [1e-20, 1e6]) well inside.
    """
    rng = np.random.default_rng(1)
    lo, hi = np.log10(paper_design.arva.min_field), np.log10(paper_design.arva.max_field)
    x = np.concatenate([10.0 ** rng.uniform(lo, hi, 15000), 10.0 ** rng.uniform(-30, 27, 5000),
                        2.0 ** np.arange(-99, 90), [1.0, 8.0, 27.0, 1e-9, 0.125]])
    x = x.astype(np.float32)
    got = np.array([cbrtf(v) for v in x], dtype=np.float32)
    err = ulp_error(got, np.cbrt(x.astype(np.float64)))
    assert err.max() <= mathlib.CBRT_MAX_ULP, (x[err.argmax()], err.max())
    assert cbrtf(f32(8.0)) == f32(2.0) and cbrtf(f32(27.0)) == f32(3.0)


@pytest.mark.parametrize("fn, ref, bound", [(sinf, np.sin, mathlib.SIN_MAX_ULP),
                                            (cosf, np.cos, mathlib.COS_MAX_ULP)])
def test_sin_cos_within_stated_ulp(fn, ref, bound):
    rng = np.random.default_rng(2)
    r = mathlib.TRIG_RANGE
    x = np.concatenate([rng.uniform(-r, r, 12000), rng.uniform(-4, 4, 6000),
                        [0.0, -r, r, np.pi / 4, -np.pi / 4, 3.0, -3.0]]).astype(np.float32)
    got = np.array([fn(v) for v in x], dtype=np.float32)
    err = ulp_error(got, ref(x.astype(np.float64)))
    assert err.max() <= bound, (x[err.argmax()], err.max())
    assert np.all(np.abs(got) <= 1.0)


def test_math_returns_float32():
    for v in (sinf(f32(1.0)), cosf(f32(1.0)), cbrtf(f32(2.0))):
        assert type(v) is np.float32


# --------------------------------------------------------------------------- ARVA sample, filters

def _open_gate(mil, since_y):
    """Pretend ``since_y`` ES steps have passed since the last sample: the gate on y widens."""
    st = mil.state()
    st["since_y"] = since_y
    mil.set_state(st)


def test_error_form_lowpass_reaches_a_constant_input_exactly(mil, paper_design):
    assert mil.arva_sample(f32(1e-3)) == STATUS_ARVA_ACCEPTED
    _open_gate(mil, paper_design.es.timeout_steps - 1)     # y jumps 10 -> 34
    h = f32(2.5e-5)
    y = f32(1.0) / cbrtf(h)
    for _ in range(200):
        mil.arva_sample(h)
        st = mil.state()
        assert st["since_y"] == 0
    assert st["lp_e"] == 0.0
    assert st["y_f"] == y and st["y_raw"] == y        # bit for bit, no DC-gain rounding


def test_first_sample_initialises_the_filter_at_steady_state(mil):
    assert mil.state()["mode"] == MODE_STRIP
    mil.arva_sample(f32(1e-4))
    st = mil.state()
    y = f32(1.0) / cbrtf(f32(1e-4))
    assert st["mode"] == MODE_SEEK and st["have_y"] == 1
    assert st["lp_e"] == 0.0 and st["lp_u_prev"] == y and st["y_f"] == y


def test_lowpass_step_matches_hand_computation(mil, paper_design):
    mil.arva_sample(f32(1e-4))
    y0 = f32(1.0) / cbrtf(f32(1e-4))
    y1 = f32(1.0) / cbrtf(f32(3e-4))
    _open_gate(mil, paper_design.es.timeout_steps - 1)
    assert mil.arva_sample(f32(3e-4)) == STATUS_ARVA_ACCEPTED
    a, c = f32(paper_design.arva.lowpass.a), f32(paper_design.arva.lowpass.c)
    e = a * f32(0.0) + c * (y1 - y0)
    st = mil.state()
    assert st["lp_e"] == e and st["y_f"] == y1 - e


def test_first_heading_is_kappa_y_reduced_by_turns(mil, paper_design):
    mil.arva_sample(f32(1e-4))
    x = f32(paper_design.es.kappa) * (f32(1.0) / cbrtf(f32(1e-4)))
    assert mil.state()["theta"] == x              # 1.5 rad: no turn to take off
    big = MILController(paper_design)
    big.arva_sample(f32(1e-9))                    # y = 1000, kappa y = 70 rad
    x = f32(paper_design.es.kappa) * (f32(1.0) / cbrtf(f32(1e-9)))
    n = int(x * f32(1 / (2 * np.pi)) + f32(0.5))
    assert n == 11 and big.state()["theta"] == x - f32(n) * f32(2 * np.pi)
    assert -np.pi <= big.state()["theta"] < np.pi


def test_heading_integrates_the_gain_times_the_change_of_y_f(mil, paper_design):
    """Below the knee theta moves by KAPPA * dy_f; beyond it by KAPPA * Y4_KNEE / y^4 * dy_f."""
    es = paper_design.es
    # no orbit schedule, alpha 0 before the first ES step: KAPPA_ALPHA / ALPHA_NEAR = KAPPA
    kappa, kappa_y4 = f32(es.kappa_alpha) / f32(es.alpha_near), f32(es.kappa_y4)
    assert abs(float(kappa) - es.kappa) <= np.spacing(f32(es.kappa))
    for h0, h1, beyond in ((f32(1e-4), f32(1.2e-4), False), (f32(2e-7), f32(2.4e-7), True)):
        m = MILController(paper_design)
        m.arva_sample(h0)
        _open_gate(m, es.timeout_steps - 1)
        st0 = m.state()
        assert m.arva_sample(h1) == STATUS_ARVA_ACCEPTED
        st = m.state()
        yo = st0["y_f"]
        y4 = (yo * yo) * (yo * yo)
        assert (y4 > f32(es.y4_knee)) == beyond
        gain = kappa_y4 / y4 if beyond else kappa
        t = st0["theta"] + gain * (st["y_f"] - yo)
        t = t - f32(2 * np.pi) if t >= f32(np.pi) else t
        t = t + f32(2 * np.pi) if t < -f32(np.pi) else t
        assert st["theta"] == t
        m.es_step()
        assert m.state()["arg"] == st["phase"] + st["theta"]     # the ES argument


def test_heading_carries_on_through_a_signal_loss(mil, paper_design):
    mil.arva_sample(f32(1e-4))
    theta = mil.state()["theta"]
    _open_gate(mil, paper_design.es.timeout_steps)            # lost: the filter restarts
    assert mil.arva_sample(f32(3e-6)) == STATUS_ARVA_ACCEPTED
    st = mil.state()
    assert st["y_f"] == f32(1.0) / cbrtf(f32(3e-6)) and st["theta"] == theta


@pytest.mark.parametrize("theta, y_f", [(np.nan, 21.0), (1e30, 21.0), (3.0, np.nan), (3.0, np.inf)])
def test_corrupted_heading_words_give_a_heading_in_range(mil, paper_design, theta, y_f):
    mil.arva_sample(f32(1e-4))
    st = mil.state()
    st["theta"], st["y_f"] = theta, y_f
    mil.set_state(st)
    _open_gate(mil, paper_design.es.timeout_steps - 1)
    mil.arva_sample(f32(1e-4))
    assert -np.pi <= mil.state()["theta"] < np.pi
    if theta == 3.0:
        assert mil.state()["theta"] == f32(theta)             # a NaN increment changes nothing
    else:
        assert mil.state()["theta"] == 0.0                    # a corrupted heading restarts at 0


@pytest.mark.parametrize("h", [np.nan, np.inf, -np.inf, 0.0, -0.0, -1e-4, 1e-44, 1e-10, 1.5,
                               np.float32(1e-9) * np.float32(0.999)])
def test_invalid_field_strength_is_rejected_and_changes_nothing(mil, h):
    mil.arva_sample(f32(1e-4))
    before = mil.state()
    assert mil.arva_sample(f32(h)) == STATUS_ARVA_REJECTED
    assert mil.state().tobytes() == before.tobytes()


def test_gate_rejects_a_jump_beyond_flight_and_emi_and_reopens_after_a_loss(mil, paper_design):
    """One wrong sample cannot swing the orbit: y may move GATE_STEP per ES step since the
    last sample plus GATE_NOISE y^4, not more; after a signal loss anything valid is taken."""
    arva = paper_design.arva
    h0 = f32(3e-5)
    mil.arva_sample(h0)
    y0 = f32(1.0) / cbrtf(h0)
    steps = 10                                            # one ARVA period of ES steps
    _open_gate(mil, steps)
    gate = f32(arva.gate_step) * f32(steps) + f32(arva.gate_noise) * ((y0 * y0) * (y0 * y0))
    inside = (y0 + f32(0.99) * gate) ** -3
    outside = (y0 + f32(1.02) * gate) ** -3
    before = mil.state()
    assert mil.arva_sample(f32(outside)) == STATUS_ARVA_GATED
    assert mil.state().tobytes() == before.tobytes()
    for bad in (f32(h0) * f32(0.1), f32(h0) * f32(10.0), f32(arva.min_field), f32(arva.max_field)):
        assert mil.arva_sample(bad) == STATUS_ARVA_GATED, bad
    assert mil.arva_sample(f32(inside)) == STATUS_ARVA_ACCEPTED
    _open_gate(mil, paper_design.es.timeout_steps)        # signal lost: the next valid one counts
    assert mil.arva_sample(f32(arva.max_field)) == STATUS_ARVA_ACCEPTED


def test_window_edges_are_accepted(mil, paper_design):
    for h in (paper_design.arva.min_field, paper_design.arva.max_field):
        assert mil.arva_sample(f32(h)) == STATUS_ARVA_ACCEPTED


# --------------------------------------------------------------------------- ES step

def test_without_a_sample_the_es_step_flies_the_strip_search(mil, paper_design):
    """STRIP: the target waits TIMEOUT_STEPS for the receiver, then heads for the area's
    first corner at the strip speed."""
    mis = paper_design.config.mission
    before = mil.state()
    for i in range(paper_design.es.timeout_steps):
        assert mil.es_step() == STATUS_ES_RAN
        st = mil.state()
        assert st["since_y"] == i + 1 and st["delta"].tobytes() == before["delta"].tobytes()
        assert st["ref_plane"].tobytes() == before["ref_plane"].tobytes()
    assert mil.es_step() == STATUS_ES_RAN
    st = mil.state()
    assert st["mode"] == MODE_STRIP and st["alpha_e"] == 0.0 and st["speed"] == 0.0
    step = f32(mis.strip_speed_mps * paper_design.es.ts)
    dx, dy = f32(mis.area_min_m[0]), f32(mis.area_min_m[1])
    g = step / np.sqrt(dx * dx + dy * dy)
    assert st["delta"][0] == dx * g and st["delta"][1] == dy * g


@pytest.mark.slow
def test_es_speed_converges_to_sqrt_alpha_omega(mil, paper_design):
    es = paper_design.es
    mil.arva_sample(f32(1e-4))
    speeds = []
    for k in range(30000):
        if k % 10 == 0:
            mil.arva_sample(f32(1e-4))
        mil.es_step()
        speeds.append(mil.state()["speed"])
    speeds = np.array(speeds)
    assert np.all(np.diff(speeds) >= 0)                       # the alpha ramp is monotone
    final = mil.state()
    # error form: the error decays until alpha_max - alpha_e == alpha_max exactly (with
    # A = 0.995 it stalls in the subnormals, where A * e rounds back to e)
    assert f32(es.alpha_max) - final["alpha_e"] == f32(es.alpha_max)
    assert 0.0 <= final["alpha_e"] < np.finfo(np.float32).tiny
    expected = np.sqrt(f32(es.alpha_max) * f32(es.omega))
    assert final["speed"] == expected
    assert abs(float(final["speed"]) - es.speed_mps) <= np.spacing(f32(es.speed_mps))


@pytest.mark.slow
def test_phase_wraps_into_minus_pi_pi(mil, paper_design):
    pi = f32(np.pi)
    mil.arva_sample(f32(1e-4))
    st = mil.state()
    for start in (pi - f32(paper_design.es.omega_ts), np.nextafter(pi, f32(0)), -pi):
        st["phase"] = start
        mil.set_state(st)
        for _ in range(3):
            mil.es_step()
            ph = mil.state()["phase"]
            assert -pi <= ph < pi
    lo, hi = pi, -pi
    for k in range(100_000):
        if k % 10 == 0:
            mil.arva_sample(f32(1e-4))
        mil.es_step()
        ph = mil.state()["phase"]
        lo, hi = min(lo, ph), max(hi, ph)
    assert -pi <= lo and hi < pi and hi - lo > 6.0


def test_es_step_matches_hand_computation(mil, paper_design):
    es = paper_design.es
    mil.arva_sample(f32(1e-4))
    st0 = mil.state()
    mil.es_step()
    st = mil.state()
    a, c, amax = f32(es.alpha_filter.a), f32(es.alpha_filter.c), f32(es.alpha_max)
    alpha_e = a * f32(0) + c * (amax - f32(0))
    speed = np.sqrt((amax - alpha_e) * f32(es.omega))
    arg = f32(0) + f32(es.kappa) * st0["y_f"]
    step = speed * f32(es.ts)
    assert st["alpha_e"] == alpha_e and st["speed"] == speed and st["arg"] == arg
    # the step sets the increment of the interval; the interval start moves on the next step
    assert st["delta"][0] == step * cosf(arg) and st["delta"][1] == step * sinf(arg)
    assert st["ref_plane"][0] == st0["ref_plane"][0] and st["ref_plane"][1] == st0["ref_plane"][1]
    assert st["phase"] == f32(es.omega_ts) and st["since_y"] == 1
    mil.es_step()
    st2 = mil.state()
    assert st2["ref_plane"][0] == st["ref_plane"][0] + st["delta"][0]
    assert st2["ref_plane"][1] == st["ref_plane"][1] + st["delta"][1]


def test_shaped_reference_respects_speed_acceleration_and_jerk(mil, paper_design):
    """Whatever the ES target does (start off the plane, heading jumps of the 1 Hz samples,
    HOLD), the reference the loops see stays within v_max, a_max and the jerk bound."""
    sh = paper_design.shaper
    start = np.asarray(paper_design.config.scenario.start_ned_m, float)
    inp = hover_input(paper_design, pos=start + [0.0, 4.0, 3.0])   # 5 m off the plane
    inp["vel_ned_mps"] = [2.0, 0.0, 0.0]
    inp["rates_body_rps"] = [1e-3, 0.0, 0.0]
    rng = np.random.default_rng(3)
    vel, acc = [], []
    n = 12 * paper_design.rates.llc_hz
    for k in range(n):
        inp["arva_new"] = int(k % paper_design.rates.ticks_per_arva == 0 and k < n // 2)
        inp["field_strength"] = f32(1e-5 * (1.0 + 0.3 * rng.standard_normal()))   # noisy: jumps
        inp["rates_body_rps"][0] = f32(1e-3 * (k % 7 + 1))
        mil.tick(inp)
        st = mil.state()
        vel.append(st["sh_vel"].astype(float))
        acc.append(st["sh_acc"].astype(float))
    vel, acc = np.array(vel), np.array(acc)
    assert np.linalg.norm(vel, axis=1).max() <= sh.v_max * (1 + 1e-6)
    dv = np.linalg.norm(np.diff(vel, axis=0), axis=1) / sh.ts
    assert dv.max() <= sh.a_max * (1 + 1e-5)
    assert np.linalg.norm(acc, axis=1).max() <= sh.a_max * (1 + 1e-6)
    assert np.linalg.norm(np.diff(acc, axis=0), axis=1).max() <= sh.jerk_step * (1 + 1e-5)
    # it started at the vehicle (not on the plane) and joined the plane
    st = mil.state()
    assert abs(float(st["sh_pos"][2])) < 0.05
    assert mil.state()["mode"] == MODE_HOLD                          # samples stopped at 6 s


def _circumcentre(p1, p2, p3):
    """Centre of the circle through three points."""
    a = np.array([p2 - p1, p3 - p1], dtype=float)
    b = 0.5 * np.array([p2 @ p2 - p1 @ p1, p3 @ p3 - p1 @ p1])
    return np.linalg.solve(a, b)


def test_signal_loss_holds_the_loiter_centre_then_seeks_again(mil, paper_design):
    es = paper_design.es
    h = f32(1e-4)
    refs = []
    for k in range(600):                         # 60 s of samples at 1 Hz: a steady orbit
        if k % 10 == 0:
            mil.arva_sample(h)
        mil.es_step()
        refs.append(mil.state()["ref_plane"].astype(float))
    centre = _circumcentre(refs[-1], refs[-20], refs[-40])
    modes, since = [], []
    for _ in range(es.timeout_steps + 40):       # no samples: HOLD after the timeout
        mil.es_step()
        st = mil.state()
        modes.append(int(st["mode"]))
        since.append(int(st["since_y"]))
        refs.append(st["ref_plane"].astype(float))
    first_hold = modes.index(MODE_HOLD)
    assert all(m == MODE_SEEK for m in modes[:first_hold])
    assert all(m == MODE_HOLD for m in modes[first_hold:])
    assert first_hold == es.timeout_steps - 10     # 10 steps since the last sample before the loss
    st = mil.state()
    radius = es.radius_m
    assert np.linalg.norm(st["hold"] - centre) < 0.05 * radius
    moves = np.linalg.norm(np.diff(np.array(refs[600 + first_hold - 1:]), axis=0), axis=1)
    assert np.all(moves <= es.hold_step_m * (1 + 1e-6))
    assert np.array_equal(st["ref_plane"], st["hold"])       # reached exactly, then stays
    assert max(since) == es.timeout_steps                   # saturated at SINCE_MAX
    assert st["alpha_e"] == 0.0 and st["alpha_u_prev"] == 0.0
    mil.arva_sample(h)                                        # signal back
    assert mil.es_step() == STATUS_ES_RAN
    st = mil.state()
    assert st["mode"] == MODE_SEEK
    assert st["speed"] < 0.1 * es.speed_mps                   # alpha ramps up again from zero
    assert st["since_y"] == 1


# --------------------------------------------------------------------------- low-level step

def test_anti_windup_freezes_the_internal_models_while_saturated(mil, paper_design):
    st = mil.state()
    for name in ("xi_roll", "xi_pitch", "xi_vertical"):
        st[name] = [1e-3, -2e-3, 3e-3]
    mil.set_state(st)
    inp = hover_input(paper_design)
    inp["euler_rad"][2] = 3.0                    # yaw saturates too
    ref = np.asarray(paper_design.config.scenario.start_ned_m, np.float32) - np.float32(20.0)
    status, out = mil.llc_step(inp, ref)
    after = mil.state()
    for name in ("xi_roll", "xi_pitch", "xi_vertical"):
        assert np.array_equal(after[name], st[name])
    lim = paper_design.limits
    # the cascade bounds the roll torque by the tilt-rate command, inside the actuator limit
    kr = f32(-paper_design.loops["roll"].gain[0][3])
    assert abs(out["torque_nm"][0]) == abs(f32(paper_design.cascade.max_tilt_rate) * kr)
    assert out["thrust_n"] in (f32(lim.thrust_min_n), f32(lim.thrust_max_n))
    assert np.all(after["sat"] != 0)
    assert status == sum(1 << (STATUS_SAT_SHIFT + i) for i in range(4))


def test_unsaturated_step_matches_hand_computation(mil, paper_design):
    inp = hover_input(paper_design)
    inp["pos_ned_m"][1] += 0.01
    inp["vel_ned_mps"] = [0.01, -0.02, 0.005]
    ref = np.asarray(paper_design.config.scenario.start_ned_m, np.float32)
    status, out = mil.llc_step(inp, ref)
    assert status == 0
    loop = paper_design.loops["roll"]
    kn = [f32(-v) for v in loop.gain.ravel()]
    e = inp["pos_ned_m"][1] - ref[1]
    ax = paper_design.cascade.axes["roll"]
    # the cascade of CONTROLLER.md with the shaper at rest (reference velocity and
    # acceleration 0) and the internal model at 0: velocity, tilt, tilt-rate command, torque
    vc = f32(0) - e * f32(ax.kpv)
    tc = (vc - inp["vel_ned_mps"][1]) * f32(ax.gt)
    rc = (tc - f32(0)) * f32(ax.gr)
    u = (f32(0) - rc) * kn[3]
    assert out["torque_nm"][0] == u
    z = [e, inp["vel_ned_mps"][1], 0, 0, 0, 0, 0]     # inside every limit it is u = -K z
    assert math.isclose(float(u), sum(float(k) * float(v) for k, v in zip(kn, z)), rel_tol=1e-5)
    gd = [f32(v) for v in loop.im_g_d.ravel()]
    xi = mil.state()["xi_roll"]
    assert np.array_equal(xi, np.array([f32(0) + (f32(0) + gd[r] * e) for r in range(3)]))
    vert = paper_design.loops["vertical"]
    kv = [f32(-v) for v in vert.gain.ravel()]
    accv = kv[0] * f32(0) + kv[1] * inp["vel_ned_mps"][2]
    for j in range(2, 5):
        accv = accv + kv[j] * f32(0)
    assert out["thrust_n"] == accv + f32(paper_design.limits.hover_thrust_n)


@pytest.mark.parametrize("field, i, value", [
    ("pos_ned_m", 0, np.nan), ("pos_ned_m", 2, np.inf),
    ("pos_ned_m", 1, 1.01 * INPUT_LIMITS["position"]),
    ("vel_ned_mps", 1, -np.inf), ("vel_ned_mps", 2, -1.01 * INPUT_LIMITS["velocity"]),
    ("euler_rad", 0, np.nan), ("euler_rad", 2, 1.01 * INPUT_LIMITS["angle"]),
    ("rates_body_rps", 1, np.inf), ("rates_body_rps", 2, 1.01 * INPUT_LIMITS["rate"]),
])
def test_invalid_inputs_give_hover_thrust_and_change_nothing(mil, paper_design, field, i, value):
    """Level at rest: every fallback gives hover thrust and zero torque, names the group and
    leaves the internal models alone."""
    mil.arva_sample(f32(1e-4))
    inp = hover_input(paper_design)
    mil.tick(inp)                                    # started, some state
    before = mil.state()
    inp[field][i] = value
    status, out = mil.llc_step(inp, np.zeros(3, np.float32))
    group = ("pos_ned_m", "vel_ned_mps", "euler_rad", "rates_body_rps").index(field)
    assert status == STATUS_INPUT_INVALID | (1 << (STATUS_GROUP_SHIFT + group))
    assert out["thrust_n"] == f32(paper_design.limits.hover_thrust_n)
    assert np.all(out["torque_nm"] == 0)
    after = mil.state()
    for name in STATE_DTYPE.names:    # the blind-tick check remembers the rates, the state used
        if name not in ("last_rates", "stale", "att", "rotor"):   # and the rotors
            assert after[name].tobytes() == before[name].tobytes(), name


def test_inputs_exactly_at_the_limits_are_valid(mil, paper_design):
    inp = hover_input(paper_design)
    inp["vel_ned_mps"][0] = INPUT_LIMITS["velocity"]
    inp["rates_body_rps"][1] = -f32(INPUT_LIMITS["rate"])
    status, _ = mil.llc_step(inp, np.asarray(paper_design.config.scenario.start_ned_m, np.float32))
    assert not status & STATUS_INPUT_INVALID


def test_yaw_is_wrapped_once(mil, paper_design):
    kn = [f32(-v) for v in paper_design.loops["yaw"].gain.ravel()]
    u_max = f32(paper_design.loops["yaw"].u_max)
    ref = np.asarray(paper_design.config.scenario.start_ned_m, np.float32)
    for yaw in (f32(np.pi), f32(-np.pi) - f32(0.01), f32(2 * np.pi) - f32(0.05)):
        inp = hover_input(paper_design)
        inp["euler_rad"][2] = yaw
        _, out = mil.llc_step(inp, ref)
        w = yaw - f32(2 * np.pi) if yaw >= f32(np.pi) else yaw + f32(2 * np.pi)
        u = kn[0] * w + kn[1] * f32(0)
        assert out["torque_nm"][2] == min(max(u, -u_max), u_max)


# --------------------------------------------------------------------------- multirate tick

def test_tick_schedules_es_and_starts_where_the_drone_is(mil, paper_design):
    inp = hover_input(paper_design)
    inp["pos_ned_m"][0] = np.nan
    out = mil.tick(inp)
    assert out["status"] & STATUS_INPUT_INVALID
    assert out["thrust_n"] == f32(paper_design.limits.hover_thrust_n)
    assert mil.state()["started"] == 0
    inp = hover_input(paper_design)
    inp["field_strength"], inp["arva_new"] = 1e-4, 1
    es_ticks = []
    for k in range(3 * paper_design.rates.ticks_per_es):
        out = mil.tick(inp)
        inp["arva_new"] = 0
        if out["status"] & STATUS_ES_RAN:
            es_ticks.append(k)
        if k == 0:
            assert out["status"] & STATUS_ARVA_ACCEPTED
            assert (out["status"] >> STATUS_MODE_SHIFT) & 3 == MODE_SEEK
    assert es_ticks == [0, 25, 50]
    start = np.asarray(paper_design.config.scenario.start_ned_m, np.float32)
    mil2 = MILController(paper_design)
    mil2.tick(hover_input(paper_design))
    xy = mil2.state()["ref_plane"]
    assert np.array_equal(xy, np.array(mil2.ned_to_plane(start), np.float32))
    geo = paper_design.geometry
    assert np.allclose(xy, geo.ned_to_plane(start)[:2], atol=1e-5)
    assert np.allclose(mil2.plane_to_ned(xy), geo.plane_to_ned(xy.astype(float)), atol=1e-5)


def test_reset_zeroes_every_word(mil, paper_design):
    inp = hover_input(paper_design)
    inp["arva_new"], inp["field_strength"] = 1, 1e-4
    for _ in range(30):
        mil.tick(inp)
    assert mil.state().tobytes() != np.zeros((), STATE_DTYPE).tobytes()
    mil.reset()
    assert mil.state().tobytes() == np.zeros((), STATE_DTYPE).tobytes()


class _StrictFloat32(np.ndarray):
    """A state view that refuses any value that is not a binary32 scalar (no silent rounding)."""

    def __setitem__(self, key, value):
        assert type(value) is np.float32, (key, type(value))
        super().__setitem__(key, value)


def test_no_value_other_than_float32_reaches_the_state(paper_design):
    """Storing a float64 into the float32 record would round it silently and hide the bug."""
    from arva_es.host_sim.flights.compare import synthetic_inputs
    mil = MILController(paper_design)
    mil._f = mil._f.view(_StrictFloat32)        # noqa: SLF001 (instrument the float words)
    seq = synthetic_inputs(paper_design, 6000, seed=8)
    for k in range(seq.size):
        out = mil.tick(seq[k:k + 1].reshape(()))
    assert mil.state()["mode"] != MODE_STRIP and out["thrust_n"] > 0
    assert type(mil.plane_to_ned((f32(1), f32(2)))[0]) is np.float32
    assert type(mil.ned_to_plane((f32(1), f32(2), f32(3)))[0]) is np.float32


# --------------------------------------------------------------------------- degraded inputs

def _tilted_input(design):
    inp = hover_input(design)
    inp["euler_rad"] = [0.2, -0.1, 0.3]
    inp["rates_body_rps"] = [0.5, -0.4, 0.1]
    return inp


@pytest.mark.parametrize("invalid", ["pos_ned_m", "vel_ned_mps"])
def test_nav_invalid_levels_the_vehicle_with_hover_thrust(mil, paper_design, invalid):
    inp = _tilted_input(paper_design)
    inp[invalid][1] = np.nan
    status, out = mil.llc_step(inp, np.asarray(paper_design.config.scenario.start_ned_m, np.float32))
    assert status & STATUS_INPUT_INVALID
    r, p = (paper_design.loops[n] for n in ("roll", "pitch"))
    kr, kp = [f32(-v) for v in r.gain.ravel()], [f32(-v) for v in p.gain.ravel()]
    assert out["torque_nm"][0] == kr[2] * f32(0.2) + kr[3] * f32(0.5)
    assert out["torque_nm"][1] == kp[2] * f32(-0.1) + kp[3] * f32(-0.4)
    assert out["torque_nm"][0] < 0 and out["torque_nm"][1] > 0        # back towards level
    assert out["thrust_n"] == f32(paper_design.limits.hover_thrust_n)


def test_angles_invalid_damps_the_rates_and_rates_invalid_gives_zero_torque(mil, paper_design):
    ref = np.asarray(paper_design.config.scenario.start_ned_m, np.float32)
    inp = _tilted_input(paper_design)
    inp["euler_rad"][0] = np.nan
    status, out = mil.llc_step(inp, ref)
    kr = [f32(-v) for v in paper_design.loops["roll"].gain.ravel()]
    ky = [f32(-v) for v in paper_design.loops["yaw"].gain.ravel()]
    assert out["torque_nm"][0] == kr[3] * f32(0.5) and out["torque_nm"][2] == ky[1] * f32(0.1)
    assert status & (1 << (STATUS_GROUP_SHIFT + 2))
    inp = _tilted_input(paper_design)
    inp["rates_body_rps"][2] = np.inf
    status, out = mil.llc_step(inp, ref)
    assert np.all(out["torque_nm"] == 0) and out["thrust_n"] == f32(paper_design.limits.hover_thrust_n)


def test_nan_reference_is_rejected(mil, paper_design):
    from arva_es.host_sim.controllers.protocol import STATUS_REF_INVALID
    before = mil.state()
    status, out = mil.llc_step(hover_input(paper_design), np.array([0.0, np.nan, 0.0], np.float32))
    assert status & STATUS_REF_INVALID and status & STATUS_INPUT_INVALID
    assert out["thrust_n"] == f32(paper_design.limits.hover_thrust_n)
    for name in ("xi_roll", "xi_pitch", "xi_vertical"):
        assert np.array_equal(mil.state()[name], before[name])


def test_repeated_rates_hold_the_predicted_attitude(mil, paper_design):
    """A repeated nonzero rate triple (every group valid) is a blind tick: the law levels the
    predicted attitude (no INPUT_INVALID) for BLIND_TICKS ticks, then says the position and
    velocity are invalid and holds on; the prediction moves with the torques the rotors
    deliver and the hold levels it; fresh rates end it, and the law reads the input again."""
    from arva_es.host_sim.controllers.protocol import GROUP_POSITION, GROUP_VELOCITY, STATUS_BLIND
    inp = _tilted_input(paper_design)
    ref = np.asarray(paper_design.config.scenario.start_ned_m, np.float32)
    first, _ = mil.llc_step(inp, ref)
    assert not first & (STATUS_BLIND | STATUS_INPUT_INVALID)
    blind_ticks = paper_design.rates.blind_ticks
    statuses, torques = [], []
    for _ in range(blind_ticks + 2):
        status, out = mil.llc_step(inp, ref)
        statuses.append(status)
        torques.append(float(out["torque_nm"][0]))
    assert all(s & STATUS_BLIND for s in statuses)
    assert not any(s & STATUS_INPUT_INVALID for s in statuses[:blind_ticks])
    nav_bits = (GROUP_POSITION | GROUP_VELOCITY) << STATUS_GROUP_SHIFT
    assert all(s & STATUS_INPUT_INVALID and s & nav_bits == nav_bits for s in statuses[blind_ticks:])
    assert len(set(torques[:20])) > 1          # the predicted attitude moves: the torque is not held
    state = mil.state()
    assert state["stale"] == blind_ticks + 1
    assert abs(float(state["att"][0])) < 0.05 and abs(float(state["att"][3])) < 0.1   # levelled
    inp["rates_body_rps"][0] = f32(0.51)                     # fresh again
    status, _ = mil.llc_step(inp, ref)
    assert not status & (STATUS_INPUT_INVALID | STATUS_BLIND) and mil.state()["stale"] == 0
    other = MILController(paper_design)                       # the same state but a wild prediction
    st = mil.state()
    st["att"] = [3.0, -3.0, 1.0, 9.0, -9.0, 5.0]
    other.set_state(st)
    inp["rates_body_rps"][0] = f32(0.52)
    _, out = mil.llc_step(inp, ref)
    _, out_other = other.llc_step(inp, ref)
    assert out.tobytes() == out_other.tobytes()


def test_a_vehicle_at_rest_is_not_blind(mil, paper_design):
    """Exactly zero rates repeating (a vehicle at rest, a noise-free estimator) are flown as
    measured: the full law, never a blind tick or a fallback."""
    from arva_es.host_sim.controllers.protocol import STATUS_BLIND
    inp = hover_input(paper_design)
    ref = np.asarray(inp["pos_ned_m"], np.float32)
    mil.reset()
    for _ in range(5):
        status, out = mil.llc_step(inp, ref)
        assert not status & (STATUS_BLIND | STATUS_INPUT_INVALID), status
    assert mil.state()["stale"] == 0


def test_corrupted_state_gives_bounded_outputs_and_words_back_in_range(mil, paper_design):
    """NaN internal models, out-of-range counters and phase, NaN shaper: every actuator word
    finite and inside its limit, the integer and phase words back in range."""
    inp = _tilted_input(paper_design)
    inp["arva_new"], inp["field_strength"] = 1, f32(1e-4)
    mil.tick(inp)
    st = mil.state()
    st["xi_roll"] = [np.nan, 1.0, 2.0]
    st["xi_vertical"] = [np.inf, 0.0, 0.0]
    st["tick"], st["mode"], st["since_y"] = 2**31 - 1, -7, -2**31
    st["phase"], st["arg"], st["y_f"], st["theta"] = np.nan, 1e30, np.inf, -1e30
    st["sh_vel"] = [np.nan, 0.0, 0.0]
    mil.set_state(st)
    lo = [f32(paper_design.loops[n].u_min) for n in ("roll", "pitch", "yaw")]
    hi = [f32(paper_design.loops[n].u_max) for n in ("roll", "pitch", "yaw")]
    for _ in range(3):
        out = mil.tick(inp)
        assert np.all(np.isfinite(out["torque_nm"])) and np.isfinite(out["thrust_n"])
        assert all(lo[i] <= out["torque_nm"][i] <= hi[i] for i in range(3))
        v = paper_design.loops["vertical"]
        assert f32(v.u_min) <= out["thrust_n"] <= f32(v.u_max)
        inp["rates_body_rps"][0] += f32(1e-3)
    st = mil.state()
    assert 0 <= st["tick"] < paper_design.rates.ticks_per_es
    assert st["mode"] in (MODE_STRIP, MODE_SEEK, MODE_HOLD)
    assert 0 <= st["since_y"] <= paper_design.es.timeout_steps
    assert -np.pi <= st["phase"] < np.pi and -np.pi <= st["theta"] < np.pi
    assert np.all(np.isfinite(st["xi_roll"])) and np.all(np.isfinite(st["sh_vel"]))


# --------------------------------------------------------------------------- loop structure

def test_reference_loops_match_the_declaration(paper_design):
    """host_sim/controllers/mil.py spells the loops out itself; they must be the declared ones."""
    from arva_es.design.loop_structure import INTERNAL_MODEL_LOOPS, LOOP_ORDER, LOOPS
    from arva_es.host_sim.controllers import mil as ref
    assert ref.LOOP_ORDER == LOOP_ORDER and ref.IM_LOOPS == INTERNAL_MODEL_LOOPS
    assert {n: len(w) for n, w in ref._XI.items()} == {lp.name: lp.im_order for lp in LOOPS
                                                       if lp.has_internal_model}
    assert len(ref._SAT) == len(LOOPS)
    assert [len(MILController(paper_design).loops[lp.name].kn) for lp in LOOPS] == [lp.n_state for lp in LOOPS]


def _output_word(out, word):
    name, _, idx = word.partition("[")
    return float(out[name][int(idx[:-1])]) if idx else float(out[name])


def test_reference_wiring_matches_the_declaration(paper_design):
    """A small change of each declared measured word moves exactly the declared loop's
    output, by KN[j] times the change (the state's place j in z), and nothing else."""
    from arva_es.design.loop_structure import LOOPS
    ref = np.asarray(paper_design.config.scenario.start_ned_m, np.float32)
    base_in = hover_input(paper_design)
    _, base = MILController(paper_design).llc_step(base_in, ref)
    d = 1e-3
    for lp in LOOPS:
        kn = -paper_design.loops[lp.name].gain[0]
        for j, s in enumerate(lp.states):
            inp = base_in.copy()
            name, _, idx = s.word.partition("[")
            inp[name][int(idx[:-1])] += d
            _, out = MILController(paper_design).llc_step(inp, ref)
            for other in LOOPS:
                got = _output_word(out, other.output_word) - _output_word(base, other.output_word)
                want = kn[j] * d if other is lp else 0.0
                assert got == pytest.approx(want, rel=2e-3, abs=1e-6), (lp.name, s.word, other.name)


# --------------------------------------------------------------------------- orbit schedule

def _seek(design, settled=0):
    """A controller in SEEK with a fresh sample, the schedule counter at ``settled``."""
    m = MILController(design)
    m.arva_sample(f32(1e-4))
    st = m.state()
    st["mode"], st["settled"] = MODE_SEEK, settled
    m.set_state(st)
    return m


def _to_orbit_end(m):
    """ES steps (with a sample every ARVA period) until the phase wraps; the state before it."""
    for k in range(200):
        if k % 10 == 0:
            m.arva_sample(f32(1e-4))
        before = m.state()
        m.es_step()
        if m.state()["phase"] < before["phase"]:
            return before
    raise AssertionError("no orbit end in 200 ES steps")


def test_orbit_end_compares_the_loiter_centre_with_the_last_orbits(schedule_design):
    es = schedule_design.es
    m = _seek(schedule_design)
    before = _to_orbit_end(m)
    st = m.state()
    rad = st["speed"] * f32(1.0 / es.omega)
    c, s = cosf(st["arg"]), sinf(st["arg"])
    cx, cy = st["ref_plane"][0] - rad * s, st["ref_plane"][1] + rad * c
    assert st["centre"][0] == cx and st["centre"][1] == cy     # the hold point's formula
    assert before["settled"] == 0 and st["settled"] == 1       # moved < 100 m: settled



def test_orbit_end_counts_settled_orbits_with_hysteresis(tuned_design):
    """configs/tuned.toml: a centre move <= SETTLE (0.5 m) counts, one above RELEASE (2 m)
    resets the count, one in between keeps it."""
    tuned = tuned_design
    es = tuned.es
    assert (es.settle_step_m, es.release_step_m, es.settle_orbits) == (0.5, 2.0, 2)
    m = _seek(tuned)
    before = _to_orbit_end(m)
    centre = m.state()["centre"].copy()
    for offset, settled0, expected in ((0.0, 0, 1), (0.4, 1, 2), (0.0, 2, 2), (1.0, 1, 1), (1.9, 2, 2),
                                       (2.1, 2, 0), (np.nan, 1, 1), (np.inf, 1, 0)):
        st0 = before.copy()
        st0["centre"][0] = centre[0] + f32(offset)
        st0["centre"][1] = centre[1]
        st0["settled"] = settled0
        m.set_state(st0)
        m.es_step()
        assert m.state()["settled"] == expected, (offset, settled0)
    # no settling where y_f^4 > Y4_SETTLE: the small orbit's heading would carry too much EMI
    y_settle = f32(es.y4_settle) ** f32(0.25)
    for y_f, expected in ((y_settle * f32(0.99), 2), (y_settle * f32(1.01), 0), (f32(np.nan), 0)):
        st0 = before.copy()
        st0["centre"], st0["settled"], st0["y_f"] = centre, 1, y_f
        m.set_state(st0)
        m.es_step()
        assert m.state()["settled"] == expected, y_f


def test_settled_orbit_shrinks_to_alpha_near_with_kappa_alpha_kept(schedule_design):
    es = schedule_design.es
    assert es.scheduled and es.alpha_near < es.alpha_max
    m = _seek(schedule_design, settled=es.settle_orbits)
    a, cf = f32(es.alpha_filter.a), f32(es.alpha_filter.c)
    near, amax = f32(es.alpha_near), f32(es.alpha_max)
    st0 = m.state()
    m.es_step()
    st = m.state()
    assert st["alpha_u_prev"] == near                       # the filter follows the small orbit
    assert st["alpha_e"] == a * st0["alpha_e"] + cf * (near - st0["alpha_u_prev"])
    for k in range(12000):                                  # 20 min: alpha settles at alpha_near
        if k % 10 == 0:
            m.arva_sample(f32(1e-4))
        m.es_step()
    st = m.state()
    assert st["settled"] == es.settle_orbits
    assert abs(float(st["speed"]) - math.sqrt(es.alpha_near * es.omega)) < 1e-5
    # the heading gain: KAPPA_ALPHA / max(alpha, target, ALPHA_NEAR), KAPPA_Y4 / y^4 beyond
    ka = f32(es.kappa_alpha)
    for alpha_e, target, want in ((f32(0.0), near, ka / near), (f32(-1.0), near, ka / (near + f32(1.0))),
                                  (f32(1.0), amax, ka / amax), (f32(0.0), f32(0.0), ka / near),
                                  (f32(np.nan), near, ka / near)):
        st["alpha_e"], st["alpha_u_prev"] = alpha_e, target
        m.set_state(st)
        assert m._heading_gain(f32(2.0)) == want, (alpha_e, target)
    y = f32(60.0)                                           # far: the noise knee
    assert m._heading_gain(y) == f32(es.kappa_y4) / ((y * y) * (y * y))


def test_orbit_schedule_count_is_sanitised(schedule_design):
    m = _seek(schedule_design)
    for bad in (-1, schedule_design.es.settle_orbits + 1, 2 ** 31 - 1):
        st = m.state()
        st["settled"], st["tick"] = bad, 0        # the next tick runs the ES step
        m.set_state(st)
        m.tick(hover_input(schedule_design))
        assert m.state()["settled"] == 0
