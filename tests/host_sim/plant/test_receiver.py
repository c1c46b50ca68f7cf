"""The simulated receiver: dipole field, its symmetries, bounded EMI, sample-and-hold, dropouts."""

import numpy as np
import pytest

from arva_es.design.arva_field import dipole_field, field_magnitude


def test_field_magnitude_matches_closed_form():
    rng = np.random.default_rng(0)
    m = rng.standard_normal(3)
    m /= np.linalg.norm(m)
    p = rng.standard_normal((200, 3)) * 10
    np.testing.assert_allclose(np.linalg.norm(dipole_field(p, m), axis=1), field_magnitude(p, m), rtol=1e-12)


def test_field_symmetries():
    m = np.array([0.3, -0.4, np.sqrt(1 - 0.25)])
    p = np.array([3.0, -4.0, 12.0])
    np.testing.assert_allclose(dipole_field(-p, m), dipole_field(p, m), rtol=1e-14)
    for s in (0.5, 2.0, 7.0):
        np.testing.assert_allclose(dipole_field(s * p, m), dipole_field(p, m) / s**3, rtol=1e-12)
    # on the axis |h| = 2/(4 pi r^3), across it 1/(4 pi r^3)
    assert field_magnitude(5 * m, m) == pytest.approx(2 / (4 * np.pi * 125))
    ortho = np.cross(m, [1.0, 0.0, 0.0])
    ortho *= 5 / np.linalg.norm(ortho)
    assert field_magnitude(ortho, m) == pytest.approx(1 / (4 * np.pi * 125))


def test_noise_is_bounded_by_radius_and_fills_the_ball(paper_design):
    from arva_es.host_sim.plant.receiver import ArvaSensor
    s = ArvaSensor(paper_design, np.random.default_rng(3), bias=[0.0, 0.0, 0.0])
    pos = paper_design.geometry.victim_ned + [30.0, 0.0, 0.0]
    h0 = np.linalg.norm(s.field(pos))
    vals = np.array([s.measure(pos) for _ in range(4000)])
    r = s.noise_max
    assert r > 0
    assert np.all(np.abs(vals - h0) <= r * (1 + 1e-12))
    assert np.abs(vals - h0).max() > 0.8 * r        # really uses the whole radius


def test_bias_shifts_the_measurement(paper_design):
    from arva_es.host_sim.plant.receiver import ArvaSensor
    bias = np.array(paper_design.config.sim.arva_bias)
    s = ArvaSensor(paper_design, np.random.default_rng(0), noise_max=0.0)
    pos = np.array([0.0, 0.0, -6.0])
    assert s.measure(pos) == pytest.approx(np.linalg.norm(s.field(pos) + bias), rel=1e-14)


def test_sample_and_hold_with_dropouts_and_nan(paper_design):
    from arva_es.host_sim.plant.receiver import ArvaSensor
    n = paper_design.rates.ticks_per_arva
    dt = paper_design.rates.ts_llc
    s = ArvaSensor(paper_design, np.random.default_rng(1), dropouts=[(2.0, 4.0)], nan_windows=[(5.0, 6.0)])
    pos = np.array([0.0, 0.0, -6.0])
    flags, vals = [], []
    for k in range(8 * n):
        v, new = s.tick(k, k * dt, pos)
        flags.append(new)
        vals.append(v)
    flags = np.array(flags)
    assert list(np.nonzero(flags)[0]) == [0, n, 4 * n, 5 * n, 6 * n, 7 * n]
    assert vals[1] == vals[0] and np.isfinite(vals[0])
    assert np.isnan(vals[5 * n]) and np.isnan(vals[5 * n + 1])
    assert np.isfinite(vals[6 * n])


def test_ball_from_draws_is_uniform_in_ball():
    """uniform_in_ball_from on the draws of uniform_in_ball gives its vectors bit for bit."""
    from arva_es.host_sim.plant.receiver import uniform_in_ball, uniform_in_ball_from
    a = uniform_in_ball(np.random.default_rng(9), 2.5e-7, 50)
    rng = np.random.default_rng(9)
    b = uniform_in_ball_from(rng.standard_normal((50, 3)), rng.random(50), 2.5e-7)
    assert np.array_equal(a, b)
