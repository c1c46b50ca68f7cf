"""The fault model (host_sim/plant/faults.py): each kind does what its docstring says, and the
loss verdict (host_sim/judging/metrics.py) sees flips and missed recoveries."""

import math

import numpy as np
import pytest

from arva_es.host_sim.plant.faults import Fault, FaultError, FaultInjector, FaultScenario

MEAS = np.arange(1.0, 13.0)


def _inject(paper_design, *faults, **kw):
    return FaultInjector(FaultScenario(faults=faults, **kw), paper_design)


@pytest.mark.parametrize("kind,nan_slice", [("nav_invalid_all", slice(0, 12)),
                                            ("posvel_invalid", slice(0, 6)),
                                            ("attitude_invalid", slice(6, 12))])
def test_invalid_groups_are_nan_inside_the_window_only(paper_design, kind, nan_slice):
    inj = _inject(paper_design, Fault(kind, onset_s=1.0, duration_s=0.5))
    np.testing.assert_array_equal(inj.measurement(0.996, MEAS), MEAS)
    m = inj.measurement(1.0, MEAS)
    assert np.all(np.isnan(m[nan_slice]))
    keep = np.ones(12, bool)
    keep[nan_slice] = False
    np.testing.assert_array_equal(m[keep], MEAS[keep])
    np.testing.assert_array_equal(inj.measurement(1.5, MEAS), MEAS)      # half-open window


def test_position_step_persists_and_glitch_ends(paper_design):
    step = Fault("position_step", onset_s=2.0, magnitude=5.0, vector=(0.0, 3.0, 4.0))
    glitch = Fault("position_glitch", onset_s=2.0, duration_s=0.1, magnitude=0.5)
    inj = _inject(paper_design, step, glitch)
    np.testing.assert_allclose(inj.measurement(2.0, MEAS)[:3] - MEAS[:3], [0.5, 3.0, 4.0])
    np.testing.assert_allclose(inj.measurement(100.0, MEAS)[:3] - MEAS[:3], [0.0, 3.0, 4.0])
    np.testing.assert_array_equal(inj.measurement(100.0, MEAS)[3:], MEAS[3:])
    assert step.end_s == 2.0 and glitch.end_s == pytest.approx(2.1)


def test_position_reset_moves_the_position_and_counts_with_its_delta(paper_design):
    """PX4's reset words: a counter per axis group that changes at each reset, the delta of the
    latest; a reset during a freeze is delivered with the frozen values' time, i.e. after it."""
    a = Fault("position_reset", onset_s=2.0, magnitude=5.0, vector=(3.0, 4.0, 0.0))
    b = Fault("position_reset", onset_s=3.0, magnitude=2.0, vector=(0.0, -1.0, 1.0))
    freeze = Fault("frozen_measurements", onset_s=2.9, duration_s=0.5)
    inj = _inject(paper_design, b, a, freeze)
    assert inj.signals_resets and a.end_s == 2.0 and a.active(1e9)
    np.testing.assert_array_equal(inj.measurement(1.996, MEAS), MEAS)
    assert inj.reset_words(1.996) == (0, (0.0, 0.0), 0, 0.0)
    np.testing.assert_allclose(inj.measurement(2.0, MEAS)[:3] - MEAS[:3], [3.0, 4.0, 0.0])
    assert inj.reset_words(2.0) == (1, (3.0, 4.0), 0, 0.0)
    inj.measurement(2.896, MEAS)
    for t in (2.9, 3.0, 3.396):                              # frozen: the words of 2.896
        inj.measurement(t, MEAS)
        assert inj.reset_words(t) == (1, (3.0, 4.0), 0, 0.0)
    np.testing.assert_allclose(inj.measurement(3.4, MEAS)[:3] - MEAS[:3], [3.0, 4.0 - math.sqrt(2.0), math.sqrt(2.0)])
    xy, dxy, z, dz = inj.reset_words(3.4)
    assert (xy, z) == (2, 1)
    assert dxy == (0.0, float(np.float32(-math.sqrt(2.0)))) and dz == float(np.float32(math.sqrt(2.0)))
    assert not _inject(paper_design, Fault("position_step", 1.0, magnitude=1.0)).signals_resets


def test_frozen_measurements_repeat_the_last_delivered_tick(paper_design):
    inj = _inject(paper_design, Fault("frozen_measurements", onset_s=1.0, duration_s=0.5))
    inj.measurement(0.996, MEAS)
    for t in (1.0, 1.2, 1.496):
        np.testing.assert_array_equal(inj.measurement(t, MEAS + 7 * t), MEAS)
    np.testing.assert_array_equal(inj.measurement(1.5, MEAS + 1), MEAS + 1)


