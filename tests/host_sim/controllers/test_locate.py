"""The localisation unit: numpy reference = host build = Cortex-M4F build bit for bit, fit
accuracy on synthetic searches, and defined behaviour on bad samples and degenerate geometry."""

from __future__ import annotations

import numpy as np
import pytest

from arva_es.codegen.locate import ESTIMATE_DTYPE, PUSH_BITS, STEP_BITS
from arva_es.codegen import toolchain
from arva_es.host_sim.controllers.locate_ref import LocateReference
from tests.conftest import require_tool

from tests.host_sim.locate_helpers import random_axis, samples, search_path

PUBLISHED = 1 << STEP_BITS["PUBLISHED"]
REJECTED_FIELD = 1 << PUSH_BITS["REJECTED_FIELD"]
REJECTED_POSITION = 1 << PUSH_BITS["REJECTED_POSITION"]
ACCEPTED = 1 << PUSH_BITS["ACCEPTED"]
THINNED = 1 << PUSH_BITS["THINNED"]


@pytest.fixture(scope="module")
def sil(paper_design):
    from arva_es.host_sim.controllers.locate_sil import LocateSIL
    return LocateSIL(paper_design)


@pytest.fixture(scope="module")
def pil(paper_design):
    require_tool(toolchain.ARM_CC)
    from arva_es.firmware.locate_pil import LocatePIL
    return LocatePIL(paper_design)


def _paper_sequence(design, n_approach=30, n_orbit=50, seed=3, n_hover=0):
    """Approach, orbits, then ``n_hover`` samples hovering (2 cm jitter) over the projection."""
    geo = design.geometry
    path = search_path(geo.victim_plane[:2], geo.start_plane[:2], n_approach, n_orbit)
    hover = geo.victim_plane[:2] + 0.02 * np.random.default_rng(seed).standard_normal((n_hover, 2))
    return samples(design, geo.victim_plane, geo.moment_dir_ned, np.vstack([path, hover]), seed=seed)


def _fit(unit, pos, field, steps_per_sample=50):
    """Push every sample and run the work steps; the last estimate and every published one."""
    unit.init()
    est = np.zeros((), ESTIMATE_DTYPE)
    published = []
    for p, h in zip(pos, field):
        unit.push(p, h)
        for _ in range(steps_per_sample):
            if unit.step(est) & PUBLISHED:
                published.append(est.copy())
    return published


@pytest.mark.slow
@pytest.mark.arm
def test_reference_sil_pil_bit_exact(paper_design, sil, pil):
    """Every return value, state word and published estimate equal after every call, over a
    sequence that fills the ring, archives, publishes several times and hovers (thinned)."""
    pos, field = _paper_sequence(paper_design, n_hover=40)
    field = field.copy()
    field[[5, 41]] = [np.nan, np.inf]            # rejected on the way, identically
    units = [LocateReference(paper_design), sil, pil]
    ests = [np.zeros((), ESTIMATE_DTYPE) for _ in units]
    for u in units:
        u.init()
    n_pub = 0
    for i, (p, h) in enumerate(zip(pos, field)):
        bits = [u.push(p, h) for u in units]
        assert len(set(bits)) == 1, (i, bits)
        for j in range(25):
            bits = [u.step(e) for u, e in zip(units, ests)]
            assert len(set(bits)) == 1, (i, j, bits)
            states = [u.state().tobytes() for u in units]
            assert states[0] == states[1] == states[2], (i, j)
            if bits[0] & PUBLISHED:
                n_pub += 1
                assert ests[0].tobytes() == ests[1].tobytes() == ests[2].tobytes()
    s = units[0].state()
    assert n_pub >= 2 and s["ring_thinned"] > 0
    assert s["ring_count"] == paper_design.config.locate.recent_samples and s["arch_count"] > 0


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(6))
def test_fit_accuracy_synthetic(paper_design, sil, seed):
    """Transmitters 1.5-15 m deep, random axes, the authors' EMI: dig point within 0.25 m of
    the projection, depth within 0.5 m, and the error inside the published 95 % radius."""
    rng = np.random.default_rng(100 + seed)
    depth = [1.5, 4.0, 8.0, 11.0, 13.0, 15.0][seed]
    victim = np.array([rng.uniform(-20, 20), rng.uniform(-20, 20), depth])
    start = victim[:2] + rng.uniform(25, 40) * np.array([np.cos(seed), np.sin(seed)])
    path = search_path(victim[:2], start, 40, 60, offset=rng.uniform(-3, 3, 2))
    pos, field = samples(paper_design, victim, random_axis(rng), path, seed=seed)
    est = _fit(sil, pos, field)[-1]
    err = float(np.linalg.norm(est["dig_plane_m"] - victim[:2]))
    assert err <= 0.25, (err, est)
    assert abs(float(est["depth_m"]) - depth) <= 0.5
    assert err <= est["radius_m"] < 2.0


