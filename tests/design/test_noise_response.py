"""The noise check predicts flight: the Lyapunov torque spread is the flown one, the
catalogue's 3x realistic noise passes, 10x fails and really flies saturated."""

import re

import numpy as np
import pytest

from arva_es.design import compute_design, parse_config
from arva_es.design.config import PAPER_CONFIG_PATH
from arva_es.design.loop_structure import LOOP_BY_NAME
from arva_es.design.noise_response import noise_response
from tests.conftest import require_tool

TEXT = PAPER_CONFIG_PATH.read_text()
NOISE_KEYS = ("noise_position_m", "noise_velocity_mps", "noise_angle_rad", "noise_rate_rps")


def scaled_noise(scale: float):
    text = TEXT
    for key in NOISE_KEYS:
        text, n = re.subn(rf"^{key} = ([0-9.e-]+)",
                          lambda m: f"{key} = {float(m.group(1)) * scale:.6g}", text, flags=re.M)
        assert n == 1
    return compute_design(parse_config(text))


def test_zero_noise_gives_zero_spread(paper_design):
    import dataclasses
    sim = dataclasses.replace(paper_design.config.sim, **{k: 0.0 for k in NOISE_KEYS})
    r = noise_response(paper_design.loops["pitch"], LOOP_BY_NAME["pitch"], sim)
    assert r.input_std == 0.0 and r.angle_std == 0.0


@pytest.mark.slow
def test_predicted_torque_spread_is_the_flown_one(paper_design):
    """Realistic noise, 20 s of flight: the flown roll/pitch torque spread (orbit included)
    is within 15 % of the Lyapunov prediction (noise dominates the torque)."""
    require_tool("gcc", "the compiled closed loop")
    from arva_es.host_sim.loops.compiled_loop import simulate_compiled
    run = simulate_compiled(paper_design, 20.0, seed=2)
    tq = run.outputs["torque_nm"].astype(float)[1250:]
    for i, name in enumerate(("roll", "pitch")):
        pred = noise_response(paper_design.loops[name], LOOP_BY_NAME[name], paper_design.config.sim)
        assert abs(tq[:, i].std() / pred.input_std - 1.0) < 0.15, name


@pytest.mark.slow
def test_three_times_realistic_noise_passes_ten_times_fails_and_flies_saturated(paper_design):
    # every check passes at 3x but the step detector's: nav_step budgets for 3x the configured
    # noise (the campaigns' top noise scale), so a configuration already at 3x asks it for 9x
    assert {c.name for c in scaled_noise(3.0).failed} <= {"nav_step"}
    assert not {c.name for c in scaled_noise(3.0).failed if c.name.startswith("noise")}
    assert "noise:pitch" in {c.name for c in scaled_noise(10.0).failed}
    # the same controller flown with 10x the noise (the noise changes no firmware constant;
    # the refused design would not be generated)
    require_tool("gcc", "the compiled closed loop")
    from arva_es.host_sim.loops.compiled_loop import simulate_compiled
    from arva_es.host_sim.plant.faults import FaultScenario
    from arva_es.host_sim.judging.metrics import tilt_rad
    run = simulate_compiled(paper_design, 15.0, seed=1, faults=FaultScenario(noise_scale=10.0))
    tq = run.outputs["torque_nm"].astype(float)[1250:, 1]
    at_limit = np.mean(np.abs(tq) >= 0.999 * paper_design.loops["pitch"].u_max)
    assert at_limit > 0.25                                   # bang-bang a quarter of the time
    assert tilt_rad(run.true_state).max() > 0.95 * paper_design.config.vehicle.max_tilt_rad
