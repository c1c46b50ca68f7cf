"""Synthetic ARVA sample sequences for the localisation tests: a path on the search plane,
the dipole field of a buried transmitter and the authors' EMI (uniform in a ball)."""

from __future__ import annotations

import numpy as np

from arva_es.design.arva_field import dipole_field
from arva_es.host_sim.plant.receiver import uniform_in_ball

AUTHORS_EMI = 2.397e-7


def search_path(victim_xy, start_xy, n_approach=40, n_orbit=60, radius=5.5, offset=(2.5, 2.5)):
    """Plane points at 1 Hz: a straight approach, then orbits around a point off the victim."""
    v, s = np.asarray(victim_xy, float), np.asarray(start_xy, float)
    centre = v + np.asarray(offset)
    a = s + np.linspace(0.0, 1.0, n_approach)[:, None] * (centre - s)
    ph = 0.65 * np.arange(n_orbit)
    o = centre + radius * np.stack([np.cos(ph), np.sin(ph)], axis=1)
    return np.vstack([a, o])


def samples(design, victim_plane, axis_ned, path_xy, emi=AUTHORS_EMI, seed=0):
    """(positions NED (n, 3) float32, fields (n,) float32) along a plane path."""
    geo = design.geometry
    rng = np.random.default_rng(seed)
    pos = geo.plane_to_ned(np.asarray(path_xy, float))
    victim = geo.plane_to_ned(np.asarray(victim_plane[:2], float)) + geo.plane_rotation[:, 2] * victim_plane[2]
    h = dipole_field(pos - victim, np.asarray(axis_ned, float) / np.linalg.norm(axis_ned))
    h = h + uniform_in_ball(rng, emi, len(pos)) if emi > 0 else h
    return pos.astype(np.float32), np.linalg.norm(h, axis=1).astype(np.float32)


def random_axis(rng):
    a = rng.standard_normal(3)
    return a / np.linalg.norm(a)
