"""The receiver's constant EMI bias at the qualified level, along every axis of the search
plane and against it: the mission is never confidently wrong (firmware/LOCATE.md, "Known
limit: the EMI bias": the magnitude model has no bias, so a bias shifts the fit; at the
qualified level the shift stays below host_sim/judging/outcome.py's WRONG_M)."""

import dataclasses

import numpy as np
import pytest

from arva_es.host_sim.plant.faults import FaultScenario
from tests.conftest import require_tool

#: Bias directions in plane axes (x_p, y_p along the slope, z_p into it), both signs.
DIRECTIONS = {f"{sign}{axis}": (s, i) for i, axis in enumerate("xyz") for sign, s in (("+", 1.0), ("-", -1.0))}


def qualified_scale(design) -> float:
    """The EMI scale the receiver is qualified for (arva.qualified_noise_max over the
    simulated receiver's ball; 3 in paper.toml): bias and ball scale together."""
    return design.config.arva.qualified_noise_max / design.config.sim.arva_noise_max


@pytest.fixture(scope="module")
def sil(paper_design):
    require_tool("gcc", "SIL compiles the generated C")
    from arva_es.host_sim.controllers.sil import SILController
    return SILController(paper_design)


@pytest.mark.parametrize("direction", sorted(DIRECTIONS))
def test_qualified_emi_bias_is_never_confidently_wrong(paper_design, sil, direction):
    from arva_es.host_sim.judging.outcome import WRONG_M, dig_outcome
    from arva_es.host_sim.loops.closed_loop import simulate
    from arva_es.host_sim.loops.locate_run import LocateFeed
    sign, axis = DIRECTIONS[direction]
    cfg = paper_design.config
    magnitude = float(np.linalg.norm(cfg.sim.arva_bias))
    bias_ned = sign * magnitude * paper_design.geometry.plane_rotation[:, axis]
    design = dataclasses.replace(paper_design, config=dataclasses.replace(
        cfg, sim=dataclasses.replace(cfg.sim, arva_bias=tuple(float(b) for b in bias_ned))))
    scale = qualified_scale(design)
    assert scale == pytest.approx(3.0, rel=1e-3)
    run = simulate(design, sil, 200.0, seed=1, faults=FaultScenario(emi_scale=scale),
                   locate=LocateFeed(design))
    out = dig_outcome(run, np.asarray(design.geometry.victim_projection_plane))
    assert out["dig_outcome"] != "confidently_wrong", out
    assert out["max_held_error_m"] is None or out["max_held_error_m"] <= WRONG_M, out
