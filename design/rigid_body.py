"""The paper's nonlinear quadrotor model (eq. UAV_NL_model), written once in casadi.

State ``x = [p (NED, m), v (NED, m/s), phi, theta, psi (ZYX, rad), omega (body FRD, rad/s)]``,
input ``u = [T (N), tau_x, tau_y, tau_z (N m)]``.  The design linearises it at hover; the host
simulator integrates the same expressions (one model, two uses).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .loop_structure import LOOPS

STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "wx", "wy", "wz")
INPUT_NAMES = ("T", "tau_x", "tau_y", "tau_z")


def rotation_zyx(phi, theta, psi):
    """iR = Rz(psi) Ry(theta) Rx(phi), from body to inertial (casadi or numpy scalars)."""
    lib = ca if isinstance(phi, (ca.SX, ca.MX)) else np
    c, s = lib.cos, lib.sin
    rx = [[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]]
    ry = [[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]]
    rz = [[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]]
    if lib is ca:
        return ca.mtimes([ca.vertcat(*[ca.horzcat(*r) for r in m]) for m in (rz, ry, rx)])
    return np.array(rz, dtype=float) @ np.array(ry, dtype=float) @ np.array(rx, dtype=float)


def skew(w):
    """S(w) of the paper's notation: S(a) b = a x b."""
    return ca.vertcat(ca.horzcat(0, -w[2], w[1]), ca.horzcat(w[2], 0, -w[0]), ca.horzcat(-w[1], w[0], 0))


def euler_rates_matrix(phi, theta):
    """W such that [phi', theta', psi'] = W omega_body for ZYX angles."""
    c, s, t = ca.cos, ca.sin, ca.tan
    return ca.vertcat(ca.horzcat(1, s(phi) * t(theta), c(phi) * t(theta)),
                      ca.horzcat(0, c(phi), -s(phi)),
                      ca.horzcat(0, s(phi) / c(theta), c(phi) / c(theta)))


def newton_euler(mass: float, inertia, gravity: float) -> ca.Function:
    """Continuous dynamics ``f(x, u) -> x_dot`` of the rigid body (paper eq. a-c).

    Parameters
    ----------
    mass : float
        M in kg.
    inertia : sequence of 3 floats
        diag(J) in kg m^2.
    gravity : float
        g in m/s^2.

    Returns
    -------
    casadi.Function
        ``f(x[12], u[4]) -> xdot[12]``.
    """
    x = ca.SX.sym("x", 12)
    u = ca.SX.sym("u", 4)
    v, eul, w = x[3:6], x[6:9], x[9:12]
    rot = rotation_zyx(eul[0], eul[1], eul[2])
    e3 = ca.DM([0, 0, 1])
    J = ca.diag(ca.DM(list(inertia)))
    acc = (-u[0] * ca.mtimes(rot, e3)) / mass + gravity * e3
    eul_dot = ca.mtimes(euler_rates_matrix(eul[0], eul[1]), w)
    w_dot = ca.solve(J, -ca.mtimes(skew(w), ca.mtimes(J, w)) + u[1:4])
    return ca.Function("newton_euler", [x, u], [ca.vertcat(v, acc, eul_dot, w_dot)], ["x", "u"], ["xdot"])


def hover_jacobians(f: ca.Function, mass: float, gravity: float) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians (A, B) of ``f`` at hover: zero velocity, level attitude, T = M g."""
    x = ca.SX.sym("x", 12)
    u = ca.SX.sym("u", 4)
    xd = f(x, u)
    jac = ca.Function("hover_jacobian", [x, u], [ca.jacobian(xd, x), ca.jacobian(xd, u)])
    x0 = np.zeros(12)
    u0 = np.array([mass * gravity, 0.0, 0.0, 0.0])
    a, b = jac(x0, u0)
    return np.array(a), np.array(b)


#: Which states and input of the 12-state model each decoupled subsystem uses (paper's
#: order), from the loop declaration (design/loop_structure.py).
SUBSYSTEMS = {lp.name: (lp.model_states, lp.input) for lp in LOOPS}


def decoupled_subsystems(a: np.ndarray, b: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Cut the hover linearisation into the four subsystems (RollDyn, PitchDyn, YawDyn, VertDyn).

    Raises
    ------
    ValueError
        If the linearisation couples a subsystem to states outside it (the model is wrong).
    """
    out = {}
    for name, (states, inp) in SUBSYSTEMS.items():
        idx = [STATE_NAMES.index(s) for s in states]
        j = INPUT_NAMES.index(inp)
        rest = [i for i in range(12) if i not in idx]
        if np.any(np.abs(a[np.ix_(idx, rest)]) > 1e-12):
            raise ValueError(f"{name} subsystem is coupled to other states at hover")
        out[name] = (a[np.ix_(idx, idx)].copy(), b[idx, j].reshape(-1, 1).copy())
    return out
