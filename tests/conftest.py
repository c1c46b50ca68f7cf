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
    """The design of configs/paper.toml, computed once per session."""
    from arva_es.design import compute_design, load_config
    return compute_design(load_config())
