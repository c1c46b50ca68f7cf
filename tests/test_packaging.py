"""One installable package: the wheel holds only ``arva_es`` and runs from any folder."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from tests.conftest import require_tool

ROOT = Path(__file__).resolve().parents[1]
STAGES = ("design", "codegen", "firmware", "host_sim", "configs")
BARE_IMPORT = re.compile(rf"^\s*(?:import|from)\s+(?:{'|'.join(STAGES)})(?:\.|\s|$)", re.M)


def test_no_bare_stage_imports_anywhere():
    """Every import goes through ``arva_es`` (PyPI has packages named design and codegen)."""
    offenders = []
    for folder in ("arva_es", *STAGES, "tests"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            for m in BARE_IMPORT.finditer(path.read_text(encoding="utf-8")):
                line = path.read_text(encoding="utf-8")[:m.start()].count("\n") + 1
                offenders.append(f"{path.relative_to(ROOT)}:{line}: {m.group(0).strip()}")
    assert offenders == []


def test_the_pattern_catches_bare_imports():
    assert BARE_IMPORT.search("import design\n") and BARE_IMPORT.search("from codegen.x import y")
    assert BARE_IMPORT.search("    from host_sim import sil")
    assert not BARE_IMPORT.search("from arva_es.design import x\nimport designer\n")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel, built from a copy of the checkout (the build leaves egg-info and build/;
    a virtual environment in the checkout, as the README suggests, is not copied)."""
    src = tmp_path_factory.mktemp("src") / "arva-es"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        ".git", "build", "*.egg-info", "__pycache__", "out", ".pytest_cache", ".venv", "venv"))
    dist = src.parent / "dist"
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q",
                           "-w", str(dist), str(src)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    (whl,) = dist.glob("arva_es-*.whl")
    return whl


@pytest.mark.slow
def test_wheel_holds_one_import_package_with_its_data(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names}
    assert tops == {"arva_es", next(t for t in tops if t.endswith(".dist-info"))}
    for needed in ("arva_es/configs/paper.toml", "arva_es/codegen/templates/arva_es.c.j2",
                   "arva_es/codegen/templates/px4/module.cpp.j2", "arva_es/firmware/target/startup.c",
                   "arva_es/cli.py", "arva_es/commands/campaign.py", "arva_es/design/config.py"):
        assert needed in names, needed


def fresh_venv(where: Path) -> Path:
    """A new venv of the base interpreter that sees this environment's dependencies.

    Whether the tests run in a venv or on a system interpreter, the new venv is made by the
    base interpreter (not ``--system-site-packages``: from inside a venv those are the base
    interpreter's, without this venv's numpy or control), and a ``.pth`` file lists this
    environment's site-packages folders.  Python appends a ``.pth`` file's folders to
    ``sys.path`` without reading the ``.pth`` files inside them, so an editable install of
    the checkout there stays invisible: ``arva_es`` can only come from the wheel.  Returns
    the venv's python.
    """
    import site
    import sysconfig
    base = getattr(sys, "_base_executable", None) or sys.executable
    subprocess.run([base, "-m", "venv", str(where)], check=True)
    py = where / "bin" / "python"
    purelib = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                             capture_output=True, text=True, check=True).stdout.strip()
    ours = [*site.getsitepackages(), sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]]
    if site.ENABLE_USER_SITE:
        ours.append(site.getusersitepackages())
    dirs = list(dict.fromkeys(d for d in ours if Path(d).is_dir()))
    (Path(purelib) / "this-environments-dependencies.pth").write_text("\n".join(dirs) + "\n")
    return py


@pytest.mark.slow
def test_wheel_in_a_fresh_venv_designs_and_runs_from_another_folder(wheel, tmp_path):
    require_tool("gcc", "the SIL build and the plant are compiled C")
    venv = tmp_path / "venv"
    py = fresh_venv(venv)
    exe = venv / "bin" / "arva-es"
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)], check=True)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()

    def run(*argv):
        return subprocess.run([str(exe), *argv], cwd=elsewhere, capture_output=True, text=True,
                              env={**os.environ, "PYTHONPATH": ""})

    where = subprocess.run([str(py), "-c", "import arva_es.cli as m; print(m.__file__)"],
                           cwd=elsewhere, capture_output=True, text=True, check=True).stdout
    assert Path(where.strip()).is_relative_to(venv), where      # the wheel, not the checkout
    tuned = run("design", "--config", "tuned")                 # a packaged configuration by name
    assert tuned.returncode == 0 and "tuned.toml" in tuned.stdout, tuned.stderr
    design = run("design")                                    # the recommended one, an overlay chain
    assert design.returncode == 0, design.stderr
    assert "all checks passed" in design.stdout and "default.toml" in design.stdout
    refused = run("generate")
    assert refused.returncode == 2 and "--out DIR is required" in refused.stderr
    out = elsewhere / "paper"
    result = run("run", "--out", str(out), "--duration", "150")
    assert result.returncode == 0, result.stdout + result.stderr
    assert (out / "metrics.json").is_file() and (out / "generated" / "arva_es.c").is_file()
    assert sorted(p.name for p in elsewhere.iterdir()) == ["paper"]