def test_arva_silence_holds_the_last_value(paper_design):
    inj = _inject(paper_design, Fault("arva_silence", onset_s=1.0, duration_s=math.inf))
    assert inj.arva(0.0, 3e-6, 1) == (3e-6, 1)
    assert inj.arva(1.0, 4e-6, 1) == (3e-6, 0)
    assert inj.arva(500.0, 5e-6, 1) == (3e-6, 0)


@pytest.mark.parametrize("variant,magnitude,expect", [("scale", 0.1, 3e-7), ("scale", 10.0, 3e-5),
                                                      ("min_field", 0.0, "min"), ("max_field", 0.0, "max"),
                                                      ("nan", 0.0, "nan")])
def test_arva_outlier_replaces_samples_in_the_window(paper_design, variant, magnitude, expect):
    inj = _inject(paper_design, Fault("arva_outlier", onset_s=1.0, duration_s=1.0, variant=variant,
                                      magnitude=magnitude))
    h, new = inj.arva(1.0, 3e-6, 1)
    want = {"min": paper_design.arva.min_field, "max": paper_design.arva.max_field}.get(expect, expect)
    assert new == 1
    assert math.isnan(h) if expect == "nan" else h == pytest.approx(want)
    assert inj.arva(1.5, 9e-6, 0) == (h, 0) or (math.isnan(h) and inj.arva(1.5, 9e-6, 0)[1] == 0)
    assert inj.arva(2.0, 3e-6, 1) == (3e-6, 1)


@pytest.mark.parametrize("bad", [dict(kind="meteor", onset_s=0.0, duration_s=1.0),
                                 dict(kind="posvel_invalid", onset_s=-1.0, duration_s=1.0),
                                 dict(kind="posvel_invalid", onset_s=0.0, duration_s=math.inf),
                                 dict(kind="nav_invalid_all", onset_s=0.0, duration_s=0.0),
                                 dict(kind="arva_outlier", onset_s=0.0, duration_s=1.0, variant="x"),
                                 dict(kind="arva_outlier", onset_s=0.0, duration_s=1.0, magnitude=-1.0),
                                 dict(kind="position_step", onset_s=0.0, magnitude=1.0, vector=(0, 0, 0)),
                                 dict(kind="position_step", onset_s=0.0, magnitude=math.nan),
                                 dict(kind="track_swap", onset_s=0.0, duration_s=math.inf),
                                 dict(kind="track_loss", onset_s=0.0, duration_s=0.0)])
def test_malformed_faults_are_named_errors(bad):
    with pytest.raises(FaultError):
        Fault(**bad)
    with pytest.raises(FaultError):
        FaultScenario(noise_scale=-1.0)


def test_receiver_faults_are_refused_by_the_closed_loops_not_silently_dropped(paper_design):
    """track_swap / track_loss act on the pulse-separating receiver, which the closed loop does
    not fly: both loops refuse them before flying (campaign specs cannot draw them: test_campaign)."""
    from arva_es.host_sim.loops.compiled_loop import simulate_compiled
    from arva_es.host_sim.plant.faults import KINDS, RECEIVER_KINDS
    assert not set(KINDS) & set(RECEIVER_KINDS)
    swap = FaultScenario(faults=(Fault("track_swap", 1.0, 2.0), Fault("arva_silence", 1.0, 1.0)))
    with pytest.raises(FaultError, match="track_swap: a fault of the pulse-separating receiver"):
        FaultInjector(swap, paper_design)
    with pytest.raises(FaultError, match="track_swap: a fault of the pulse-separating receiver"):
        simulate_compiled(paper_design, 1.0, faults=swap)
    FaultScenario(faults=(Fault("arva_silence", 1.0, 1.0),)).require_closed_loop_kinds()


def test_recovery_windows():
    s = FaultScenario(faults=(Fault("nav_invalid_all", 2.0, 0.5), Fault("arva_silence", 30.0, 5.0)),
                      start_offset_ned_m=(0.0, 0.0, 1.0))
    # the start's window (10 s on) is cut to nothing by the fault at 2 s, which has its own
    assert s.recovery_windows(60.0) == [(12.5, 30.0), (45.0, 60.0)]
    assert FaultScenario(start_velocity_ned_mps=(2.0, 0.0, 0.0)).recovery_windows(60.0) == [(10.0, 60.0)]
    assert FaultScenario().recovery_windows(60.0) == []
    inf = FaultScenario(faults=(Fault("arva_silence", 5.0, math.inf),))
    assert inf.recovery_windows(60.0) == [(15.0, 60.0)]


