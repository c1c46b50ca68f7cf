"""The casadi Newton-Euler model linearised at hover gives the paper's four subsystems."""

import numpy as np

from arva_es.design.rigid_body import decoupled_subsystems, hover_jacobians, newton_euler


def test_hover_linearisation_equals_paper_equations(paper_design):
    v = paper_design.config.vehicle
    g, m = v.gravity_mps2, v.mass_kg
    jx, jy, jz = v.inertia_kgm2
    f = newton_euler(m, v.inertia_kgm2, g)
    subs = decoupled_subsystems(*hover_jacobians(f, m, g))
    chain4 = lambda s: np.array([[0, 1, 0, 0], [0, 0, s * g, 0], [0, 0, 0, 1], [0, 0, 0, 0.0]])  # noqa: E731
    # eq. RollDyn: [y, v_y, phi, phi_dot], input tau_x / J_x
    np.testing.assert_allclose(subs["roll"][0], chain4(+1), atol=1e-12)
    np.testing.assert_allclose(subs["roll"][1].ravel(), [0, 0, 0, 1 / jx], atol=1e-12)
    # eq. PitchDyn: -g coupling
    np.testing.assert_allclose(subs["pitch"][0], chain4(-1), atol=1e-12)
    np.testing.assert_allclose(subs["pitch"][1].ravel(), [0, 0, 0, 1 / jy], atol=1e-12)
    # eq. YawDyn
    np.testing.assert_allclose(subs["yaw"][0], [[0, 1], [0, 0]], atol=1e-12)
    np.testing.assert_allclose(subs["yaw"][1].ravel(), [0, 1 / jz], atol=1e-12)
    # eq. VertDyn: -1/M (T - T*)
    np.testing.assert_allclose(subs["vertical"][0], [[0, 1], [0, 0]], atol=1e-12)
    np.testing.assert_allclose(subs["vertical"][1].ravel(), [0, -1 / m], atol=1e-12)


def test_hover_is_an_equilibrium(paper_design):
    v = paper_design.config.vehicle
    f = newton_euler(v.mass_kg, v.inertia_kgm2, v.gravity_mps2)
    x = np.zeros(12)
    x[:3] = [3.0, -2.0, -6.0]
    xd = np.array(f(x, [v.mass_kg * v.gravity_mps2, 0, 0, 0])).ravel()
    np.testing.assert_allclose(xd, 0.0, atol=1e-12)
