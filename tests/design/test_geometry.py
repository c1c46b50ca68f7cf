"""Search-plane geometry and the optimum p* on the plane."""

import numpy as np


def test_victim_lies_d_t_below_the_plane(paper_design):
    g = paper_design.geometry
    assert abs(g.victim_plane[2] - 15.0) < 1e-3
    np.testing.assert_allclose(g.plane_rotation.T @ g.plane_rotation, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(g.plane_to_ned(g.ned_to_plane(g.victim_ned)[:2]) +
                               g.victim_plane[2] * g.plane_rotation[:, 2], g.victim_ned, atol=1e-12)


def test_p_star_matches_brute_force_grid(paper_design):
    g = paper_design.geometry
    c = g.victim_projection_plane
    xs = np.linspace(c[0] - 8, c[0] + 8, 801)
    ys = np.linspace(c[1] - 8, c[1] + 8, 801)
    xx, yy = np.meshgrid(xs, ys, indexing="ij")
    y = g.conditioned_on_plane(np.stack([xx, yy], axis=-1))
    i, j = np.unravel_index(np.argmin(y), y.shape)
    step = xs[1] - xs[0]
    assert abs(xs[i] - g.p_star_plane[0]) <= step and abs(ys[j] - g.p_star_plane[1]) <= step
    assert g.conditioned_on_plane(g.p_star_plane) <= y.min() + 1e-12


def test_p_star_offset_is_the_papers_worst_case(paper_design):
    """reference-facts section 2: for d_t = 15 m the offset can reach about 3.7 m."""
    assert 3.0 < paper_design.geometry.p_star_offset_m < 3.8