@pytest.mark.parametrize("impl", ["ref", "sil", pytest.param("pil", marks=pytest.mark.arm)])
def test_bad_samples_change_nothing(paper_design, impl, request):
    unit = LocateReference(paper_design) if impl == "ref" else request.getfixturevalue(impl)
    unit.init()
    pos, field = _paper_sequence(paper_design, 10, 0)
    for p, h in zip(pos, field):
        unit.push(p, h)
    before = unit.state().tobytes()
    lo, hi = paper_design.config.arva.min_field, paper_design.config.arva.max_field
    for h in (np.nan, np.inf, -np.inf, 0.0, -1e-6, lo / 2, hi * 2):
        assert unit.push(pos[0], h) == REJECTED_FIELD
    for p in ([np.nan, 0, 0], [0, np.inf, 0], [0, 0, -np.inf], [2e5, 0, 0]):
        assert unit.push(p, field[0]) == REJECTED_POSITION
    assert unit.state().tobytes() == before


def test_degenerate_geometry_defined(paper_design, sil):
    """Hovering on one spot: the dig point is not observable.  Every published figure is
    finite and the confidence radius says so (no small radius from a lucky fit).  The ring
    stores one hover sample in ``locate.ring_hold_samples``: 60 stored of a long hover."""
    geo = paper_design.geometry
    hold = paper_design.config.locate.ring_hold_samples
    path = np.repeat(geo.victim_plane[None, :2] + [6.0, 0.0], 60 * hold, axis=0)
    pos, field = samples(paper_design, geo.victim_plane, geo.moment_dir_ned, path, seed=9)
    sil.init()
    est = np.zeros((), ESTIMATE_DTYPE)
    published = []
    for i, (p, h) in enumerate(zip(pos, field)):
        assert sil.push(p, h) == (ACCEPTED if i % hold == 0 else ACCEPTED | THINNED)
        for _ in range(30 if i % hold == 0 else 0):
            if sil.step(est) & PUBLISHED:
                published.append(est.copy())
    assert sil.state()["ring_count"] == 60
    assert published
    for e in published:
        for name in ESTIMATE_DTYPE.names:
            assert np.all(np.isfinite(e[name].astype(float))), name
        assert e["radius_m"] > 5.0


def test_hover_keeps_the_geometry_in_the_ring(paper_design, sil):
    """Over the dig point every sample comes from one spot; stored one per second
    they would push the orbit out of the ring and the radius would grow.
    A sample within ``locate.ring_spacing_m`` of the last stored one is stored only once in
    ``locate.ring_hold_samples``: after 200 s of hover the ring still holds the orbit and the
    radius has not grown."""
    loc = paper_design.config.locate
    pos, field = _paper_sequence(paper_design, n_hover=200)
    n_path = len(pos) - 200
    before = _fit(sil, pos[:n_path], field[:n_path])[-1]
    est = np.zeros((), ESTIMATE_DTYPE)
    stored = 0
    for p, h in zip(pos[n_path:], field[n_path:]):
        bits = sil.push(p, h)
        assert bits & ACCEPTED
        stored += not bits & THINNED
        for _ in range(50):
            sil.step(est)
    assert stored == 1 + (200 - 1) // loc.ring_hold_samples      # the first hover sample moved
    after = est
    assert float(after["radius_m"]) <= 1.02 * float(before["radius_m"]), (before["radius_m"], after["radius_m"])
    truth = paper_design.geometry.victim_plane[:2]
    assert np.linalg.norm(after["dig_plane_m"] - truth) <= float(after["radius_m"])


