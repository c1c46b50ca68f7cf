"""The localisation unit built with AddressSanitizer and UndefinedBehaviorSanitizer (with
float-cast-overflow, every report fatal), gcc and clang, replaying hostile and degenerate
sample sets: no report, and every call returns what the flown host build (SIL) returns, bit
for bit.  A missing compiler or sanitizer runtime skips locally and fails in CI (CI=true)."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from arva_es.codegen import toolchain
from arva_es.codegen.generator import generate_sources
from arva_es.codegen.locate import ESTIMATE_DTYPE, STEP_BITS, state_dtype
from tests.conftest import in_ci, require_tool
from tests.host_sim.locate_helpers import random_axis, samples, search_path

DRIVER = Path(__file__).with_name("locate_replay.c")
SANITIZE = ("-O1", "-g", "-fno-omit-frame-pointer",
            "-fsanitize=address,undefined,float-cast-overflow", "-fno-sanitize-recover=all")
PUBLISHED = 1 << STEP_BITS["PUBLISHED"]
#: Hostile words: NaNs, infinities, the largest finite, subnormals, signed zeros.
HOSTILE = np.array([0x7FC00000, 0xFFC00000, 0x7F800001, 0x7F800000, 0xFF800000, 0x7F7FFFFF,
                    0xFF7FFFFF, 0x00000001, 0x807FFFFF, 0x00000000, 0x80000000], np.uint32)


def _missing(msg: str):
    if in_ci():
        pytest.fail(f"{msg}: required in CI", pytrace=False)
    pytest.skip(msg)


class Replay:
    """The sanitized build of the unit and its driver; ``run`` replays a sample set."""

    def __init__(self, exe: Path, design):
        self.exe = exe
        self.state_size = state_dtype(design.config).itemsize

    def run(self, pos, field, steps):
        rec = np.zeros((len(pos), 5), np.uint32)
        rec[:, :3] = np.ascontiguousarray(pos, np.float32).view(np.uint32)
        rec[:, 3] = np.ascontiguousarray(field, np.float32).view(np.uint32)
        rec[:, 4] = steps
        return self._parse(_sanitized(self.exe, rec.tobytes()), steps, len(pos))

    def _parse(self, out: bytes, steps, n):
        calls, estimates, at = [], [], 0
        for i in range(n):
            for j in range(1 + int(steps[i])):
                bits = int(np.frombuffer(out, np.uint32, 1, at)[0])
                at += 4
                calls.append(bits)
                if j > 0 and bits & PUBLISHED:
                    estimates.append(out[at:at + ESTIMATE_DTYPE.itemsize])
                    at += ESTIMATE_DTYPE.itemsize
        state = out[at:]
        assert len(state) == self.state_size
        return calls, estimates, state


#: The unit's Givens rotation and the math routines on (a, b) pairs: the driver includes the
#: unit's source to reach its static givens().
ROUTINES = r"""
#include <stdio.h>
#include "arva_es_locate.c"
int main(void)
{
    float ab[2], out[6];
    while (fread(ab, sizeof ab[0], 2u, stdin) == 2u) {
        out[0] = arva_es_sinf(ab[0]);
        out[1] = arva_es_cosf(ab[0]);
        out[2] = arva_es_cbrtf(ab[0]);
        out[3] = givens(ab[0], ab[1], &out[4], &out[5]);
        if (fwrite(out, sizeof out[0], 6u, stdout) != 6u) {
            return 2;
        }
    }
    return 0;
}
"""


@pytest.fixture(scope="module", params=["gcc", "clang"])
def build(request, paper_design, tmp_path_factory):
    """``build(name, *c_files)``: an executable of the generated sources under the sanitizers."""
    cc = request.param
    if shutil.which(cc) is None:
        _missing(f"{cc} not found on PATH (.ci/install installs it)")
    out = tmp_path_factory.mktemp(f"sanitize-{cc}")
    probe = out / "probe.c"
    probe.write_text("int main(void) { return 0; }\n")
    p = subprocess.run([cc, *SANITIZE, str(probe), "-o", str(out / "probe")], capture_output=True,
                       text=True)
    if p.returncode != 0 or subprocess.run([str(out / "probe")], capture_output=True).returncode:
        _missing(f"{cc}: no ASan/UBSan runtime ({p.stderr.strip()[:300]})")
    for name, text in generate_sources(paper_design).items():
        (out / name).write_text(text, encoding="utf-8")

    def make(name, *c_files):
        exe = out / name
        p = subprocess.run([cc, *toolchain.FP_FLAGS, *toolchain.WARNING_FLAGS, *SANITIZE, f"-I{out}",
                            *map(str, c_files), str(out / "arva_es_math.c"), "-o", str(exe)],
                           capture_output=True, text=True)
        assert p.returncode == 0, p.stderr
        return exe
    make.folder = out
    return make


@pytest.fixture(scope="module")
def replay(build, paper_design):
    return Replay(build("replay", build.folder / "arva_es_locate.c", DRIVER), paper_design)


def _sanitized(exe, data: bytes) -> bytes:
    env = dict(os.environ, UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1",
               ASAN_OPTIONS="detect_leaks=1:halt_on_error=1")
    proc = subprocess.run([str(exe)], input=data, capture_output=True, env=env, timeout=600)
    report = proc.stderr.decode(errors="replace")
    assert proc.returncode == 0 and report == "", report[-3000:]
    return proc.stdout


@pytest.fixture(scope="module")
def sil(paper_design):
    from arva_es.host_sim.controllers.locate_sil import LocateSIL
    return LocateSIL(paper_design)


def _sil_run(sil, pos, field, steps):
    sil.init()
    est = np.zeros((), ESTIMATE_DTYPE)
    calls, estimates = [], []
    for p, h, n in zip(np.asarray(pos, np.float32), np.asarray(field, np.float32), steps):
        calls.append(sil.push(p, h))
        for _ in range(int(n)):
            bits = sil.step(est)
            calls.append(bits)
            if bits & PUBLISHED:
                estimates.append(est.tobytes())
    return calls, estimates, sil.state().tobytes()


def _check(replay, sil, pos, field, steps):
    """Replay under the sanitizers; the same calls through the SIL give the same bits; every
    published estimate is finite.  Returns the published estimates."""
    steps = np.asarray(steps, np.uint32)
    calls, estimates, state = replay.run(pos, field, steps)
    ref_calls, ref_estimates, ref_state = _sil_run(sil, pos, field, steps)
    assert calls == ref_calls
    assert estimates == ref_estimates
    assert state == ref_state
    out = [np.frombuffer(e, ESTIMATE_DTYPE)[0] for e in estimates]
    for e in out:
        for name in ESTIMATE_DTYPE.names:
            assert np.all(np.isfinite(e[name].astype(float))), (name, e)
        assert e["radius_m"] > 0
    return out


def _hover_then_far(design, n_hover, far_m=2.0, angle=0.0, offset=(0.0, 0.0), steps_hover=0,
                    steps_far=600):
    """``n_hover`` identical samples over one point (stepped ``steps_hover`` times each), then one
    sample ``far_m`` away (stepped ``steps_far`` times)."""
    geo = design.geometry
    hover = geo.victim_plane[:2] + np.asarray(offset, float)
    far = hover + far_m * np.array([np.cos(angle), np.sin(angle)])
    pos, field = samples(design, geo.victim_plane, geo.moment_dir_ned, np.stack([hover, far]), emi=0.0)
    steps = np.full(n_hover + 1, steps_hover)
    steps[-1] = steps_far
    return np.repeat(pos, [n_hover, 1], axis=0), np.repeat(field, [n_hover, 1]), steps


def test_hover_then_one_far_sample(paper_design, replay, sil):
    """The degenerate case that made the unit undefined: every sample over one point, then one
    2 m away.  The rank-deficient factor met a Givens rotation with a = 0 and |b| ~ 2e-33:
    b*b underflowed, the rotation was 0/0, the step NaN, and the next pass reduced cos(NaN)
    through an int32 cast (UBSan: 'nan is outside the range of representable values')."""
    hold = paper_design.config.locate.ring_hold_samples
    n_stored = paper_design.config.locate.fit_min_samples - 1
    _check(replay, sil, *_hover_then_far(paper_design, (n_stored - 1) * hold + 1))


@pytest.mark.parametrize("angle, offset", [(1.0, (6.0, 0.0)), (2.5, (-10.0, 5.0))])
def test_hover_then_one_far_sample_elsewhere(paper_design, replay, sil, angle, offset):
    hold = paper_design.config.locate.ring_hold_samples
    for n_stored in (19, 24, 30):
        _check(replay, sil, *_hover_then_far(paper_design, (n_stored - 1) * hold + 1,
                                             angle=angle, offset=offset, steps_hover=3))


@pytest.mark.slow
def test_long_hover_then_one_far_sample(paper_design, replay, sil):
    """1385 samples over one point at the flight's 50 work steps per sample, then one 2 m away."""
    _check(replay, sil, *_hover_then_far(paper_design, 1385, steps_hover=50, steps_far=1000))


