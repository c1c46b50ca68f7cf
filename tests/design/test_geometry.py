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


def test_p_star_objective_is_the_conditioned_map_bit_for_bit(paper_design):
    """The fused objective Nelder-Mead evaluates gives the same double as
    conditioned_on_plane at every point: p* does not depend on which one is minimised."""
    import dataclasses

    from arva_es.design.geometry import conditioned_at_point, search_geometry
    rng = np.random.default_rng(5)
    scen = paper_design.config.scenario
    for rpy in ([0.3, -1.1, 2.0], [0.0, 0.0, 0.0]):
        geo = search_geometry(dataclasses.replace(scen, transmitter_rpy_rad=tuple(rpy)))
        fun = conditioned_at_point(geo)
        for xy in np.vstack([rng.normal(0.0, 25.0, (300, 2)), geo.p_star_plane, geo.victim_plane[:2]]):
            assert fun(xy) == float(geo.conditioned_on_plane(xy)), xy


def test_nelder_mead_stopped_at_a_repeated_simplex_ends_where_scipy_does(paper_design):
    """A transmitter (run 22 of the default campaign) whose p* simplex collapses onto a fixed
    point after ~100 iterations and then idled to maxiter (3-4 s): stopped at the repetition,
    Nelder-Mead returns scipy's point for any maxiter before, at and after the repetition; an
    ordinary p* search (tolerances met) is scipy's too."""
    import dataclasses

    from scipy.optimize import minimize

    from arva_es.design.geometry import NELDER_MEAD_OPTIONS, conditioned_at_point, nelder_mead_x, search_geometry
    scen = paper_design.config.scenario
    cases = [dataclasses.replace(scen, victim_ned_m=(20.898993405955697, -3.9527726300896755, 1.2965939840090766),
                                 transmitter_rpy_rad=(0.0, 0.2194239634558122, 0.46341754681056235)), scen]
    repeated = []
    for case, maxiters in zip(cases, ([60, 100, 101, 102, 257, 400], [20000])):
        geo = search_geometry(case)
        fun = conditioned_at_point(geo)
        start = geo.victim_plane[:2].copy()
        for maxiter in maxiters:
            options = {**NELDER_MEAD_OPTIONS, "maxiter": maxiter}
            full = minimize(fun, start, method="Nelder-Mead", options=options)
            assert nelder_mead_x(fun, start, options).tobytes() == full.x.tobytes(), maxiter
            repeated.append(full.nit == maxiter)
    assert repeated == [True] * 6 + [False], "the first case ends on maxiter, the paper's on its tolerances"