class _Result:
    """Just what vehicle_lost reads."""

    def __init__(self, true_state, ref_ned, faults=None, dt=0.004, aborted=None):
        self.true_state, self.ref_ned, self.faults, self.dt, self.aborted = (
            true_state, ref_ned, faults, dt, aborted)
        self.steps = len(true_state)
        self.time_s = np.arange(self.steps) * dt
        self.duration_s = self.steps * dt
        self.pos_ned = true_state[:, :3]

    @property
    def max_tilt_rad(self) -> float:
        from arva_es.host_sim.judging.metrics import max_tilt_rad
        return max_tilt_rad(self.true_state)


def test_vehicle_lost_on_tilt_and_on_missed_recovery():
    from arva_es.host_sim.judging.metrics import vehicle_lost
    n = 5000                                               # 20 s
    st = np.zeros((n, 12))
    ref = np.zeros((n, 3))
    assert vehicle_lost(_Result(st, ref)) == (False, "ok")
    tilted = st.copy()
    tilted[3000:, 6] = 1.6                                 # roll 91.7 deg
    assert vehicle_lost(_Result(tilted, ref))[0]
    tilted[3000:, 6], tilted[3000:, 7] = 1.2, 1.2          # cos*cos < 0 ... not: 0.13 > 0, 84 deg
    assert not vehicle_lost(_Result(tilted, ref))[0]
    glitch = FaultScenario(faults=(Fault("position_glitch", 1.0, 1.0, magnitude=3.0),))
    away = st.copy()
    away[:, 0] = 2.5                                        # 2.5 m off the reference after 11 s
    lost, why = vehicle_lost(_Result(away, ref, glitch))
    assert lost and "recovery window" in why
    assert not vehicle_lost(_Result(away, ref))[0]         # no fault: no recovery window
    # a permanent step: the believed position (true + offset) is what must be back
    step = FaultScenario(faults=(Fault("position_step", 1.0, magnitude=2.5),))
    shifted = st.copy()
    shifted[:, 0] = -2.5
    assert not vehicle_lost(_Result(shifted, ref, step))[0]
    assert vehicle_lost(_Result(st, ref, aborted="non-finite actuator command"))[0]
    nan = st.copy()
    nan[100, 2] = np.nan
    assert vehicle_lost(_Result(nan, ref))[0]
    with pytest.raises(ValueError, match="ends before"):
        vehicle_lost(_Result(st[:1000], ref[:1000], glitch))


def test_closed_loop_applies_the_faults(paper_design):
    """The recorded inputs show every fault where the scenario puts it (MIL, 4 s)."""
    from tests.conftest import require_tool
    require_tool("gcc", "the plant step is compiled C")
    from arva_es.host_sim.loops.closed_loop import simulate
    from arva_es.host_sim.controllers.mil import MILController
    scen = FaultScenario(faults=(Fault("posvel_invalid", 1.0, 0.2), Fault("arva_silence", 2.0, 1.5),
                                 Fault("position_glitch", 0.5, 0.1, magnitude=0.3)),
                         start_velocity_ned_mps=(0.5, 0.0, 0.0), noise_scale=0.0)
    res = simulate(paper_design, MILController(paper_design), 4.0, seed=2, faults=scen)
    t = res.time_s
    inv = (t >= 1.0) & (t < 1.2)
    assert np.all(np.isnan(res.inputs["pos_ned_m"][inv])) and np.all(np.isnan(res.inputs["vel_ned_mps"][inv]))
    assert np.all(np.isfinite(res.inputs["euler_rad"][inv]))
    assert np.all(np.isfinite(res.inputs["pos_ned_m"][~inv]))
    assert list(t[res.arva_mask]) == [0.0, 1.0]            # samples at 2 s and 3 s are silent
    g = (t >= 0.5) & (t < 0.6)
    np.testing.assert_allclose(res.inputs["pos_ned_m"][g, 0] - res.true_state[g, 0], 0.3, atol=1e-5)
    assert res.true_state[0, 3] == 0.5


def test_position_offsets_are_the_per_tick_offsets():
    """The whole-run offsets vehicle_lost adds are position_offset tick by tick, bit for bit."""
    fs = FaultScenario(faults=(Fault("position_glitch", 1.0, 0.5, magnitude=0.7, vector=(1.0, 2.0, -0.5)),
                               Fault("position_step", 1.2, magnitude=0.3, vector=(0.0, 1.0, 1.0)),
                               Fault("position_glitch", 1.3, 0.004, magnitude=2.0, vector=(-1.0, 0.0, 0.0)),
                               Fault("posvel_invalid", 0.5, 1.0)))
    t = np.arange(800) * 0.004
    got = fs.position_offsets(t)
    want = np.array([fs.position_offset(x) for x in t])
    assert got.tobytes() == want.tobytes()
    assert (np.count_nonzero(got.any(axis=1)), got[-1].tolist()) == (800 - 250, fs.position_offset(t[-1]).tolist())
