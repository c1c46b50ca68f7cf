"""The first-order bias sensitivity of the EMI-bias study against the fit it linearises."""

import numpy as np
from scipy.optimize import least_squares

from arva_es.host_sim.studies import emi_bias


def _samples(theta, bias, rng):
    """Samples on two orbits 8 m above a transmitter, y = |h + bias|^(-1/3), unit weights."""
    ang = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    p = np.concatenate([np.stack([r * np.cos(ang) + dx, r * np.sin(ang), np.zeros_like(ang)], 1)
                        for r, dx in ((6.0, 0.0), (3.0, 2.0))])
    t, az, el, c = theta[:3], theta[3], theta[4], theta[5]
    m = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    d = p - t
    r = np.linalg.norm(d, axis=1)
    dh = d / r[:, None]
    field = (1.0 / (c ** 3 * r ** 3))[:, None] * (3.0 * (dh @ m)[:, None] * dh - m[None, :])
    return p, np.linalg.norm(field + bias, axis=1) ** (-1.0 / 3.0)


def _fit6(p, y, theta0):
    def res(th):
        m = np.array([np.cos(th[4]) * np.cos(th[3]), np.cos(th[4]) * np.sin(th[3]), np.sin(th[4])])
        d = p - th[:3]
        r = np.linalg.norm(d, axis=1)
        g = 1.0 + 3.0 * (d @ m / r) ** 2
        return th[5] * r * g ** (-1.0 / 6.0) - y
    return least_squares(res, theta0, method="lm", xtol=1e-14, ftol=1e-14).x


def test_bias_sensitivity_predicts_the_fits_shift():
    theta = np.array([1.0, -0.5, 8.0, 0.4, 0.3, (4 * np.pi) ** (1 / 3)])
    rng = np.random.default_rng(0)
    p, y0 = _samples(theta, np.zeros(3), rng)
    bias = np.array([3e-6, -2e-6, 1e-6])          # small against |h| ~ 1e-3 at 8 m
    _, y1 = _samples(theta, bias, rng)
    fit0, fit1 = _fit6(p, y0, theta), _fit6(p, y1, theta)
    assert np.allclose(fit0, theta, atol=1e-9)
    state = {"n_fit": len(y0), "fit_p": p.ravel(), "fit_y": y0, "fit_w": np.ones_like(y0), "best": theta}
    sens, _ = emi_bias.bias_sensitivity(emi_bias.fit_rows(state), 0.0)
    predicted = sens @ bias
    actual = fit1[:2] - fit0[:2]
    assert np.linalg.norm(actual) > 1e-3            # the bias does move the fit
    assert np.linalg.norm(predicted - actual) < 0.05 * np.linalg.norm(actual)
