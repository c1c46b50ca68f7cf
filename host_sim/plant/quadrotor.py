"""The simulated vehicle: the paper's Newton-Euler quadrotor with the attitude as a rotation matrix.

design/rigid_body.py writes the model with ZYX Euler angles (what the linear design needs;
singular at 90 deg pitch).  The plant integrates the same equations (paper eq. UAV_NL_model,
``M p'' = -T R e3 + M g e3``, ``R' = R S(w)``, ``J w' = -S(w) J w + tau``) with ``R`` itself
as state, plus what the design does not model: the X mixer with every rotor clipped to
``[0, f_max]``, first-order rotor lag (separate up/down time constants), linear airframe drag
in a constant wind.  One 250 Hz tick (``rk4_substeps`` RK4 steps, then re-orthonormalisation
of ``R``) is one casadi expression graph, generated as C by casadi and compiled with cffi
(cached by content hash), because 600 s of flight is 600,000 RK4 steps.

State vector (22): ``p[3]`` NED m, ``v[3]`` NED m/s, ``R[9]`` body-to-NED row-major,
``w[3]`` body FRD rad/s, ``f[4]`` rotor thrusts N (PX4 quad-x order of the configuration).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from arva_es.build_cache import cached_build, compile_cffi, load_extension
from arva_es.design.rigid_body import skew

N_STATE = 22
POS, VEL, ROT, RATE, ROTOR = slice(0, 3), slice(3, 6), slice(6, 15), slice(15, 18), slice(18, 22)
#: Measurement vector of :meth:`Quadrotor.measure`: pos[3], vel[3], ZYX euler[3], rates[3].
N_MEAS = 12


def rigid_body_rotation_matrix(mass: float, inertia, gravity: float, drag: float = 0.0) -> ca.Function:
    """Newton-Euler dynamics with the attitude as a rotation matrix.

    Parameters
    ----------
    mass, inertia, gravity : float, sequence of 3 floats, float
        M (kg), diag(J) (kg m^2), g (m/s^2).
    drag : float
        Linear drag coefficient (N s/m) on the air-relative velocity ``v - wind``.

    Returns
    -------
    casadi.Function
        ``f(x[18], u[4], wind[3]) -> xdot[18]`` with ``x = [p, v, R (row-major), w]`` and
        ``u = [T, tau_x, tau_y, tau_z]``.
    """
    x = ca.SX.sym("x", 18)
    u = ca.SX.sym("u", 4)
    wind = ca.SX.sym("wind", 3)
    v, w = x[3:6], x[15:18]
    rot = ca.reshape(x[6:15], 3, 3).T          # row-major storage
    e3 = ca.DM([0, 0, 1])
    J = ca.diag(ca.DM(list(inertia)))
    acc = (-u[0] * ca.mtimes(rot, e3) - drag * (v - wind)) / mass + gravity * e3
    rot_dot = ca.mtimes(rot, skew(w))
    w_dot = ca.solve(J, -ca.mtimes(skew(w), ca.mtimes(J, w)) + u[1:4])
    xdot = ca.vertcat(v, acc, ca.reshape(rot_dot.T, 9, 1), w_dot)
    return ca.Function("rigid_body_rotmat", [x, u, wind], [xdot], ["x", "u", "wind"], ["xdot"])


def euler_zyx_from_rotation(rot):
    """(roll, pitch, yaw) with ``R = Rz(yaw) Ry(pitch) Rx(roll)``; casadi or numpy 3x3."""
    if isinstance(rot, (ca.SX, ca.MX)):
        s = ca.fmin(ca.fmax(-rot[2, 0], -1.0), 1.0)
        return ca.vertcat(ca.atan2(rot[2, 1], rot[2, 2]), ca.asin(s), ca.atan2(rot[1, 0], rot[0, 0]))
    rot = np.asarray(rot, dtype=float)
    return np.array([np.arctan2(rot[2, 1], rot[2, 2]), np.arcsin(np.clip(-rot[2, 0], -1.0, 1.0)),
                     np.arctan2(rot[1, 0], rot[0, 0])])


def tangent_hover_jacobians(mass: float, inertia, gravity: float) -> tuple[np.ndarray, np.ndarray]:
    """Hover Jacobians of the rotation-matrix model in the 12 coordinates of design/rigid_body.py.

    The attitude perturbation is ``R = Rz(psi) Ry(theta) Rx(phi)`` and its rate is read back
    as the body-frame rate ``vee(R^T R')``, which equals the Euler-angle rate at hover; so the
    result must equal :func:`design.rigid_body.hover_jacobians` if both models agree.
    """
    from arva_es.design.rigid_body import rotation_zyx
    f = rigid_body_rotation_matrix(mass, inertia, gravity)
    x12 = ca.SX.sym("x", 12)
    u = ca.SX.sym("u", 4)
    rot = rotation_zyx(x12[6], x12[7], x12[8])
    x18 = ca.vertcat(x12[0:6], ca.reshape(rot.T, 9, 1), x12[9:12])
    xd = f(x18, u, ca.DM.zeros(3))
    rot_dot = ca.reshape(xd[6:15], 3, 3).T
    omega_skew = ca.mtimes(rot.T, rot_dot)
    eul_rate = ca.vertcat(omega_skew[2, 1], omega_skew[0, 2], omega_skew[1, 0])
    xd12 = ca.vertcat(xd[0:6], eul_rate, xd[15:18])
    jac = ca.Function("tangent_hover_jacobian", [x12, u], [ca.jacobian(xd12, x12), ca.jacobian(xd12, u)])
    a, b = jac(np.zeros(12), np.array([mass * gravity, 0.0, 0.0, 0.0]))
    return np.array(a), np.array(b)


@dataclass(frozen=True)
class PlantParameters:
    """Everything the plant needs, taken from a :class:`design.Design` (overridable in tests)."""

    mass: float
    inertia: tuple[float, float, float]
    gravity: float
    mixer: np.ndarray            # [T, tau] = M f
    rotor_max_n: float
    tau_up_s: float
    tau_down_s: float
    drag: float
    wind_ned: tuple[float, float, float]
    dt: float
    substeps: int

    @classmethod
    def from_design(cls, design, **override) -> "PlantParameters":
        v, s = design.config.vehicle, design.config.sim
        base = dict(mass=v.mass_kg, inertia=tuple(v.inertia_kgm2), gravity=v.gravity_mps2,
                    mixer=np.asarray(design.mixer, dtype=float), rotor_max_n=design.limits.rotor_max_n,
                    tau_up_s=v.motor_tau_up_s, tau_down_s=v.motor_tau_down_s,
                    drag=s.linear_drag_ns_per_m, wind_ned=tuple(s.wind_ned_mps),
                    dt=design.rates.ts_llc, substeps=s.rk4_substeps)
        base.update(override)
        return cls(**base)

    @property
    def hover_rotor_thrusts(self) -> np.ndarray:
        """The four rotor thrusts that balance gravity with zero torque (N)."""
        return np.linalg.solve(self.mixer, [self.mass * self.gravity, 0, 0, 0])

    def key(self) -> str:
        """Content hash of the parameters that end up as constants in the generated C."""
        text = repr((self.mass, self.inertia, self.gravity, self.mixer.round(15).tolist(),
                     self.rotor_max_n, self.tau_up_s, self.tau_down_s, self.drag, self.dt,
                     self.substeps, ca.__version__))
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def tick_function(par: PlantParameters) -> ca.Function:
    """One controller tick of the plant as a casadi Function.

    ``tick(x[22], u[4], wind[3]) -> (x_next[22], meas[12])``: allocation ``f_cmd =
    clip(M^-1 u, 0, f_max)``, ``substeps`` RK4 steps of rigid body + rotor lag with the command
    held, one first-order polar re-orthonormalisation ``R <- R (3 I - R^T R) / 2``, then the
    measurement ``[p, v, ZYX euler, w]`` of the new state.
    """
    body = rigid_body_rotation_matrix(par.mass, par.inertia, par.gravity, par.drag)
    m_inv = ca.DM(np.linalg.inv(par.mixer))
    m = ca.DM(par.mixer)
    x = ca.SX.sym("x", N_STATE)
    u = ca.SX.sym("u", 4)
    wind = ca.SX.sym("wind", 3)
    f_cmd = ca.fmin(ca.fmax(ca.mtimes(m_inv, u), 0.0), par.rotor_max_n)

    def deriv(xs):
        f = xs[18:22]
        rates = ca.if_else(f_cmd > f, 1.0 / par.tau_up_s, 1.0 / par.tau_down_s)
        f_dot = (f_cmd - f) * rates
        body_dot = body(xs[0:18], ca.mtimes(m, f), wind)
        return ca.vertcat(body_dot, f_dot)

    h = par.dt / par.substeps
    xs = x
    for _ in range(par.substeps):
        k1 = deriv(xs)
        k2 = deriv(xs + (h / 2) * k1)
        k3 = deriv(xs + (h / 2) * k2)
        k4 = deriv(xs + h * k3)
        xs = xs + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
    rot = ca.reshape(xs[6:15], 3, 3).T
    rot = ca.mtimes(rot, 1.5 * ca.DM.eye(3) - 0.5 * ca.mtimes(rot.T, rot))
    x_next = ca.vertcat(xs[0:6], ca.reshape(rot.T, 9, 1), xs[15:22])
    meas = ca.vertcat(x_next[0:6], euler_zyx_from_rotation(rot), x_next[15:18])
    return ca.Function("arva_plant_tick", [x, u, wind], [x_next, meas], ["x", "u", "wind"], ["x_next", "meas"])


_WRAPPER = """
#include <string.h>
int arva_plant_step(const double *x, const double *u, const double *wind, double *x_next, double *meas)
{
    const casadi_real *arg[3];
    casadi_real *res[2];
    casadi_int iw[%(n_iw)d + 1];
    casadi_real w[%(n_w)d + 1];
    arg[0] = x; arg[1] = u; arg[2] = wind;
    res[0] = x_next; res[1] = meas;
    return arva_plant_tick(arg, res, iw, w, 0);
}
"""
_CDEF = "int arva_plant_step(const double *x, const double *u, const double *wind, double *x_next, double *meas);"


#: Compiler flags of the plant C (and of the compiled closed loop that contains it).
PLANT_CFLAGS = ["-O2", "-ffp-contract=off", "-fno-math-errno"]


def plant_c_source(par: PlantParameters) -> tuple[str, int, int]:
    """casadi's C for :func:`tick_function` of ``par``: ``(code, sz_iw, sz_w)``.

    The code defines ``arva_plant_tick(arg, res, iw, w, mem)`` with work arrays of the given
    sizes; the Python plant and the compiled closed loop (host_sim/loops/compiled_loop.py) both
    compile this same text, so they integrate with the same arithmetic.
    """
    fn = tick_function(par)
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator("arva_plant_cg", {"with_header": False, "casadi_real": "double"})
        cg.add(fn)
        cg.generate(str(tmp) + os.sep)
        code = (Path(tmp) / "arva_plant_cg.c").read_text()
    return code, fn.sz_iw(), fn.sz_w()


def _compiled_module(par: PlantParameters):
    """Import (building if needed) the cffi extension of :func:`tick_function` for ``par``."""
    name = f"arva_plant_{par.key()}"
    def build(folder: Path) -> None:
        code, n_iw, n_w = plant_c_source(par)
        compile_cffi(folder, name, _CDEF, code + _WRAPPER % {"n_iw": n_iw, "n_w": n_w},
                     extra_compile_args=PLANT_CFLAGS)

    return load_extension(cached_build("plant", name, build), name)


def initial_state(par: PlantParameters, pos_ned, vel_ned=(0.0, 0.0, 0.0), rot=None,
                  rates=(0.0, 0.0, 0.0), rotor=None) -> np.ndarray:
    """The 22-float state at ``pos_ned``; default: level, at rest, rotors at hover thrust."""
    x = np.zeros(N_STATE)
    x[POS] = pos_ned
    x[VEL] = vel_ned
    x[ROT] = np.eye(3).ravel() if rot is None else np.asarray(rot, dtype=float).ravel()
    x[RATE] = rates
    x[ROTOR] = par.hover_rotor_thrusts if rotor is None else rotor
    return x


class Quadrotor:
    """The simulated vehicle; ``x`` (22 floats, see the module docstring) is its true state.

    Parameters
    ----------
    design : design.Design
        Vehicle, mixer, limits, rates and simulation options come from here.
    **override
        Replace fields of :class:`PlantParameters` (tests: drag, wind, ...).
    """

    def __init__(self, design, **override):
        self.par = PlantParameters.from_design(design, **override)
        self._mod = _compiled_module(self.par)
        self._ffi, self._lib = self._mod.ffi, self._mod.lib
        self.x = np.zeros(N_STATE)
        self._x_next = np.zeros(N_STATE)
        self.meas = np.zeros(N_MEAS)
        self.u = np.zeros(4)
        self.wind = np.asarray(self.par.wind_ned, dtype=float).copy()
        cast = lambda a: self._ffi.cast("double *", a.ctypes.data)  # noqa: E731
        self._p = [cast(a) for a in (self.x, self.u, self.wind, self._x_next, self.meas)]
        self.hover_rotor_thrusts = self.par.hover_rotor_thrusts
        self.reset(np.zeros(3))

    def reset(self, pos_ned, vel_ned=(0.0, 0.0, 0.0), rot=None, rates=(0.0, 0.0, 0.0), rotor=None) -> None:
        """Put the vehicle at ``pos_ned``; default: level, at rest, rotors at hover thrust."""
        self.x[:] = initial_state(self.par, pos_ned, vel_ned, rot, rates, rotor)
        self.meas[:] = self.measure(self.x)

    @staticmethod
    def measure(x: np.ndarray) -> np.ndarray:
        """``[p, v, ZYX euler, w]`` of a state vector (numpy; the compiled step returns it too)."""
        return np.concatenate([x[POS], x[VEL], euler_zyx_from_rotation(x[ROT].reshape(3, 3)), x[RATE]])

    def step(self, thrust_n: float, torque_nm) -> np.ndarray:
        """Advance one controller tick with ``[T, tau]`` held; returns the new measurement vector.

        Non-finite commands are not the plant's business to fix: they raise ``ValueError``.
        """
        u = self.u
        u[0] = thrust_n
        u[1:4] = torque_nm
        if not np.isfinite(u).all():
            raise ValueError(f"non-finite actuator command {u}")
        self._lib.arva_plant_step(*self._p)
        self.x[:] = self._x_next
        return self.meas

    @property
    def rotation(self) -> np.ndarray:
        return self.x[ROT].reshape(3, 3)
