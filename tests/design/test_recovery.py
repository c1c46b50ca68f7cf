"""The recovery check predicts flight: the shipped configurations recover
every envelope case, a vehicle with slow rotors passes every linear check but not this one,
and the compiled closed loop really flips it."""

import dataclasses
import math
import re

import numpy as np
import pytest

from arva_es.design import compute_design, parse_config
from arva_es.design.config import PAPER_CONFIG_PATH
from arva_es.design.recovery import (ENVELOPE_DISTANCE_M, TILT_OVERSHOOT_RAD, envelope_cases,
                                     simulate_recovery)
from tests.conftest import require_tool

#: Rotors four times slower than the Iris's: every linear check passes (the linear design
#: does not model the rotor lag).
SLOW_ROTORS = {"motor_tau_up_s": "0.05", "motor_tau_down_s": "0.1"}


def paper_with(**values):
    text = PAPER_CONFIG_PATH.read_text()
    for key, value in values.items():
        text, n = re.subn(rf"(?m)^{key} = [^#\n]*", f"{key} = {value} ", text)
        assert n == 1, key
    return compute_design(parse_config(text))


def check(design, name="recovery"):
    return next(c for c in design.checks if c.name == name)


@pytest.mark.parametrize("config", ["paper.toml", "tuned.toml"])
def test_shipped_configurations_recover_every_case(paper_design, tuned_design, config):
    d = paper_design if config == "paper.toml" else tuned_design
    assert check(d).ok, check(d).detail
    r = simulate_recovery(d)
    assert r.ok.all()
    assert np.all(r.recovery_time_s <= r.horizon_s)
    assert r.max_tilt_rad.max() <= d.config.vehicle.max_tilt_rad + math.radians(1.0)


def test_slow_rotors_fail_only_the_recovery_check():
    d = paper_with(**SLOW_ROTORS)
    assert [c.name for c in d.failed] == ["recovery"], [c.name for c in d.failed]
    detail = check(d).detail
    assert re.match(r"\d+ of 104 envelope cases .* fail: e\.g\. ", detail), detail
    assert "not back within 0.5 m" in detail
    r = simulate_recovery(d)
    assert (~r.ok).sum() > 10 and not r.flipped.any()


def test_envelope_cases_stay_inside_the_envelope(paper_design):
    v = paper_design.config.vehicle
    labels, p, vel, eul, w, sh_p, sh_v = envelope_cases(paper_design)
    assert len(labels) == len(set(labels)) == len(p) == 104
    assert np.linalg.norm(p, axis=1).max() == pytest.approx(ENVELOPE_DISTANCE_M)
    assert np.linalg.norm(vel, axis=1).max() == pytest.approx(v.v_max_mps)
    assert np.hypot(eul[:, 0], eul[:, 1]).max() == pytest.approx(v.max_tilt_rad)
    assert np.abs(w).max() == pytest.approx(v.max_tilt_rate_rad_s)
    rejoin = np.array([s.startswith("rejoin") for s in labels])
    assert np.array_equal(sh_p[rejoin], p[rejoin]) and not sh_p[~rejoin].any()


def test_a_start_outside_the_envelope_is_judged_flipped(paper_design):
    """Upside down (roll 2.5 rad): the check's verdict path for a lost vehicle."""
    z = np.zeros((2, 3))
    eul = np.array([[2.5, 0.0, 0.0], [0.0, 0.0, 0.0]])
    r = simulate_recovery(paper_design, (("upside down", "hover"), z, z, eul, z, z, z))
    assert r.flipped.tolist() == [True, False]
    assert r.ok.tolist() == [False, True]
    assert r.recovery_time_s[1] == 0.0


def test_the_tilt_limit_is_judged(paper_design):
    """A start tilted beyond max_tilt + the overshoot allowance fails on its tilt alone."""
    z = np.zeros((1, 3))
    tilt = paper_design.config.vehicle.max_tilt_rad + TILT_OVERSHOOT_RAD + 0.05
    r = simulate_recovery(paper_design, (("tilted",), z, z, np.array([[tilt, 0.0, 0.0]]), z, z, z))
    assert r.recovered[0] and not r.tilt_ok[0] and not r.ok[0]


@pytest.mark.slow
def test_the_refused_vehicle_really_flips_in_the_compiled_loop(paper_design):
    """The compiled closed loop (plant with RK4, rotor lag, mixer clipping; the generated C)
    loses the slow-rotor vehicle after 0.5 s of invalid navigation; the paper's vehicle
    flies the same fault (the fault catalogue)."""
    require_tool("gcc", "the compiled closed loop")
    from arva_es.host_sim.loops.compiled_loop import simulate_compiled
    from arva_es.host_sim.plant.faults import Fault, FaultScenario
    from arva_es.host_sim.judging.metrics import vehicle_lost
    scen = FaultScenario(faults=(Fault("nav_invalid_all", 11.3, 0.5),))
    slow = paper_with(**SLOW_ROTORS)
    # the generator refuses a failing design: fly its controller with the refusal lifted
    slow = dataclasses.replace(slow, checks=tuple(c for c in slow.checks if c.name != "recovery"))
    lost, why = vehicle_lost(simulate_compiled(slow, 25.0, seed=1, faults=scen))
    assert lost and "tilt above 90 deg" in why, why
    lost, why = vehicle_lost(simulate_compiled(paper_design, 25.0, seed=1, faults=scen))
    assert not lost, why


def test_benchmark_prints_every_case(capsys):
    from arva_es.design.recovery_benchmark import main
    assert main([]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 105 and out[-1].startswith("104 of 104 cases recover")