def test_inconsistent_samples_publish_no_radius(paper_design, sil):
    """A position step of 2 m in the middle of the search (an EKF reset): no single dipole
    explains both halves, the reduced chi-square exceeds ``locate.max_variance_factor`` and
    the fit is published without a confidence radius (never confident), not with a small one."""
    from arva_es.codegen.locate import LM
    pos, field = _paper_sequence(paper_design)
    pos = pos.copy()
    pos[40:, 0] += np.float32(2.0)
    est = _fit(sil, pos, field)[-1]
    assert float(est["variance_factor"]) > paper_design.config.locate.max_variance_factor
    assert est["radius_m"] == np.float32(LM["RADIUS_UNKNOWN"][0])
    assert est["depth_sigma_m"] == np.float32(LM["RADIUS_UNKNOWN"][0])


def test_reference_sil_bit_exact_hover_then_one_far_sample(paper_design, sil):
    """19 samples stored over one point, then one 2 m away: a rank-deficient factor whose LM
    step meets a Givens rotation with a = 0 and |b| ~ 2e-33 (b*b underflows).  The rotation
    is scaled (no 0/0), no candidate is NaN, and the reference follows the C word for word
    through the first cycle (before, its quadrant int() of cos(NaN) raised where the C's
    int32 conversion was undefined)."""
    geo = paper_design.geometry
    loc = paper_design.config.locate
    hover = geo.victim_plane[:2]
    pos, field = samples(paper_design, geo.victim_plane, geo.moment_dir_ned,
                         np.stack([hover, hover + [2.0, 0.0]]), emi=0.0)
    n_hover = (loc.fit_min_samples - 2) * loc.ring_hold_samples + 1
    ref = LocateReference(paper_design)
    units, ests = [ref, sil], [np.zeros((), ESTIMATE_DTYPE) for _ in range(2)]
    for u in units:
        u.init()
    for _ in range(n_hover):
        assert len({u.push(pos[0], field[0]) for u in units}) == 1
    assert len({u.push(pos[1], field[1]) for u in units}) == 1
    assert ref.state()["ring_count"] == loc.fit_min_samples
    n_pub = 0
    for i in range(600):
        bits = [u.step(e) for u, e in zip(units, ests)]
        assert bits[0] == bits[1], (i, bits)
        s = ref.state()
        assert s.tobytes() == sil.state().tobytes(), i
        assert np.all(np.isfinite(s["cand"])), i
        if bits[0] & PUBLISHED:
            n_pub += 1
            assert ests[0].tobytes() == ests[1].tobytes()
    assert n_pub >= 1


@pytest.mark.parametrize("a, b", [(0.0, -1.86e-27), (0.0, 2e-33), (1e-40, -3e-41), (0.0, 1e-45),
                                  (3e-20, 4e-20), (1e30, 1e30), (-2e38, 1.5e38), (2.5, -1e-30),
                                  (3.0, 4.0), (-1e-18, 1e-19)])
def test_givens_rotation_is_scaled(a, b):
    """|(a, b)| without underflow to 0 or overflow: the rotation is (c, s) of unit norm."""
    from arva_es.host_sim.controllers.locate_ref import givens
    a, b = np.float32(a), np.float32(b)
    rr, c, sn = givens(a, b)
    exact = np.hypot(np.float64(a), np.float64(b))
    assert np.isfinite(rr) and rr > 0
    assert abs(float(rr) - exact) <= float(np.spacing(np.float32(exact)))
    assert abs(float(c) ** 2 + float(sn) ** 2 - 1.0) < 1e-6
    assert abs(float(c) - float(a) / exact) < 1e-6 and abs(float(sn) - float(b) / exact) < 1e-6
    if 1e-15 < exact < 1e15:                  # inside the window: the plain formula's bits
        assert (rr, c, sn) == (np.sqrt(a * a + b * b), a / np.sqrt(a * a + b * b), b / np.sqrt(a * a + b * b))


def test_chi_square_quantiles():
    from arva_es.codegen.locate import LM, chi2_quantile_even_dof
    assert chi2_quantile_even_dof(0.95, 2) == pytest.approx(-2.0 * np.log(0.05), rel=1e-12)
    assert chi2_quantile_even_dof(0.95, 6) == pytest.approx(12.5916, abs=1e-4)      # tables: 12.592
    assert LM["CHI2_99_6DOF"][0] == pytest.approx(16.8119, abs=1e-4)                # tables: 16.812
    assert chi2_quantile_even_dof(0.99, 4) == pytest.approx(13.2767, abs=1e-4)
    with pytest.raises(ValueError):
        chi2_quantile_even_dof(0.95, 3)
