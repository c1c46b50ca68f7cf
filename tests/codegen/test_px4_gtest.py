"""The module's gtest (ArvaLibraryTest.cpp, declared with PX4's px4_add_unit_gtest) built as
PX4's build builds it, against the real PX4 API snapshot, and run: it passes on the generated
library and fails, naming the first word that differs, once a generated constant is changed
by hand."""

from __future__ import annotations

import re
import subprocess

import pytest

from arva_es.codegen import px4
from tests.codegen import px4_api
from tests.conftest import in_ci, require_tool

pytestmark = pytest.mark.slow   # PX4 compiles of the library and a googletest link

MODULE = px4.DEFAULT_NAME
GTEST_HEADER = "/usr/include/gtest/gtest.h"


@pytest.fixture(scope="module")
def module_files(paper_design):
    from arva_es.host_sim.controllers.vectors import library_vectors
    return px4.render_module(paper_design, MODULE, library_vectors(paper_design))


def _require():
    for tool in ("g++", "gcc"):
        require_tool(tool)
    import os
    missing = [what for what, ok in (("the PX4 API snapshot", px4_api.available()),
                                     ("googletest (apt-get install libgtest-dev)", os.path.isfile(GTEST_HEADER)))
               if not ok]
    if missing:
        msg = "the PX4 gtest needs " + " and ".join(missing)
        if in_ci():
            pytest.fail(msg + ": required in CI", pytrace=False)
        pytest.skip(msg)


def _run_gtest(files, tmp_path):
    root = tmp_path / "root"
    px4_api.layout(root, {MODULE: files})
    exe = px4_api.build_gtest(root, MODULE, tmp_path / "obj")
    return subprocess.run([str(exe)], capture_output=True, text=True, timeout=120)


def test_module_declares_its_gtest(module_files):
    declared = px4_api.cmake_gtest(module_files["CMakeLists.txt"])
    assert declared is not None
    src, extra = declared
    assert src == "ArvaLibraryTest.cpp" and src in module_files
    assert sorted(extra) == sorted(f for f in module_files if f.startswith("lib/") and f.endswith(".c"))
    # the test is not part of the flight module
    assert src not in px4_api.cmake_sources(module_files["CMakeLists.txt"])


def test_module_without_vectors_has_no_gtest(paper_design):
    files = px4.render_module(paper_design, MODULE)
    assert "ArvaLibraryTest.cpp" not in files and px4_api.cmake_gtest(files["CMakeLists.txt"]) is None


def test_gtest_passes_on_the_generated_library(module_files, tmp_path):
    _require()
    res = _run_gtest(module_files, tmp_path)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-2000:]
    assert "[  PASSED  ] 2 tests" in res.stdout


def test_gtest_fails_on_a_constant_changed_by_hand(module_files, tmp_path):
    """The roll loop's velocity gain (ARVA_ES_ROLL_GT, arva_es_config.h; the cascade uses it on
    every tick) edited by hand by 0.1 %:
    the tick's outputs move and the gtest names the first word that differs; the localisation
    does not read the gain and still passes."""
    _require()
    cfg = module_files["lib/arva_es_config.h"]
    line = re.search(r"(#define ARVA_ES_ROLL_GT \(\(arva_es_real_t\))(\S+)f\)", cfg)
    assert line, "ARVA_ES_ROLL_GT not found in arva_es_config.h"
    edited = f"{float(line.group(2)) * 1.001:.8e}"
    files = dict(module_files)
    files["lib/arva_es_config.h"] = cfg.replace(line.group(0), f"{line.group(1)}{edited}f)", 1)
    assert files["lib/arva_es_config.h"] != cfg
    res = _run_gtest(files, tmp_path)
    assert res.returncode != 0
    assert "TickGivesTheHostWords" in res.stdout and "output word" in res.stdout
    assert "[  FAILED  ] ArvaLibraryTest.TickGivesTheHostWords" in res.stdout
    assert "[  FAILED  ] ArvaLibraryTest.LocalisationGivesTheHostEstimate" not in res.stdout
