"""Actuator geometry of the vehicle: the X mixer and the thrust/torque limits it implies."""

from __future__ import annotations

from dataclasses import dataclass

import math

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


def allocator_torque_per_unit(mixer: np.ndarray, rotor_max_n: float) -> tuple[float, float, float]:
    """Torque (N m) about each body axis that PX4 produces for a normalised torque setpoint of 1.

    PX4's multicopter control allocator (``ControlAllocationPseudoInverse`` with
    ``normalize_rpy``) takes the pseudo-inverse ``P`` of the actuator effectiveness matrix
    and divides the roll and pitch columns by ``sqrt(max(|P_roll|^2, |P_pitch|^2) / (n/2))``
    and the yaw column by ``max(P_yaw)``.  Because ``B P = I``, a normalised torque of 1 about
    an axis then yields ``1 / scale`` of physical torque.  The effectiveness is built from
    the configured rotor geometry with the rotor thrust at full command equal to the design's
    ``rotor_max_n`` (PX4: ``CA_ROTORi_CT``, linear thrust model ``THR_MDL_FAC = 0``) and
    ``CA_ROTORi_KM`` = +-moment_constant.  See the module README for the parameters this
    assumes.

    Parameters
    ----------
    mixer : ndarray
        :func:`mixer_matrix` (rows T, tau_x, tau_y, tau_z per unit rotor thrust).
    rotor_max_n : float
        Rotor thrust at full command, N.

    Returns
    -------
    tuple of float
        ``(roll, pitch, yaw)`` in N m per unit normalised torque.
    """
    b = np.asarray(mixer, dtype=float) * rotor_max_n  # rows T, tx, ty, tz
    n = b.shape[1]
    p = np.linalg.pinv(b[[1, 2, 3, 0], :])  # columns: roll, pitch, yaw, thrust
    s_rp = math.sqrt(max(float(p[:, 0] @ p[:, 0]), float(p[:, 1] @ p[:, 1])) / (n / 2.0))
    s_yaw = float(np.max(p[:, 2]))
    if not (s_rp > 0.0 and s_yaw > 0.0):
        raise ValueError("the mixer gives no roll/pitch or yaw authority")
    return (1.0 / s_rp, 1.0 / s_rp, 1.0 / s_yaw)


def rotor_lag_gains(vehicle, ts: float) -> tuple[float, float]:
    """Per-tick gains ``1 - exp(-ts / tau)`` of the first-order rotor lag spinning up and down:
    the controller's model of what its rotors deliver (firmware/CONTROLLER.md, "Blind ticks")."""
    return (1.0 - math.exp(-ts / vehicle.motor_tau_up_s), 1.0 - math.exp(-ts / vehicle.motor_tau_down_s))
