"""The 2-lane plant tick (host_sim/plant/plant_pair.py) against two scalar ticks, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import require_tool


def test_rewrite_refuses_what_it_does_not_know():
    """A statement outside the known forms (another casadi, another plant) fails the build
    with a named error rather than flying other arithmetic."""
    from arva_es.host_sim.plant.plant_pair import PlantPairError, pair_source
    code = "static int casadi_f0(const casadi_real** arg, casadi_real** res) {\n  %s\n  return 0;\n}\n"
    ok = pair_source(code % "a0=(a1*a2);")
    assert "a0=(a1*a2);" in ok and "arva_plant_pair" in ok
    for statement in ("a0=tanh(a1);", "a0=(a1%a2);", "w[3]=a1;", "a0=(a1?a2:a3);"):
        with pytest.raises(PlantPairError):
            pair_source(code % statement)
    with pytest.raises(PlantPairError, match="no function"):
        pair_source("int f(void) { return 0; }\n")


def _ticks(mod, x, u, wind, pair: bool) -> list[np.ndarray]:
    """Plant ticks of the state rows ``x[0], x[1]`` under ``u[0], u[1]`` (pair: in two lanes)."""
    ffi = mod.ffi

    def ptr(a):
        return ffi.from_buffer("double[]", a, require_writable=True)

    out = [np.full(22, 7.0), np.full(12, 7.0), np.full(22, 7.0), np.full(12, 7.0)]
    mod.lib.cl_plant_ticks(ptr(wind), ptr(x[0].copy()), ptr(u[0].copy()), ptr(x[1].copy()), ptr(u[1].copy()),
                           *map(ptr, out), int(pair))
    return out


@pytest.mark.slow
def test_two_lanes_give_the_bits_of_two_scalar_ticks(paper_design):
    """Random states and commands (rotor commands above the limit and below zero, rotor
    thrusts either side of the command: both first-order rates), with signed zeros,
    subnormals and large numbers, different in the two lanes: each lane is the scalar tick of
    its state, word for word.  Non-finite inputs (which a flight never hands the plant: the
    loop stops on a non-finite command, and the clipped rotor forces keep the state finite)
    give NaN and infinity where the scalar tick does, the finite words the same."""
    require_tool("gcc", "the compiled loop is C")
    from arva_es.host_sim.loops.compiled_loop import load_module
    from arva_es.host_sim.plant.quadrotor import PlantParameters, initial_state
    mod = load_module(paper_design)
    par = PlantParameters.from_design(paper_design)
    rng = np.random.default_rng(7)
    wind = np.array([3.0, -1.0, 0.5])
    n = 300
    x = np.stack([initial_state(par, rng.normal(0, 20, 3), vel_ned=rng.normal(0, 3, 3)) for _ in range(2 * n)])
    x[:, 6:15] += rng.normal(0, 0.05, (2 * n, 9))                 # not quite a rotation
    x[:, 15:18] = rng.normal(0, 2, (2 * n, 3))
    x[:, 18:22] *= rng.uniform(0.0, 2.5, (2 * n, 4))
    u = np.column_stack([rng.uniform(-5, 40, 2 * n), rng.normal(0, 1.5, (2 * n, 3))])
    extreme = np.array([0.0, -0.0, 1e6, -1e6, -1e-300, 5e-324, np.nan, np.inf, -np.inf])
    for i in range(0, 2 * n, 5):                                   # an extreme value somewhere
        (x if i % 2 else u)[i, rng.integers(0, 22 if i % 2 else 4)] = extreme[(i // 5) % len(extreme)]
    exact = nan = 0
    for j in range(n):
        pair = _ticks(mod, x[2 * j:2 * j + 2], u[2 * j:2 * j + 2], wind, True)
        scalar = _ticks(mod, x[2 * j:2 * j + 2], u[2 * j:2 * j + 2], wind, False)
        if all(np.isfinite(b).all() for b in scalar):
            assert [a.tobytes() for a in pair] == [b.tobytes() for b in scalar], j
            exact += 1
        else:                       # which NaN (sign, payload) x86 returns depends on operand order
            for a, b in zip(pair, scalar):
                np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
                np.testing.assert_array_equal(a[~np.isnan(a)], b[~np.isnan(b)])
            nan += 1
    assert exact > n // 2 and nan > 0, (exact, nan)
