"""Actuator geometry of the vehicle: the X mixer and the thrust/torque limits it implies."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog


def mixer_matrix(vehicle) -> np.ndarray:
    """``[T, tau_x, tau_y, tau_z] = M f`` for rotor thrusts ``f`` (FRD body, thrust along -z).

    A rotor at ``(x, y)`` pushing ``f`` upwards gives ``tau = (-y f, x f, 0)``; its reaction
    torque is ``spin * moment_constant * f`` about z.
    """
    xy = np.asarray(vehicle.rotor_xy_m, dtype=float)
    spin = np.asarray(vehicle.rotor_spin, dtype=float)
    return np.vstack([np.ones(4), -xy[:, 1], xy[:, 0], spin * vehicle.moment_constant])


@dataclass(frozen=True)
class ActuatorLimits:
    """Saturation limits of the controller outputs, with the configured margins applied."""

    rotor_max_n: float
    hover_thrust_n: float
    thrust_min_n: float
    thrust_max_n: float
    torque_max_nm: tuple[float, float, float]
    torque_authority_nm: tuple[float, float, float]


def actuator_limits(vehicle, torque_margin: float, thrust_margin: float) -> ActuatorLimits:
    """Thrust range and, at hover thrust, the largest torque about each axis alone.

    The torque authority is a linear programme (scipy's HiGHS): maximise ``|tau_i|`` with
    ``T = M g``, the other torques zero, and every rotor in ``[0, f_max]``.
    """
    m = mixer_matrix(vehicle)
    f_max = vehicle.rotor_constant * vehicle.max_rotor_speed_rad_s**2
    hover = vehicle.mass_kg * vehicle.gravity_mps2
    authority = []
    for axis in (1, 2, 3):
        best = []
        for sign in (1.0, -1.0):
            rows = [0] + [a for a in (1, 2, 3) if a != axis]
            res = linprog(-sign * m[axis], A_eq=m[rows], b_eq=[hover, 0.0, 0.0],
                          bounds=[(0.0, f_max)] * 4, method="highs")
            best.append(abs(m[axis] @ res.x) if res.status == 0 else 0.0)
        authority.append(min(best))
    total = 4.0 * f_max
    return ActuatorLimits(
        rotor_max_n=f_max, hover_thrust_n=hover,
        thrust_min_n=thrust_margin * total, thrust_max_n=(1.0 - thrust_margin) * total,
        torque_max_nm=tuple((1.0 - torque_margin) * a for a in authority),
        torque_authority_nm=tuple(authority))
