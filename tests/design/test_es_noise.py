"""The noise-aware ES heading gain and design check 5c (es_noise, design/es_noise.py)."""

import math
import tomllib
from importlib import resources

import pytest
import tomlkit

from arva_es.design import compute_design, parse_config
from arva_es.design.config_text import key_path
from arva_es.design.es_noise import (Y4_KNEE_MAX, emi_sigma, es_noise_prediction, heading_knee,
                                     lowpass_noise_gain)
from arva_es.errors import ConfigError


def _text(name: str) -> str:
    return (resources.files("arva_es.configs") / name).read_text(encoding="utf-8")


def _with(text: str, key: str, value: str) -> str:
    """``text`` with ``key`` set to the TOML value ``value`` (no validation: the tests need
    values the schema refuses too)."""
    doc = tomlkit.parse(text)
    table, name = key_path(key).split(".", 1)
    doc.setdefault(table, tomlkit.table())[name] = tomllib.loads(f"v = {value}")["v"]
    return tomlkit.dumps(doc)


@pytest.fixture(scope="module")
def tuned(tuned_design):
    """configs/tuned.toml's design (computed once per test run by tests/conftest.py)."""
    return tuned_design


def _check(d):
    return next(c for c in d.checks if c.name == "es_noise")


def test_knee_puts_the_qualified_heading_noise_at_the_bound(tuned):
    es, arva, cfg = tuned.es, tuned.arva, tuned.config.arva
    y4 = es.y4_knee
    noise = es.kappa * lowpass_noise_gain(arva.lowpass) * y4 * emi_sigma(cfg.qualified_noise_max) / 3.0
    assert noise == pytest.approx(cfg.heading_noise_max_rad, rel=1e-12)
    # beyond the knee (here y = 2 y_knee) the gain falls as 1/y^4: the noise stays at the bound
    far = 16.0 * y4
    gain = es.kappa_y4 / far
    assert gain == pytest.approx(es.kappa / 16.0)
    assert gain * lowpass_noise_gain(arva.lowpass) * far * emi_sigma(cfg.qualified_noise_max) / 3.0 \
        == pytest.approx(cfg.heading_noise_max_rad, rel=1e-12)
    assert 40.0 < y4 ** 0.25 < 120.0           # the knee is tens of metres away, not at the victim


def test_white_noise_gain_of_the_lowpass_matches_its_impulse_response(tuned):
    lp = tuned.arva.lowpass
    h = [lp.b] + [lp.b * (1.0 + lp.a) * lp.a ** (k - 1) for k in range(1, 400)]
    assert lowpass_noise_gain(lp) == pytest.approx(math.sqrt(sum(v * v for v in h)), rel=1e-9)


def test_no_qualified_emi_means_no_knee(tuned):
    assert heading_knee(0.4, tuned.arva.lowpass, 0.0, 0.5) == Y4_KNEE_MAX
    # 1e3 rad: the knee lies beyond the receiver range (y of the broadside field there)
    y_range = (4.0 * math.pi) ** (1 / 3) * tuned.config.sim.arva_range_m
    assert heading_knee(0.4, tuned.arva.lowpass, 7e-7, 1e3) ** 0.25 > 3.0 * y_range


@pytest.mark.parametrize("name", ["paper_design", "tuned_design"])
def test_shipped_configurations_pass_es_noise(name, request):
    d = request.getfixturevalue(name)                # the shipped designs, computed once per run
    c = _check(d)
    assert c.ok, c.detail


def test_es_noise_fails_the_tuned_gain_without_its_limit():
    """kappa 0.4 with the gain limit disabled, at the qualified 3x EMI: the random walk that
    diverged 18 % of the far, noisy campaign runs (CONTROLLER.md, "ES under EMI")."""
    d = compute_design(parse_config(_with(_text("tuned.toml"), "heading_noise_max_rad", "1000.0")))
    c = _check(d)
    assert not c.ok, c.detail
    assert not d.ok and [f.name for f in d.failed] == ["es_noise"]


def test_prediction_random_walks_without_the_limit_and_closes_in_with_it(tuned):
    q = tuned.config.arva.qualified_noise_max
    with_limit = es_noise_prediction(tuned, noise_max=q, start_m=40.0)
    without = es_noise_prediction(tuned, noise_max=q, start_m=40.0, y4_knee=Y4_KNEE_MAX)
    assert with_limit.heading_noise_start_rad <= tuned.config.arva.heading_noise_max_rad + 1e-9
    assert without.heading_noise_start_rad > 1.5
    assert with_limit.closed_in >= 0.95 and with_limit.lost <= 0.05
    assert without.lost > 0.15 and without.closed_in < 0.85


def test_qualified_emi_below_the_flown_emi_is_refused():
    with pytest.raises(ConfigError, match="arva.qualified_noise_max"):
        parse_config(_with(_text("paper.toml"), "qualified_noise_max", "1e-7"))


def test_es_noise_flies_the_orbit_schedule(tuned):
    """The walkers that close in on the victim settle and fly the small orbit: most of them with
    the 1.96 m orbit (alpha 2.5 -> 0.625, the tuning this was measured with: 74 %), some with
    tuned.toml's 2.77 m one (10 %: on the check's weakest field under the qualified EMI its centre
    moves more than settle_step_m per orbit; over the default campaign the shallow victims settle)."""
    text = _text("tuned.toml")
    for key, value in (("alpha_max", "2.5"), ("alpha_near", "0.625")):
        text = _with(text, key, value)
    small = compute_design(parse_config(text))
    p = es_noise_prediction(small)
    assert small.es.scheduled and p.closed_in >= 0.95 and p.small_orbit >= 0.5, p   # 74 % (lambda 4 s)
    p = es_noise_prediction(tuned)
    assert tuned.es.scheduled and p.closed_in >= 0.95 and p.small_orbit >= 0.05, p  # 10 %


def test_es_noise_fails_a_schedule_that_shrinks_the_orbit_far_away():
    """Any move counts as settled and no noise limit on the small orbit: it shrinks on the
    first orbits, 40 m away, where the gain is at the knee and the descent falls with alpha."""
    text = _text("tuned.toml")
    for key, value in (("alpha_near", "0.05"), ("settle_step_m", "100.0"), ("release_step_m", "100.0"),
                       ("settle_heading_noise_max_rad", "1000.0")):
        text = _with(text, key, value)
    d = compute_design(parse_config(text))
    c = _check(d)
    assert not c.ok, c.detail
    assert "on the small orbit" in c.detail