def test_one_point(paper_design, replay, sil):
    """Every sample identical: nothing but the distance to one point is observable."""
    pos, field, steps = _hover_then_far(paper_design, 40 * paper_design.config.locate.ring_hold_samples,
                                        steps_hover=2)
    for e in _check(replay, sil, pos[:-1], field[:-1], steps[:-1]):
        assert e["radius_m"] > 5.0


def test_a_line(paper_design, replay, sil):
    """Samples on one straight line through the projection: the field is symmetric about it."""
    geo = paper_design.geometry
    t = np.linspace(-30.0, 30.0, 61)[:, None]
    for direction in ([1.0, 0.0], [0.6, 0.8]):
        path = geo.victim_plane[:2] + t * np.asarray(direction)
        pos, field = samples(paper_design, geo.victim_plane, geo.moment_dir_ned, path, emi=0.0)
        _check(replay, sil, pos, field, np.full(len(pos), 50))


@pytest.mark.slow
def test_long_hover_with_jitter(paper_design, replay, sil):
    """A search, then 3000 samples hovering with 2 cm of position noise and the authors' EMI."""
    geo = paper_design.geometry
    rng = np.random.default_rng(5)
    path = search_path(geo.victim_plane[:2], geo.start_plane[:2], 30, 40)
    hover = geo.victim_plane[:2] + 0.02 * rng.standard_normal((3000, 2))
    pos, field = samples(paper_design, geo.victim_plane, geo.moment_dir_ned, np.vstack([path, hover]), seed=5)
    _check(replay, sil, pos, field, np.full(len(pos), 20))


