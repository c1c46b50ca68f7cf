"""The four low-level loops: discrete plant, Tustin internal model, augmented system, LQR gain.

Each loop is regulated in error coordinates as in the paper: the position state is the
tracking error ``e = p - p_ref`` and the internal model ``eta' = Phi eta + G e`` (poles at
0 and +-j omega) makes a biased sinusoid at omega trackable with zero steady-state error.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from arva_es.errors import ConfigError

from .discretize import tustin, zoh
from .loop_structure import INTERNAL_MODEL_ORDER, LoopStructure


def internal_model(omega: float) -> tuple[np.ndarray, np.ndarray]:
    """Phi(omega) and G of the paper: a chain with eigenvalues 0, +-j omega, driven by e."""
    phi = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, -omega**2, 0.0]])
    g = np.array([[0.0], [0.0], [1.0]])
    assert phi.shape == (INTERNAL_MODEL_ORDER, INTERNAL_MODEL_ORDER)
    return phi, g


def _frozen(a) -> np.ndarray:
    arr = np.array(a, dtype=float)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class LoopDesign:
    """One loop: continuous and discrete plant, internal model, gain and closed loop.

    ``gain`` is K in ``u = -K z`` with ``z = [plant states, internal-model states]``.
    ``im_delta`` is ``Phi_d - I``, the form the firmware uses.
    """

    name: str
    state_names: tuple[str, ...]
    input_name: str
    a_c: np.ndarray
    b_c: np.ndarray
    a_d: np.ndarray
    b_d: np.ndarray
    im_phi_d: np.ndarray | None
    im_g_d: np.ndarray | None
    a_aug: np.ndarray
    b_aug: np.ndarray
    q: np.ndarray
    r: float
    gain: np.ndarray
    closed_loop: np.ndarray
    u_min: float
    u_max: float
    u_offset: float
    ts: float

    @property
    def has_internal_model(self) -> bool:
        return self.im_phi_d is not None

    @property
    def im_delta(self) -> np.ndarray:
        return _frozen(self.im_phi_d - np.eye(self.im_phi_d.shape[0]))

    @property
    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.closed_loop)

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(self.poles)))


def design_loop(structure: LoopStructure, a_c, b_c, ts, omega, q_diag, r,
                u_min, u_max, u_offset=0.0) -> LoopDesign:
    """Discretise one subsystem, append the internal model and solve the discrete LQR.

    Parameters
    ----------
    structure : LoopStructure
        The loop's declaration: name, states (position error first where there is one),
        input and internal-model order (design/loop_structure.py).
    a_c, b_c : ndarray
        Continuous plant (n x n, n x 1).
    ts : float
        Low-level sample period in s (ZOH for the plant, Tustin prewarped at omega for the model).
    omega : float
        Internal-model frequency, rad/s.
    q_diag : sequence of float
        Diagonal of Q over [plant states, internal-model states].
    r : float
        Input weight.
    u_min, u_max, u_offset : float
        Input saturation and the operating-point offset (hover thrust for the vertical loop).
    """
    name = structure.name
    a_d, b_d = zoh(a_c, b_c, ts)
    n = a_c.shape[0]
    if a_c.shape != (structure.n_plant, structure.n_plant) or b_c.shape != (structure.n_plant, 1):
        raise ValueError(f"{name} loop: plant {a_c.shape}, {b_c.shape} does not match its "
                         f"{structure.n_plant} declared states")
    m = structure.im_order
    if structure.has_internal_model:
        phi, g = internal_model(omega)
        phi_d, g_d = tustin(phi, g, ts, prewarp_rad_s=omega)
        # Phi's first column is zero (the integrator state feeds no other state), so Tustin's
        # Phi_d has e0 as its first column in exact arithmetic; the firmware relies on it
        # (its delta-form update does not multiply the zero column: CONTROLLER.md).
        e0 = np.eye(3)[:, 0]
        if np.max(np.abs(phi_d[:, 0] - e0)) > 1e-12:
            raise ConfigError(f"llc.{name}: the discrete internal model lost its integrator "
                              f"structure (first column {phi_d[:, 0]})")
        phi_d = phi_d.copy()
        phi_d[:, 0] = e0
        c = np.zeros((1, n))
        c[0, 0] = 1.0
        a_aug = np.block([[a_d, np.zeros((n, m))], [g_d @ c, phi_d]])
        b_aug = np.vstack([b_d, np.zeros((m, 1))])
    else:
        phi_d = g_d = None
        a_aug, b_aug = a_d, b_d
    q = np.diag(np.asarray(q_diag, dtype=float))
    try:
        k, _, _ = control.dlqr(a_aug, b_aug, q, np.array([[r]]))
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise ConfigError(f"llc.{name}: the weights q = {list(q_diag)}, r = {r} admit no "
                          f"stabilising LQR gain ({exc}); weight every mode on the unit "
                          "circle (position error and internal model)") from None
    k = np.asarray(k)
    return LoopDesign(
        name=name, state_names=structure.state_names, input_name=structure.input, a_c=_frozen(a_c), b_c=_frozen(b_c), a_d=_frozen(a_d), b_d=_frozen(b_d),
        im_phi_d=None if phi_d is None else _frozen(phi_d), im_g_d=None if g_d is None else _frozen(g_d),
        a_aug=_frozen(a_aug), b_aug=_frozen(b_aug), q=_frozen(q), r=float(r), gain=_frozen(k),
        closed_loop=_frozen(a_aug - b_aug @ k), u_min=float(u_min), u_max=float(u_max),
        u_offset=float(u_offset), ts=float(ts))


def reference_to_position(loop: LoopDesign) -> control.StateSpace:
    """Discrete closed loop from the position reference r to the position p (SISO).

    In absolute coordinates ``z = [p, ..., eta]`` the law is ``u = -K z + K e0 r`` and the
    internal model is driven by ``p - r``, so ``z+ = (A - B K) z + (B K e0 - [0; G_d]) r``.
    """
    n = loop.a_d.shape[0]
    m = loop.a_aug.shape[0]
    e0 = np.zeros((m, 1))
    e0[0, 0] = 1.0
    b_r = loop.b_aug @ loop.gain @ e0
    if loop.has_internal_model:
        b_r = b_r - np.vstack([np.zeros((n, 1)), loop.im_g_d])
    return control.ss(loop.closed_loop, b_r, e0.T, np.zeros((1, 1)), loop.ts)
