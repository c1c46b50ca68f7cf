"""Garbage in, safe out: the flown code (SIL build) under random bit patterns, NaN, Inf,
absurd magnitudes and dropouts keeps every output finite and inside the actuator limits."""

import numpy as np
import pytest

from arva_es.host_sim.controllers.protocol import INPUT_DTYPE, STATE_DTYPE, STATUS_INPUT_INVALID


@pytest.fixture(scope="module")
def sil(paper_design):
    from arva_es.host_sim.controllers.sil import SILController
    return SILController(paper_design)


def _garbage(rng, n, start):
    """A plausible flight with a fraction of the words replaced by hostile values."""
    inp = np.zeros(n, INPUT_DTYPE)
    inp["pos_ned_m"] = start
    inp["field_strength"] = 1e-6
    inp["arva_new"] = (np.arange(n) % 250) == 0
    words = inp.view(np.uint32).reshape(n, -1)
    hostile = np.array([0x7FC00000, 0xFFC00000, 0x7F800000, 0xFF800000, 0x7F7FFFFF, 0xFF7FFFFF,
                        0x00000001, 0x80000000, 0x00000000], dtype=np.uint32)
    mask = rng.random(words.shape) < 0.05
    mask[:, -1] = False                                  # arva_new stays a flag
    choice = rng.random(words.shape) < 0.5
    random_bits = rng.integers(0, 2**32, size=words.shape, dtype=np.uint64).astype(np.uint32)
    words[mask & choice] = random_bits[mask & choice]
    words[mask & ~choice] = rng.choice(hostile, size=int((mask & ~choice).sum()))
    return inp


@pytest.mark.slow
def test_outputs_stay_finite_and_inside_limits(paper_design, sil):
    rng = np.random.default_rng(7)
    lim = paper_design.limits
    inputs = _garbage(rng, 20000, paper_design.config.scenario.start_ned_m)
    sil.reset()
    invalid = 0
    for k in range(len(inputs)):
        out = sil.tick(inputs[k])
        assert np.isfinite(out["thrust_n"]) and np.all(np.isfinite(out["torque_nm"])), k
        assert lim.thrust_min_n <= out["thrust_n"] <= lim.thrust_max_n, k
        assert np.all(np.abs(out["torque_nm"]) <= np.asarray(lim.torque_max_nm, np.float32)), k
        assert np.all(np.isfinite(out["ref_ned_m"])), k
        invalid += bool(out["status"] & STATUS_INPUT_INVALID)
    state = sil.state()
    floats = [n for n in STATE_DTYPE.names if STATE_DTYPE.fields[n][0].base == np.float32]
    for name in floats:
        assert np.all(np.isfinite(state[name])), name
    assert 0.2 < invalid / len(inputs) < 0.9, "the garbage must hit both paths"
