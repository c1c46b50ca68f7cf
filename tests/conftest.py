"""Shared test helpers: toolchain requirements (a failure in CI, a skip elsewhere) and options."""

from __future__ import annotations

import os
import shutil

import pytest


def pytest_addoption(parser):
    parser.addoption("--update-golden", action="store_true", default=False,
                     help="rewrite golden files (firmware/generated/ and friends) instead of comparing")


def in_ci() -> bool:
    return os.environ.get("CI", "").lower() in ("1", "true", "yes")


def require_tool(name: str, hint: str = "") -> str:
    """Path of an external tool; skips the test locally, fails it in CI (CI=true)."""
    path = shutil.which(name)
    if path:
        return path
    msg = f"{name} not found on PATH" + (f" ({hint})" if hint else "")
    if in_ci():
        pytest.fail(f"{msg}: required in CI", pytrace=False)
    pytest.skip(msg)


def require_module(name: str) -> None:
    """Import check with the same CI policy as :func:`require_tool`."""
    try:
        __import__(name)
    except ImportError as exc:
        if in_ci():
            pytest.fail(f"python module {name} missing: required in CI ({exc})", pytrace=False)
        pytest.skip(f"python module {name} missing")


@pytest.fixture(scope="session")
def paper_design():
    """The design of configs/paper.toml, computed once per test run."""
    from arva_es.design import compute_design, load_config
    return compute_design(load_config("paper"))


@pytest.fixture(scope="session")
def tuned_design():
    """The design of configs/tuned.toml (the tuning a flight should use), computed once per test run."""
    from importlib import resources

    from arva_es.design import compute_design, parse_config
    return compute_design(parse_config((resources.files("arva_es.configs") / "tuned.toml").read_text(encoding="utf-8")))


@pytest.fixture(scope="session")
def default_design():
    """The design of configs/default.toml (the recommended configuration: tuned.toml with the
    aperture pattern on), once per test run; loaded by name, as the commands load it, so
    that its generated files name it."""
    from arva_es.design import compute_design, load_config
    return compute_design(load_config("default"))


@pytest.fixture(scope="session")
def aperture_design():
    """paper.toml with the aperture pattern on (mission.aperture_time_s = 60 s, as in
    configs/default.toml): the pattern's own tests fly it on the paper's ES, whose deep-victim
    cases they were chosen on, whatever the recommended configuration's ES tuning is."""
    from importlib import resources

    from arva_es.design import compute_design, parse_config
    from arva_es.design.config_text import with_values
    text = (resources.files("arva_es.configs") / "paper.toml").read_text(encoding="utf-8")
    return compute_design(parse_config(with_values(text, {"mission.aperture_time_s": 60.0})))


def schedule_config_text(**es_values) -> str:
    """configs/tuned.toml (the shipped orbit schedule) with ``[es]`` values replaced."""
    from importlib import resources
    from arva_es.design.config_text import with_values
    text = (resources.files("arva_es.configs") / "tuned.toml").read_text(encoding="utf-8")
    return with_values(text, {f"es.{key}": _toml_value(value) for key, value in es_values.items()})


def _toml_value(value):
    """A value given as TOML text (``"20.0"``) or as a number."""
    import tomllib
    return tomllib.loads(f"v = {value}")["v"] if isinstance(value, str) else value


@pytest.fixture(scope="session")
def schedule_design():
    """configs/tuned.toml with an orbit schedule that settles on the first orbit (any move
    counts as settled) wherever the small orbit's heading noise stays below 0.3 rad (y <= 39.8:
    over p* of the paper's victim, not 40 m away, so check es_noise still passes): exercises
    the small orbit within seconds of a start near p*."""
    from arva_es.design import compute_design, parse_config
    return compute_design(parse_config(schedule_config_text(settle_step_m=100.0, release_step_m=100.0,
                                                            settle_orbits=1,
                                                            settle_heading_noise_max_rad=0.3)))


@pytest.fixture(scope="session")
def quick_resume_design():
    """configs/tuned.toml with the strips resumed 6 s after the signal is lost (instead of 60 s),
    so that one short flight passes the first signal, the hold and the resume."""
    from importlib import resources
    from arva_es.design import compute_design, parse_config
    from arva_es.design.config_text import with_values
    text = (resources.files("arva_es.configs") / "tuned.toml").read_text(encoding="utf-8")
    return compute_design(parse_config(with_values(text, {"mission.strip_resume_s": 6.0})))
