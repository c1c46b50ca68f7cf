"""ZOH against the matrix-exponential definition; Tustin poles of the internal model."""

import control
import numpy as np
import pytest
from scipy.linalg import expm

from arva_es.design.discretize import first_order_tustin, tustin, zoh
from arva_es.design.loops import internal_model


def test_zoh_equals_matrix_exponential(paper_design):
    for name, loop in paper_design.loops.items():
        n = loop.a_c.shape[0]
        block = np.zeros((n + 1, n + 1))
        block[:n, :n] = loop.a_c
        block[:n, n:] = loop.b_c
        e = expm(block * loop.ts)
        np.testing.assert_allclose(loop.a_d, e[:n, :n], rtol=0, atol=1e-13, err_msg=name)
        np.testing.assert_allclose(loop.b_d, e[:n, n:], rtol=1e-12, atol=1e-16, err_msg=name)


def test_zoh_of_a_stable_first_order_system():
    a, b = zoh(np.array([[-2.0]]), np.array([[3.0]]), 0.1)
    assert np.isclose(a[0, 0], np.exp(-0.2), rtol=1e-14)
    assert np.isclose(b[0, 0], 1.5 * (1 - np.exp(-0.2)), rtol=1e-13)


def test_tustin_internal_model_poles_exactly_on_the_dither(paper_design):
    omega = paper_design.es.omega
    ts = paper_design.rates.ts_llc
    for name in ("roll", "pitch", "vertical"):
        ev = np.linalg.eigvals(paper_design.loops[name].im_phi_d)
        ev = ev[np.argsort(np.angle(ev))]
        np.testing.assert_allclose(ev, [np.exp(-1j * omega * ts), 1.0, np.exp(1j * omega * ts)],
                                   rtol=0, atol=1e-14)


def test_tustin_without_prewarp_misses_omega():
    """Prewarping is what puts the pole on omega: plain Tustin is measurably off."""
    omega, ts = 0.65, 0.1
    phi, g = internal_model(omega)
    ev_plain = np.linalg.eigvals(tustin(phi, g, ts)[0])
    ev_warp = np.linalg.eigvals(tustin(phi, g, ts, prewarp_rad_s=omega)[0])
    f_plain = np.max(np.angle(ev_plain)) / ts
    f_warp = np.max(np.angle(ev_warp)) / ts
    assert abs(f_warp - omega) < 1e-12
    assert abs(f_plain - omega) > 1e-5


def test_first_order_tustin_formula():
    tau, ts = 20.0, 0.1
    a, b = first_order_tustin(tau, ts)
    assert np.isclose(a, (2 * tau - ts) / (2 * tau + ts), rtol=1e-15)
    assert np.isclose(b, ts / (2 * tau + ts), rtol=1e-14)


@pytest.mark.parametrize("tau, ts", [(20.0, 0.1), (1000.0, 0.01), (0.1, 1.0), (0.796, 1.0)])
def test_first_order_tustin_agrees_with_python_control(tau, ts):
    """The closed form is python-control's bilinear map, without its rounding noise."""
    d = control.sample_system(control.tf([1.0], [tau, 1.0]), ts, method="tustin")
    num = np.atleast_1d(np.squeeze(d.num[0][0]))
    den = np.atleast_1d(np.squeeze(d.den[0][0]))
    a, b = first_order_tustin(tau, ts)
    assert a == pytest.approx(-den[1] / den[0], rel=1e-14)
    assert b == pytest.approx(num[0] / den[0], rel=1e-10)
    assert b == pytest.approx(num[1] / den[0], rel=1e-10)
