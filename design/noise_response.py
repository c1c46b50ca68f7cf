"""What the configured estimator noise does to the actuators: the stationary covariance of
the linear closed loop driven by white measurement noise (discrete Lyapunov equation).

Each loop measures ``z_meas = z + n`` with ``n`` white, one independent draw per tick and
state (``sim.noise_*``: the position error, velocity, angle and rate words; the internal
model is the controller's own state and carries no noise).  With ``u = -K z_meas`` and the
internal model driven by the measured error,

    z+ = (A - B K) z + (-B K_p + G_e) n,     u = -K z - K_p n,

where ``K_p`` is K on the plant states and ``G_e`` feeds the position-error noise into the
internal model.  The stationary covariance ``P`` solves ``P = A_cl P A_cl^T + B_n N B_n^T``.
Inside the saturations the cascade is exactly this law (firmware/CONTROLLER.md), so the
standard deviations here are those of the flown torque and tilt until they reach the
limits; a configuration whose noise alone keeps the torque or the tilt near its limit
flies saturated (measured: 10x the realistic noise), which is what the check predicts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_lyapunov

#: Noise sigma of each plant-state role, from ``sim.noise_*``.
_ROLE_SIGMA = {"position": "noise_position_m", "velocity": "noise_velocity_mps",
               "angle": "noise_angle_rad", "rate": "noise_rate_rps"}


@dataclass(frozen=True)
class NoiseResponse:
    """Stationary standard deviations of one loop under the configured estimator noise."""

    name: str
    input_std: float          # torque (N m) or thrust (N) about its operating point
    angle_std: float | None   # the loop's true angle, rad (roll/pitch; None otherwise)


def noise_response(loop, structure, sim) -> NoiseResponse:
    """:class:`NoiseResponse` of one loop.

    Parameters
    ----------
    loop : design.loops.LoopDesign
    structure : design.loop_structure.LoopStructure
        Which state has which role (the noise of each).
    sim : design.config.Sim
        ``noise_position_m`` ... ``noise_rate_rps``.
    """
    n_p = structure.n_plant
    sig = np.array([getattr(sim, _ROLE_SIGMA[s.role]) for s in structure.states], dtype=float)
    k = np.asarray(loop.gain, dtype=float)
    m = loop.a_aug.shape[0]
    b_n = -loop.b_aug @ k[:, :n_p]
    if loop.has_internal_model:                       # the model integrates the measured error
        b_n[n_p:, 0] += np.asarray(loop.im_g_d, dtype=float).ravel()
    q = b_n @ np.diag(sig ** 2) @ b_n.T
    p = solve_discrete_lyapunov(np.asarray(loop.closed_loop, dtype=float), q)
    p = 0.5 * (p + p.T)
    k_p = k[:, :n_p]
    var_u = (k @ p @ k.T + k_p @ np.diag(sig ** 2) @ k_p.T).item()
    ang = None
    roles = [s.role for s in structure.states]
    if "angle" in roles and "position" in roles:
        i = roles.index("angle")
        ang = float(np.sqrt(max(p[i, i], 0.0)))
    assert p.shape == (m, m)
    return NoiseResponse(name=loop.name, input_std=float(np.sqrt(max(var_u, 0.0))), angle_std=ang)