def test_extreme_fields_and_positions(paper_design, replay, sil):
    """Accepted extremes (the smallest and largest field, positions at the limit) contradicting
    each other, between rejected ones: subnormal, huge, just outside the window."""
    k = _limits(paper_design)
    rng = np.random.default_rng(11)
    n = 400
    fields = rng.choice(np.array([k["MIN_FIELD"], k["MAX_FIELD"], 1e-45, 1e-40, 3.4e38,
                                  np.nextafter(k["MIN_FIELD"], np.float32(0)),
                                  np.nextafter(k["MAX_FIELD"], np.float32(2)), 1e-6], np.float32), n)
    lim = k["POS_LIMIT"]
    corners = np.array([-lim, lim, 0.0, np.nextafter(lim, np.float32(np.inf)), 1e-40], np.float32)
    pos = rng.choice(corners, (n, 3)).astype(np.float32)
    pos[::3] = rng.uniform(-50, 50, (len(pos[::3]), 3))
    _check(replay, sil, pos, fields, rng.integers(0, 60, n))


def _limits(design):
    from arva_es.codegen.locate import constants
    return {c.name[len("LOCATE_"):]: np.float32(c.value) for c in constants(design)
            if c.kind == "real"}


@pytest.mark.parametrize("seed", range(3))
def test_hostile_words_in_a_search(paper_design, replay, sil, seed):
    """A search path with 5 % of its words replaced by NaN, Inf, huge, subnormal or random bits."""
    rng = np.random.default_rng(20 + seed)
    geo = paper_design.geometry
    victim = np.array([rng.uniform(-20, 20), rng.uniform(-20, 20), rng.uniform(1.5, 15)])
    path = search_path(victim[:2], victim[:2] + [30.0, 5.0], 40, 80, offset=rng.uniform(-3, 3, 2))
    pos, field = samples(paper_design, victim, random_axis(rng), path, seed=seed)
    words = np.column_stack([pos, field]).astype(np.float32).view(np.uint32)
    mask = rng.random(words.shape) < 0.05
    random_bits = rng.integers(0, 2**32, words.shape, dtype=np.uint64).astype(np.uint32)
    words[mask] = np.where(rng.random(words.shape) < 0.5, random_bits,
                           rng.choice(HOSTILE, words.shape))[mask]
    f = words.view(np.float32)
    _check(replay, sil, f[:, :3], f[:, 3], rng.integers(0, 80, len(f)))


