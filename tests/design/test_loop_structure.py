"""The loop declaration (design/loop_structure.py) against what reads it and what it describes."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from arva_es.design.config import PAPER_CONFIG_PATH, LLC, ConfigError, parse_config
from arva_es.design.loop_structure import (
    INTERNAL_MODEL_LOOPS, INTERNAL_MODEL_ORDER, LOOP_ORDER, LOOPS, POSITION_LOOPS, LoopStructure,
    PlantState)
from arva_es.design.loops import internal_model
from arva_es.design.rigid_body import INPUT_NAMES, STATE_NAMES, decoupled_subsystems

TEXT = PAPER_CONFIG_PATH.read_text()


@pytest.mark.parametrize("lp", LOOPS, ids=LOOP_ORDER)
def test_declared_sizes_match_the_designed_matrices(paper_design, lp):
    loop = paper_design.loops[lp.name]
    assert loop.gain.shape == (1, lp.n_state) and loop.q.shape == (lp.n_state, lp.n_state)
    assert loop.a_d.shape == (lp.n_plant, lp.n_plant) and loop.b_d.shape == (lp.n_plant, 1)
    assert loop.a_aug.shape == (lp.n_state, lp.n_state)
    assert loop.state_names == lp.state_names and loop.input_name == lp.input
    assert loop.has_internal_model == lp.has_internal_model
    if lp.has_internal_model:
        assert loop.im_phi_d.shape == (lp.im_order, lp.im_order) and loop.im_g_d.shape == (lp.im_order, 1)


def test_internal_model_order_is_the_models():
    phi, g = internal_model(0.65)
    assert phi.shape == (INTERNAL_MODEL_ORDER, INTERNAL_MODEL_ORDER) and g.shape == (INTERNAL_MODEL_ORDER, 1)
    # poles 0 and +-j omega: what the order is for
    assert np.allclose(sorted(np.abs(np.linalg.eigvals(phi))), [0.0, 0.65, 0.65])


def test_declared_model_states_are_the_subsystem_the_linearisation_decouples(paper_design):
    """Each loop's states and input name states and inputs of the rigid-body model, and the
    hover linearisation is block diagonal over exactly these subsystems."""
    subs = decoupled_subsystems(paper_design.hover_a, paper_design.hover_b)
    for lp in LOOPS:
        assert set(lp.model_states) <= set(STATE_NAMES) and lp.input in INPUT_NAMES
        a, b = subs[lp.name]
        assert a.shape == (lp.n_plant, lp.n_plant) and np.any(b != 0.0)
    assert sorted(s for lp in LOOPS for s in lp.model_states) == sorted(STATE_NAMES)


def test_declaration_is_consistent():
    assert [lp.index for lp in LOOPS] == list(range(len(LOOPS)))
    assert POSITION_LOOPS == ("roll", "pitch", "vertical") == INTERNAL_MODEL_LOOPS
    words = [s.word for lp in LOOPS for s in lp.states]
    assert len(words) == len(set(words)), "each measured word feeds one loop state"
    outputs = [lp.output_word for lp in LOOPS]
    assert outputs == ["torque_nm[0]", "torque_nm[1]", "torque_nm[2]", "thrust_n"]


def test_config_has_one_weights_table_per_declared_loop():
    names = [f.name for f in dataclasses.fields(LLC)][:len(LOOPS)]
    assert tuple(names) == LOOP_ORDER
    docs = {f.name: f.metadata["doc"] for f in dataclasses.fields(LLC)}
    assert docs["roll"] == "lateral (y) loop: [e_y, v_y, phi, phi_dot, eta1..3]"


@pytest.mark.parametrize("lp", LOOPS, ids=LOOP_ORDER)
@pytest.mark.parametrize("delta", [-1, 1])
def test_wrong_q_length_names_the_loop_and_the_declared_length(lp, delta):
    m = re.search(rf"^{lp.name} = \{{ q = \[([^\]]*)\]", TEXT, flags=re.M)
    q = [float(v) for v in m.group(1).split(",")]
    q = q + [1.0] if delta > 0 else q[:-1]
    text = TEXT[:m.start(1)] + ", ".join(map(str, q)) + TEXT[m.end(1):]
    with pytest.raises(ConfigError) as err:
        parse_config(text)
    msg = str(err.value)
    assert msg.startswith(f"llc.{lp.name}.q: expected {lp.n_state} entries")
    assert ", ".join(lp.state_names) in msg and f"got {lp.n_state + delta}" in msg


def test_a_malformed_declaration_is_refused():
    pos = PlantState("e", "x", "position", "pos_ned_m", 0)
    vel = PlantState("v", "vx", "velocity", "vel_ned_mps", 0)
    with pytest.raises(ValueError, match="roles"):
        LoopStructure("bad", 0, "", (pos, pos), "T", "thrust", 0, INTERNAL_MODEL_ORDER)
    with pytest.raises(ValueError, match="position error first"):
        LoopStructure("bad", 0, "", (vel, pos), "T", "thrust", 0, INTERNAL_MODEL_ORDER)
    with pytest.raises(ValueError, match="order"):
        LoopStructure("bad", 0, "", (pos, vel), "T", "thrust", 0, 2)


def test_controller_spec_shows_the_declared_loops():
    from pathlib import Path

    from arva_es.design.loop_structure import loops_markdown
    spec = Path(__file__).resolve().parents[2] / "firmware" / "CONTROLLER.md"
    assert loops_markdown() in spec.read_text()
