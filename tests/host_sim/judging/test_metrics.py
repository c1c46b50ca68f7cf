"""Metrics on synthetic trajectories with known answers."""

import numpy as np
import pytest

from arva_es.host_sim.judging.metrics import loiter_centre, time_inside_box


def test_circle_gives_its_centre():
    omega = 0.65
    t = np.arange(0, 60, 0.01)
    c = np.array([3.0, -7.0])
    xy = c + 5.5 * np.stack([np.cos(omega * t), np.sin(omega * t)], axis=1)
    tc, centre = loiter_centre(t, xy, 2 * np.pi / omega)
    assert tc[0] == pytest.approx(2 * np.pi / omega, abs=0.02)
    np.testing.assert_allclose(centre, np.broadcast_to(c, centre.shape), atol=0.01)


def test_box_times():
    t = np.arange(0.0, 100.0, 1.0)
    x = np.where(t < 40, 10.0, np.where(t < 70, 1.5, 0.2))      # 10 m, then 1.5 m, then 0.2 m away
    pts = np.stack([x, np.zeros_like(x)], axis=1)
    assert time_inside_box(t, pts, [0, 0], 5.0) == 40.0
    assert time_inside_box(t, pts, [0, 0], 1.0) == 70.0
    assert time_inside_box(t, pts, [0, 0], 0.1) is None          # never
    assert time_inside_box(t, pts, [10, 0], 1.0) is None         # left the box: not "after which"
    assert time_inside_box(t, pts, [0, 0], 100.0) == 0.0         # inside throughout


def test_excursion_resets_the_box_time():
    t = np.arange(0.0, 10.0, 1.0)
    pts = np.zeros((10, 2))
    pts[6, 0] = 3.0
    assert time_inside_box(t, pts, [0, 0], 1.0) == 7.0


def test_short_run_has_no_centre():
    t = np.arange(0.0, 5.0, 0.1)
    tc, centre = loiter_centre(t, np.zeros((len(t), 2)), 9.67)
    assert len(tc) == 0 and centre.shape == (0, 2)
    assert time_inside_box(tc, centre, [0, 0], 5.0) is None


def test_one_pass_maxima_are_the_per_tick_maxima():
    """max_tilt_rad / max_norm (one arccos, one sqrt) give the bits of the per-tick versions."""
    from arva_es.host_sim.judging.metrics import max_norm, max_tilt_rad, tilt_rad
    rng = np.random.default_rng(3)
    st = rng.normal(scale=0.8, size=(5000, 12))
    assert max_tilt_rad(st) == tilt_rad(st).max()
    assert np.isnan(max_tilt_rad(st[:0]))
    v = st[:, 3:6]
    assert max_norm(v) == np.linalg.norm(v, axis=1).max()


def test_plane_coordinates_do_not_depend_on_blas(paper_design):
    """ned_to_plane sums in a fixed order (no BLAS): the same bits as the written-out sum."""
    geo = paper_design.geometry
    p = np.random.default_rng(4).normal(scale=30.0, size=(2000, 3))
    d = p - geo.plane_origin
    r = geo.plane_rotation
    expect = (d[:, :1] * r[0] + d[:, 1:2] * r[1]) + d[:, 2:3] * r[2]
    assert np.array_equal(geo.ned_to_plane(p), expect)
    assert np.array_equal(geo.ned_to_plane(p[7]), expect[7])


def test_dig_hover_error_is_measured_against_the_given_victim():
    """Random scenarios fly another victim than the design's: the hover error is measured
    against the projection the caller gives, the design's only by default."""
    from types import SimpleNamespace
    from arva_es.host_sim.judging.metrics import HOVER_WINDOW_S, mission_metrics
    dt, n = 0.5, 60
    status = np.zeros(n, dtype=[("status", np.uint32)])
    status["status"][n // 2:] = 3 << 8                        # DIG for the second half
    pos = np.zeros((n, 3))
    pos[:, :2] = (10.0, -4.0)
    design = SimpleNamespace(geometry=SimpleNamespace(victim_projection_plane=np.array([0.0, 0.0])))
    run = SimpleNamespace(outputs=status, dt=dt, pos_plane=pos, design=design)
    assert HOVER_WINDOW_S < n * dt / 2
    m = mission_metrics(run)
    assert m["phase_final"] == "dig" and m["t_dig_entry_s"] == pytest.approx(n // 2 * dt)
    assert m["dig_hover_error_m"] == pytest.approx(np.hypot(10.0, -4.0))
    assert mission_metrics(run, (10.0, -1.0))["dig_hover_error_m"] == pytest.approx(3.0)
