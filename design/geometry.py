"""Frames of the scenario: the search plane, the transmitter, and the optimum p* on the plane."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from .arva_field import conditioned, field_magnitude
from .rigid_body import rotation_zyx


def rotation_from_rpy(rpy) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` from (roll, pitch, yaw)."""
    return rotation_zyx(float(rpy[0]), float(rpy[1]), float(rpy[2]))


@dataclass(frozen=True, eq=False)
class SearchGeometry:
    """The plane ``iH_p``, the transmitter and the optimum, all from the scenario table.

    Attributes are numpy arrays (read-only).  Plane coordinates: ``p_ned = R p_plane + O``.
    """

    plane_rotation: np.ndarray
    plane_origin: np.ndarray
    moment_dir_ned: np.ndarray
    victim_ned: np.ndarray
    victim_plane: np.ndarray
    start_plane: np.ndarray
    p_star_plane: np.ndarray

    @property
    def victim_projection_plane(self) -> np.ndarray:
        return self.victim_plane[:2].copy()

    @property
    def p_star_offset_m(self) -> float:
        return float(np.linalg.norm(self.p_star_plane - self.victim_projection_plane))

    def plane_to_ned(self, xy) -> np.ndarray:
        xy = np.asarray(xy, dtype=float)
        return xy[..., :1] * self.plane_rotation[:, 0] + xy[..., 1:2] * self.plane_rotation[:, 1] \
            + self.plane_origin

    def ned_to_plane(self, p) -> np.ndarray:
        """``R^T (p - O)`` for points ``p`` (... x 3).

        numpy's own einsum loop (``optimize=False``: sum over j in order) rather than ``@``:
        for a whole run (150 000 x 3) ``@`` goes to multi-threaded BLAS, which is many times slower
        on a busy computer and whose summation order depends on the BLAS build.
        """
        return np.einsum("...j,jk->...k", np.asarray(p, dtype=float) - self.plane_origin,
                         self.plane_rotation)

    def field_on_plane(self, xy) -> np.ndarray:
        """Noise-free ``|h|`` at plane points ``xy`` (... x 2)."""
        p_ned = self.plane_to_ned(xy)
        return field_magnitude(p_ned - self.victim_ned, self.moment_dir_ned)

    def conditioned_on_plane(self, xy) -> np.ndarray:
        """Noise-free conditioned map ``y = 1/cbrt(|h|)`` on the plane, the map the ES minimises."""
        return conditioned(self.field_on_plane(xy))


def conditioned_at_point(geo: SearchGeometry):
    """``xy -> float(geo.conditioned_on_plane(xy))`` for one plane point, the objective of p*.

    The same numpy operations on the same operands in the same order as
    :meth:`SearchGeometry.conditioned_on_plane` (so the same bits), without its per-call
    wrappers (asarray, np.sum, the column views): Nelder-Mead evaluates it up to 80 000 times
    per geometry, and a campaign builds one geometry per run.
    """
    r0, r1 = geo.plane_rotation[:, 0].copy(), geo.plane_rotation[:, 1].copy()
    origin, victim, m = geo.plane_origin, geo.victim_ned, geo.moment_dir_ned
    four_pi = 4.0 * np.pi
    add = np.add.reduce

    def fun(xy) -> float:
        xy = np.asarray(xy, dtype=float)
        p = xy[..., :1] * r0 + xy[..., 1:2] * r1 + origin - victim          # plane_to_ned - victim
        r2 = add(p * p, axis=-1)
        h = np.sqrt(1.0 + 3.0 * (p @ m) ** 2 / r2) / (four_pi * r2 ** 1.5)  # field_magnitude
        return float(1.0 / np.cbrt(h))                                      # conditioned
    return fun


#: Nelder-Mead's tolerances for p*: tight enough that it often ends on maxiter, not on them.
NELDER_MEAD_OPTIONS = {"xatol": 1e-10, "fatol": 1e-14, "maxiter": 20000}


def nelder_mead_x(fun, x0, options=NELDER_MEAD_OPTIONS) -> np.ndarray:
    """``minimize(fun, x0, method="Nelder-Mead", options=options).x``, without the iterations
    after its simplex repeats.

    The simplex (scipy's ``sim``, reached through the callback's ``x``, a view of its first
    row) is the whole state of an iteration (``fsim`` is ``fun`` of its rows), so once it
    equals the simplex of an earlier iteration the rest repeats with that period until
    maxiter; a tolerance test it passed by then it passes forever.  Here the run stops at the
    repetition and returns the first row the full run would end with.  For p* the simplex
    collapses onto a fixed point within a few hundred iterations in about 1 % of campaign runs,
    which then spent 20 000 iterations (seconds) there.
    """
    maxiter = options["maxiter"]
    x0 = np.asarray(x0, dtype=float)
    seen, firsts, final = {}, [], []

    def watch(intermediate_result):
        sim = intermediate_result.x.base
        if sim is None or sim.shape != (len(x0) + 1, len(x0)) or not np.shares_memory(sim, intermediate_result.x):
            return                                      # not scipy's simplex: let it run
        n = len(firsts) + 1                             # this is the state after iteration n
        firsts.append(sim[0].copy())
        key = sim.tobytes()
        if key in seen:
            j = seen[key]                               # states j, j+1, ... repeat with period n - j
            final.append(firsts[j + (maxiter - 1 - j) % (n - j) - 1])
            raise StopIteration
        seen[key] = n

    res = minimize(fun, x0, method="Nelder-Mead", options=options, callback=watch)
    return final[0] if final else res.x


def argmin_on_plane(geo_partial: SearchGeometry, start) -> np.ndarray:
    fun = conditioned_at_point(geo_partial)
    x = nelder_mead_x(fun, np.asarray(start, dtype=float))
    res = minimize(fun, x, method="BFGS", options={"gtol": 1e-12})
    return np.asarray(res.x, dtype=float)


def search_geometry(scenario) -> SearchGeometry:
    """Build the search geometry from a :class:`design.config.Scenario`.

    p* is found numerically (Nelder-Mead then BFGS from the victim's projection) on the
    noise-free conditioned map.
    """
    r_p = rotation_from_rpy(scenario.plane_rpy_rad)
    o_p = np.asarray(scenario.plane_origin_ned_m, dtype=float)
    r_t = rotation_from_rpy(scenario.transmitter_rpy_rad)
    victim = np.asarray(scenario.victim_ned_m, dtype=float)
    victim_plane = (victim - o_p) @ r_p
    start_plane = (np.asarray(scenario.start_ned_m, dtype=float) - o_p) @ r_p
    partial = SearchGeometry(r_p, o_p, r_t[:, 0].copy(), victim, victim_plane, start_plane,
                             np.zeros(2))
    p_star = argmin_on_plane(partial, victim_plane[:2])
    arrays = [r_p, o_p, r_t[:, 0].copy(), victim, victim_plane, start_plane, p_star]
    for a in arrays:
        a.setflags(write=False)
    return SearchGeometry(*arrays)