@pytest.mark.parametrize("seed", range(2))
def test_random_inconsistent_samples(paper_design, replay, sil, seed):
    """Fields log-uniform over the whole accepted window at random points: no dipole fits."""
    rng = np.random.default_rng(40 + seed)
    k = _limits(paper_design)
    n = 300
    pos = rng.uniform(-60, 60, (n, 3)).astype(np.float32)
    field = np.exp(rng.uniform(np.log(k["MIN_FIELD"]), np.log(k["MAX_FIELD"]), n)).astype(np.float32)
    _check(replay, sil, pos, field, rng.integers(0, 80, n))


def test_routines_on_hostile_arguments(build, tmp_path):
    """Sine, cosine, cube root and the Givens rotation on NaN, Inf, huge, subnormal and random
    bit patterns: no report, the numpy reference's bits, and sine and cosine NaN exactly where
    the quadrant does not fit int32 (else the reduction's value, as before)."""
    from arva_es.codegen import mathlib
    from arva_es.host_sim.controllers.locate_ref import givens
    from arva_es.host_sim.controllers.float32 import cbrtf, cosf, sinf
    src = tmp_path / "routines.c"
    src.write_text(ROUTINES)
    exe = build("routines", src)
    rng = np.random.default_rng(3)
    edge = np.float32(mathlib.TWO_POW_31) / mathlib.TWO_OVER_PI
    near = [np.nextafter(edge, np.float32(np.inf) * sgn) for sgn in (1, -1)] + [edge]
    special = np.concatenate([HOSTILE.view(np.float32), np.float32(near), -np.float32(near),
                              np.float32([1e10, -1e10, 1024.0, 3.0, 1e-30, 1.86e-27, -2e-33])])
    a = np.concatenate([special, rng.integers(0, 2**32, 6000, dtype=np.uint64).astype(np.uint32).view(np.float32),
                        rng.uniform(-1e4, 1e4, 1000).astype(np.float32)])
    b = np.concatenate([np.zeros(len(special), np.float32) + np.float32(-1.86e-27),
                        rng.integers(0, 2**32, len(a) - len(special), dtype=np.uint64).astype(np.uint32).view(np.float32)])
    out = np.frombuffer(_sanitized(exe, np.column_stack([a, b]).tobytes()), np.float32).reshape(-1, 6)
    assert len(out) == len(a)
    with np.errstate(all="ignore"):
        ref = np.array([[sinf(x), cosf(x), cbrtf(x), *givens(x, y)] for x, y in zip(a, b)], np.float32)
        kr = a * mathlib.TWO_OVER_PI
        outside = ~((kr >= -mathlib.TWO_POW_31) & (kr < mathlib.TWO_POW_31))
    rot = b != 0       # the unit rotates only b != 0 (NaN b included: compared, never called)
    assert np.array_equal(out[:, :3].view(np.uint32), ref[:, :3].view(np.uint32))
    assert np.array_equal(out[rot, 3:].view(np.uint32), ref[rot, 3:].view(np.uint32))
    assert np.all(out[outside, :2].view(np.uint32) == mathlib.NAN_BITS)
    assert np.all(np.isfinite(out[~outside, :2]))
    assert outside.sum() > 10 and (~outside).sum() > 10
    fin = rot & np.isfinite(a) & np.isfinite(b)
    exact = np.hypot(a[fin].astype(np.float64), b[fin].astype(np.float64))
    small = exact < 3e38
    assert np.all(out[fin][small, 3] > 0) and np.all(np.isfinite(out[fin][:, 4:]))
