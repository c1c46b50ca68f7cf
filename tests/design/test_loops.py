"""LQR gains against an independent DARE solution; exact tracking of a biased sinusoid."""

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

POSITION = ("roll", "pitch", "vertical")


@pytest.mark.parametrize("name", ["roll", "pitch", "yaw", "vertical"])
def test_gain_matches_independent_dare(paper_design, name):
    lp = paper_design.loops[name]
    a, b, q, r = lp.a_aug, lp.b_aug, lp.q, np.array([[lp.r]])
    p = solve_discrete_are(a, b, q, r)
    k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
    np.testing.assert_allclose(lp.gain, k, rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize("name", POSITION)
def test_linear_loop_tracks_biased_sinusoid_exactly(paper_design, name):
    """float64 simulation of the discrete loop in error coordinates (paper): r = b + A sin(w t)."""
    lp = paper_design.loops[name]
    omega, ts = paper_design.es.omega, lp.ts
    n = lp.a_d.shape[0]
    amp, bias = 3.0, 7.0
    x_abs = np.zeros(n)          # plant state with absolute position in x_abs[0]
    eta = np.zeros(3)
    steps = int(120.0 / ts)
    err = np.empty(steps)
    for k in range(steps):
        ref = bias + amp * np.sin(omega * k * ts)
        e = x_abs[0] - ref
        z = np.concatenate([[e], x_abs[1:], eta])
        u = -(lp.gain @ z)[0]
        err[k] = e
        x_abs = lp.a_d @ x_abs + lp.b_d[:, 0] * u
        eta = lp.im_phi_d @ eta + lp.im_g_d[:, 0] * e
    tail = np.abs(err[-int(2 * np.pi / omega / ts):])
    assert tail.max() < 1e-6 * amp, f"{name}: steady-state error {tail.max():.2e}"
    assert np.abs(err[:100]).max() > 0.5, "the test must start away from the reference"


def test_without_internal_model_the_error_does_not_vanish(paper_design):
    """Control: the same loop with the model's states ignored keeps a sizeable error."""
    lp = paper_design.loops["roll"]
    omega, ts = paper_design.es.omega, lp.ts
    n = lp.a_d.shape[0]
    x_abs = np.zeros(n)
    errs = []
    for k in range(int(60.0 / ts)):
        ref = 3.0 * np.sin(omega * k * ts)
        z = np.concatenate([[x_abs[0] - ref], x_abs[1:]])
        u = -(lp.gain[0, :n] @ z)
        errs.append(x_abs[0] - ref)
        x_abs = lp.a_d @ x_abs + lp.b_d[:, 0] * u
    assert np.max(np.abs(errs[-500:])) > 1e-3
