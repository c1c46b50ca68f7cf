"""The aperture pattern's design check and configuration checks (design/aperture.py)."""

from __future__ import annotations

import tomllib
from importlib import resources
from types import SimpleNamespace

import pytest

from arva_es.design import parse_config
from arva_es.design.aperture import aperture_check, entry_radius, pattern_radius, pattern_steps
from arva_es.design.config_text import with_values
from arva_es.errors import ConfigError


def _text(name: str) -> str:
    return (resources.files("arva_es.configs") / name).read_text(encoding="utf-8")


def _check(**mission):
    text = with_values(_text("default.toml"), {f"mission.{k}": v for k, v in mission.items()})
    return aperture_check(SimpleNamespace(config=parse_config(text)))


def test_default_is_tuned_with_the_pattern_on():
    assert tomllib.loads(_text("default.toml")) == {
        "extends": "tuned",
        "mission": {"aperture_time_s": 60.0, "aperture_entry_radius_m": 10.0, "dig_release_radius_m": 2.0},
        "locate": {"work_hz": 125}}
    paper = parse_config(_text("paper.toml")).mission
    assert paper.aperture_time_s == 0.0 and entry_radius(paper) == -1.0 and pattern_steps(paper, 0.1) == 0


def test_the_check_predicts_the_radius_at_the_design_depth():
    mis = parse_config(_text("default.toml")).mission
    check = _check()
    assert check.ok, check.detail
    r = pattern_radius(mis, mis.aperture_design_depth_m)
    assert r == mis.aperture_radius_gain * mis.aperture_design_depth_m
    assert f"the pattern orbit is {r:.2f} m" in check.detail
    assert entry_radius(mis) == mis.aperture_entry_radius_m and pattern_steps(mis, 0.1) == 600


@pytest.mark.parametrize("mission, why", [
    (dict(aperture_time_s=30.0), "one turn of the 16 m orbit takes 40 s"),
    (dict(aperture_radius_max_m=15.0), "the radius is clipped at the design depth"),
    (dict(aperture_speed_mps=4.0), "no faster than v_max"),
    (dict(aperture_radius_gain=3.0, aperture_radius_max_m=60.0, aperture_time_s=200.0), "out of receiver range"),
    (dict(aperture_radius_min_m=1.0), "centripetal 6.25 m/s^2 on the smallest orbit"),
], ids=lambda v: v if isinstance(v, str) else "")
def test_the_check_fails_a_pattern_that_cannot_be_flown(mission, why):
    assert not _check(**mission).ok, why


def test_no_pattern_passes_the_check():
    check = _check(aperture_time_s=0.0, aperture_speed_mps=29.0)
    assert check.ok and "no aperture pattern" in check.detail


@pytest.mark.parametrize("mission, message", [
    (dict(aperture_radius_min_m=21.0), "aperture_radius_max_m"),
    (dict(aperture_entry_radius_m=0.2), "aperture_entry_radius_m"),
])
def test_inconsistent_pattern_keys_are_refused(mission, message):
    with pytest.raises(ConfigError, match=message):
        with_values(_text("default.toml"), {f"mission.{k}": v for k, v in mission.items()})


def test_the_radius_follows_the_depth_within_its_clamp():
    mis = parse_config(_text("default.toml")).mission
    assert pattern_radius(mis, 10.0) == 10.0
    assert pattern_radius(mis, 1.0) == mis.aperture_radius_min_m
    assert pattern_radius(mis, 100.0) == mis.aperture_radius_max_m
    assert pattern_radius(mis, float("nan")) == mis.aperture_radius_min_m
