"""The generated C on the host (cffi) against the numpy float32 reference, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import require_module, require_tool
from arva_es.host_sim.flights.compare import compare_sequences, synthetic_inputs
from arva_es.host_sim.controllers.protocol import STATE_DTYPE, STATUS_ARVA_ACCEPTED
from arva_es.host_sim.controllers.mil import MILController

f32 = np.float32


@pytest.fixture(scope="module")
def sil(paper_design):
    require_tool("gcc", "the host C compiler builds the SIL library")
    require_module("cffi")
    from arva_es.host_sim.controllers.sil import SILController
    return SILController(paper_design)


@pytest.fixture(scope="module")
def sequence(paper_design):
    return synthetic_inputs(paper_design, 8000, seed=3)


def _bits(x) -> np.ndarray:
    return np.asarray(x, np.float32).view(np.uint32)


def test_build_is_cached_by_content(paper_design, sil, tmp_path):
    from arva_es.host_sim.controllers.sil import build_library
    first = build_library(paper_design, tmp_path)
    mtime = first.stat().st_mtime_ns
    again = build_library(paper_design, tmp_path)
    assert again == first and again.stat().st_mtime_ns == mtime
    assert not [p for p in (tmp_path / "sil").iterdir() if p.name.startswith(".")]  # no temp left


def test_math_routines_bit_exact(sil):
    from arva_es.host_sim.controllers.float32 import cbrtf, cosf, sinf
    rng = np.random.default_rng(5)
    xs = np.concatenate([rng.uniform(-1024, 1024, 4000), rng.uniform(-4, 4, 2000)]).astype(f32)
    hs = (10.0 ** rng.uniform(-20, 6, 4000)).astype(f32)
    assert np.array_equal(_bits([sil.sinf(x) for x in xs]), _bits([sinf(x) for x in xs]))
    assert np.array_equal(_bits([sil.cosf(x) for x in xs]), _bits([cosf(x) for x in xs]))
    assert np.array_equal(_bits([sil.cbrtf(h) for h in hs]), _bits([cbrtf(h) for h in hs]))


def test_transforms_bit_exact(paper_design, sil):
    mil = MILController(paper_design)
    rng = np.random.default_rng(6)
    for p in rng.uniform(-200, 200, (200, 3)).astype(f32):
        xy_c, xy_m = sil.ned_to_plane(p), mil.ned_to_plane(p)
        assert _bits(xy_c).tolist() == _bits(xy_m).tolist()
        assert _bits(sil.plane_to_ned(xy_m)).tolist() == _bits(mil.plane_to_ned(xy_m)).tolist()


def test_synthetic_sequence_bit_exact(paper_design, sil, sequence):
    result = compare_sequences(sequence, [MILController(paper_design), sil])
    pair = result.pairs[0]
    assert result.ticks == sequence.size
    assert pair.mismatched_words == 0, pair.as_dict()


def test_synthetic_sequence_covers_every_path(paper_design, sequence):
    """The bit-exact comparison above only means something if the sequence hits every branch."""
    from arva_es.host_sim.controllers.protocol import (MODE_DIG, MODE_HOLD, MODE_SEEK, MODE_STRIP,
                                     STATUS_ARVA_ACCEPTED, STATUS_DIG_REFUSED,
                                     STATUS_ARVA_REJECTED, STATUS_ES_RAN, STATUS_INPUT_INVALID,
                                     STATUS_MODE_SHIFT, STATUS_NAV_RESET, STATUS_NAV_STEP,
                                     STATUS_SAT_SHIFT)
    mil = MILController(paper_design)
    status, modes, xi_moved, frozen, restarts = [], [], False, False, 0
    prev = mil.state()
    for k in range(sequence.size):
        out = mil.tick(sequence[k:k + 1].reshape(()))
        st = mil.state()
        restarts += int(prev["nav_track"] != 0 and st["nav_track"] == 0)
        status.append(int(out["status"]))
        modes.append(int(st["mode"]))
        moved = not np.array_equal(st["xi_roll"], prev["xi_roll"])
        xi_moved |= moved
        frozen |= bool(st["sat"][0] != 0 and not moved and st["started"] and prev["started"])
        prev = st
    s = np.array(status)
    for bit in (STATUS_INPUT_INVALID, STATUS_ARVA_REJECTED, STATUS_ARVA_ACCEPTED, STATUS_ES_RAN,
                STATUS_DIG_REFUSED):
        assert np.any(s & bit), bit
    # the mission frame: two signalled resets taken (one with a NaN delta is not), two steps seen
    assert np.count_nonzero(s & STATUS_NAV_RESET) == 2
    assert np.count_nonzero(s & STATUS_NAV_STEP) == 2
    assert restarts >= 4            # after the invalid inputs, the absurd jump and the freeze
    for i in range(4):
        assert np.any(s & (1 << (STATUS_SAT_SHIFT + i))), f"loop {i} never saturates"
        assert np.count_nonzero(s & (1 << (STATUS_SAT_SHIFT + i))) < 0.5 * s.size
    assert np.count_nonzero(s & STATUS_ARVA_REJECTED) >= 8
    seen = [m for i, m in enumerate(modes) if i == 0 or m != modes[i - 1]]
    # the mission: strip, seek, dig and back (three times), hold on the loss, dig from hold, ...
    assert seen == [MODE_STRIP, MODE_SEEK, MODE_DIG, MODE_SEEK, MODE_DIG, MODE_SEEK, MODE_DIG,
                    MODE_SEEK, MODE_HOLD, MODE_DIG, MODE_HOLD, MODE_DIG, MODE_HOLD, MODE_SEEK]
    assert np.all(((s >> STATUS_MODE_SHIFT) & 3) == np.array(modes))
    assert xi_moved and frozen
    yaw = sequence["euler_rad"][:, 2]
    assert yaw.max() >= np.pi and yaw.min() < -np.pi


def test_single_steps_bit_exact_from_random_states(paper_design, sil, sequence):
    """arva_sample, es_step and llc_step alone, from the same perturbed states."""
    mil = MILController(paper_design)
    rng = np.random.default_rng(7)
    for k in range(0, 3000, 7):
        mil.tick(sequence[k:k + 1].reshape(()))
        st = mil.state()
        st["since_y"] = rng.integers(0, paper_design.es.timeout_steps + 1)
        st["mode"] = rng.integers(0, 3)
        st["phase"] = f32(rng.uniform(-np.pi, np.pi))
        for impl in (mil, sil):
            impl.set_state(st)
        h = f32(10.0 ** rng.uniform(-10, 0.5))
        assert sil.arva_sample(h) == mil.arva_sample(h)
        assert sil.es_step() == mil.es_step()
        ref = rng.normal(0, 3, 3).astype(f32)
        inp = sequence[k:k + 1].reshape(())
        (sc, oc), (sm, om) = sil.llc_step(inp, ref), mil.llc_step(inp, ref)
        assert sc == sm and oc.tobytes() == om.tobytes()
        assert sil.state().tobytes() == mil.state().tobytes(), k


def test_heading_update_bit_exact_beyond_the_knee_and_at_the_wrap(paper_design, sil):
    """theta += gain(y_f) * dy_f: below and beyond the knee, clipped increments, the wrap at
    +-pi, corrupted theta and y_f words - MIL and SIL give the same state."""
    mil = MILController(paper_design)
    rng = np.random.default_rng(11)
    knee_y = paper_design.es.y4_knee ** 0.25
    pi = f32(np.pi)
    thetas = [np.nextafter(pi, f32(0)), -pi, f32(np.nan), f32(1e30), f32(-4.0)]
    beyond = wrapped = accepted = 0
    for k in range(3000):
        for impl in (mil, sil):
            impl.reset()
            impl.arva_sample(f32(1e-4))
        st = mil.state()
        y_f = f32(10.0 ** rng.uniform(0.0, 3.2)) if k % 50 else f32(np.nan)
        st["y_f"] = y_f
        st["lp_u_prev"] = y_f * f32(rng.uniform(0.9, 1.1)) if k % 50 else f32(100.0)
        st["since_y"] = paper_design.es.timeout_steps - 1            # a wide gate
        st["theta"] = thetas[k % 5] if k % 7 == 0 else f32(rng.uniform(-np.pi, np.pi))
        for impl in (mil, sil):
            impl.set_state(st)
        h = f32((float(st["lp_u_prev"]) * rng.uniform(0.8, 1.25)) ** -3)
        status = mil.arva_sample(h)
        assert sil.arva_sample(h) == status
        after = mil.state()
        assert sil.state().tobytes() == after.tobytes(), k
        accepted += status == STATUS_ARVA_ACCEPTED
        assert status != STATUS_ARVA_ACCEPTED or -np.pi <= after["theta"] < np.pi
        beyond += bool(y_f > knee_y)
        wrapped += bool(abs(float(after["theta"]) - float(st["theta"])) > np.pi)
    assert beyond > 300 and wrapped > 30 and accepted > 2000


@pytest.mark.slow
def test_phase_stays_in_range_over_a_million_steps(sil):
    sil.reset()
    sil.arva_sample(f32(1e-4))
    pi = f32(np.pi)
    lo, hi = pi, -pi
    phase_idx = STATE_DTYPE.names.index("phase")
    assert phase_idx > 0
    for k in range(1_000_000):
        if k % 10 == 0:
            sil.arva_sample(f32(1e-4))
        sil.es_step()
        ph = sil._state["phase"][0]  # noqa: SLF001 (direct view, no copy per step)
        if ph < lo:
            lo = ph
        if ph > hi:
            hi = ph
    assert -pi <= lo and hi < pi



def test_first_signal_and_resume_steps_bit_exact_from_random_states(tuned_design):
    """arva_sample and es_step with configs/tuned.toml's first-signal threshold and resume, from
    random states in every mode (counts, waits and the resume count anywhere in their range,
    the strips entered before or after a first signal) and fields on both sides of the
    threshold: MIL and SIL give the same status and state."""
    require_tool("gcc", "the host C compiler builds the SIL library")
    require_module("cffi")
    from arva_es.host_sim.controllers.sil import SILController
    d = tuned_design
    mil, sil = MILController(d), SILController(d)
    rng = np.random.default_rng(12)
    n, dwell, resume = d.config.mission.detect_samples, d.es.dwell_steps, d.es.resume_steps
    seen = set()
    for k in range(3000):
        st = np.zeros((), STATE_DTYPE)
        st["started"] = 1
        st["mode"] = rng.integers(0, 4)
        st["have_y"] = rng.integers(0, 2)
        st["since_y"] = rng.integers(0, d.es.timeout_steps + 1)
        st["detect"] = rng.integers(0, n + 1)
        st["dwell"] = rng.choice([0, 1, 2, rng.integers(0, dwell + 1)])
        st["faint"] = rng.choice([resume - 1, resume, rng.integers(0, resume + 1)])
        st["strip_wp"] = rng.integers(0, 42)
        st["ref_plane"] = rng.normal(0, 50, 2).astype(f32)
        st["lp_u_prev"] = st["y_f"] = f32(rng.uniform(30, 120))
        st["alpha_u_prev"] = f32(d.es.alpha_max)
        for impl in (mil, sil):
            impl.set_state(st)
        h = f32(d.arva.detect_field * rng.choice([0.0, 0.5, 0.99, 1.0, 1.01, 3.0, 30.0]))
        a = sil.arva_sample(h)
        assert a == mil.arva_sample(h), k
        assert sil.es_step() == mil.es_step()
        assert sil.state().tobytes() == mil.state().tobytes(), k
        seen.add((int(st["mode"]), a, int(mil.state()["mode"])))
    from arva_es.host_sim.controllers.protocol import (MODE_HOLD, MODE_SEEK, MODE_STRIP, STATUS_ARVA_FAINT,
                                                       STATUS_ARVA_PENDING)
    assert (MODE_STRIP, STATUS_ARVA_FAINT, MODE_STRIP) in seen and (MODE_STRIP, STATUS_ARVA_PENDING, MODE_STRIP) in seen
    assert (MODE_STRIP, STATUS_ARVA_ACCEPTED, MODE_SEEK) in seen
    for before in (MODE_SEEK, MODE_HOLD):                  # the resume, from either
        assert any(m0 == before and m1 == MODE_STRIP for m0, _, m1 in seen), before
