"""The orbit-averaged minimiser: on p* for a symmetric map, off it by ~r^2 for a tilted dipole."""

import dataclasses

import numpy as np

from arva_es.design.geometry import rotation_from_rpy, search_geometry
from arva_es.host_sim.studies.orbit_bias import orbit_bias_m


def test_symmetric_map_has_no_orbit_bias(paper_design):
    paper_config = paper_design.config
    n = rotation_from_rpy(paper_config.scenario.plane_rpy_rad)[:, 2]      # dipole along the plane normal
    rpy = (0.0, float(-np.arcsin(n[2])), float(np.arctan2(n[1], n[0])))
    geo = search_geometry(dataclasses.replace(paper_config.scenario, transmitter_rpy_rad=rpy))
    assert geo.p_star_offset_m < 1e-6
    assert orbit_bias_m(geo, 5.55) < 1e-4


def test_bias_of_a_tilted_dipole_grows_as_the_orbit_squared(paper_design):
    b = [orbit_bias_m(paper_design.geometry, r) for r in (0.5, 1.0, 5.55)]
    assert 3.0 < b[1] / b[0] < 5.0                     # ~ r^2 for small orbits
    assert 0.05 < b[2] < 0.5                            # the paper's victim: small, its orbit converges
