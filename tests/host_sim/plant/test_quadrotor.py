"""The plant: hover, free fall, torque signs, conservation and the agreement with the design model."""

import numpy as np
import pytest

from tests.conftest import require_tool


@pytest.fixture(scope="module")
def make_plant(paper_design):
    require_tool("gcc", "the plant step is compiled C")
    from arva_es.host_sim.plant.quadrotor import Quadrotor
    return lambda **kw: Quadrotor(paper_design, **kw)


def test_hover_jacobian_matches_design(paper_design):
    from arva_es.host_sim.plant.quadrotor import tangent_hover_jacobians
    v = paper_design.config.vehicle
    a, b = tangent_hover_jacobians(v.mass_kg, v.inertia_kgm2, v.gravity_mps2)
    np.testing.assert_allclose(a, paper_design.hover_a, atol=1e-12)
    np.testing.assert_allclose(b, paper_design.hover_b, atol=1e-12)


def test_compiled_step_equals_casadi_graph(make_plant):
    from arva_es.host_sim.plant.quadrotor import tick_function
    plant = make_plant()
    plant.reset([1.0, 2.0, -3.0], vel_ned=[0.5, -0.2, 0.1], rates=[0.3, -0.2, 0.1])
    x0 = plant.x.copy()
    u = [16.0, 0.05, -0.03, 0.01]
    x_ref, meas_ref = tick_function(plant.par)(x0, u, plant.wind)
    meas = plant.step(u[0], u[1:])
    np.testing.assert_allclose(plant.x, np.asarray(x_ref).ravel(), rtol=0, atol=1e-14)
    np.testing.assert_allclose(meas, np.asarray(meas_ref).ravel(), rtol=0, atol=1e-14)


def test_hover_equilibrium_holds(make_plant, paper_design):
    plant = make_plant()
    plant.reset([0.0, 0.0, -6.0])
    hover = paper_design.limits.hover_thrust_n
    for _ in range(2500):                       # 10 s
        plant.step(hover, (0.0, 0.0, 0.0))
    assert np.linalg.norm(plant.x[0:3] - [0.0, 0.0, -6.0]) < 1e-6
    assert np.linalg.norm(plant.x[3:6]) < 1e-6


def test_free_fall_with_linear_drag(make_plant, paper_design):
    """Zero thrust from rotors at rest: v_z(t) = (M g / c)(1 - exp(-c t / M)), z by integration."""
    plant = make_plant()
    plant.reset([0.0, 0.0, 0.0], rotor=np.zeros(4))
    m, g, c = plant.par.mass, plant.par.gravity, plant.par.drag
    n = 500
    for _ in range(n):
        plant.step(0.0, (0.0, 0.0, 0.0))
    t = n * plant.par.dt
    vz = m * g / c * (1 - np.exp(-c * t / m))
    z = m * g / c * (t - m / c * (1 - np.exp(-c * t / m)))
    assert plant.x[5] == pytest.approx(vz, rel=1e-9)
    assert plant.x[2] == pytest.approx(z, rel=1e-9)
    nodrag = make_plant(drag=0.0)
    nodrag.reset([0.0, 0.0, 0.0], rotor=np.zeros(4))
    nodrag.step(0.0, (0.0, 0.0, 0.0))
    assert nodrag.x[5] == pytest.approx(g * nodrag.par.dt, rel=1e-12)


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_torque_gives_rate_of_same_sign(make_plant, paper_design, axis, sign):
    plant = make_plant()
    plant.reset([0.0, 0.0, -6.0])
    tau = np.zeros(3)
    tau[axis] = sign * 0.2
    for _ in range(25):                          # 0.1 s, through mixer and rotor lag
        plant.step(paper_design.limits.hover_thrust_n, tau)
    rates = plant.x[15:18]
    assert sign * rates[axis] > 0.05
    others = np.delete(rates, axis)
    # Rotors spin up faster than down (tau_up < tau_down), so a yaw command briefly leaves
    # a small roll/pitch torque; a sign or mixer error would give cross rates of order 1.
    assert np.all(np.abs(others) < 0.03 * abs(rates[axis]))


def test_rotor_clipping_limits_thrust(make_plant):
    plant = make_plant()
    plant.reset([0.0, 0.0, -6.0])
    for _ in range(250):
        plant.step(1000.0, (0.0, 0.0, 0.0))
    np.testing.assert_allclose(plant.x[18:22], plant.par.rotor_max_n, rtol=1e-9)


def test_rotation_stays_orthonormal_and_energy_conserved(make_plant, paper_design):
    """Torque-free spin (all rotors at hover): rotational energy and |J w| are invariants."""
    plant = make_plant(drag=0.0)
    w0 = np.array([1.0, -0.7, 2.0])
    plant.reset([0.0, 0.0, -6.0], rates=w0)
    J = np.diag(plant.par.inertia)
    e0, l0 = 0.5 * w0 @ J @ w0, np.linalg.norm(J @ w0)
    for _ in range(2500):                        # 10 s, ~3 turns
        plant.step(paper_design.limits.hover_thrust_n, (0.0, 0.0, 0.0))
    w = plant.x[15:18]
    r = plant.rotation
    assert np.abs(r.T @ r - np.eye(3)).max() < 1e-12
    assert abs(0.5 * w @ J @ w - e0) / e0 < 1e-9
    assert abs(np.linalg.norm(J @ w) - l0) / l0 < 1e-9


def test_non_finite_command_is_refused(make_plant):
    plant = make_plant()
    with pytest.raises(ValueError, match="non-finite"):
        plant.step(float("nan"), (0.0, 0.0, 0.0))


def test_euler_extraction_round_trip():
    from arva_es.design.rigid_body import rotation_zyx
    from arva_es.host_sim.plant.quadrotor import euler_zyx_from_rotation
    for eul in ([0.1, -0.2, 0.3], [-1.0, 1.2, -2.9], [0.0, 0.0, 3.1]):
        np.testing.assert_allclose(euler_zyx_from_rotation(rotation_zyx(*eul)), eul, atol=1e-12)
