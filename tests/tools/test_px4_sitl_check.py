"""tools/px4_sitl_check.sh with a user's venv active, without building PX4: a stand-in
``make`` and ``python3`` record what the script runs them with."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "tools" / "px4_sitl_check.sh"

RECORDER = """#!/bin/sh
{{ echo "argv: $*"; echo "VIRTUAL_ENV=${{VIRTUAL_ENV-<unset>}}"; echo "python3=$(command -v python3)"; }} >> {log}
exit 0
"""


def _stand_in(path: Path, log: Path) -> None:
    path.write_text(RECORDER.format(log=log))
    path.chmod(0o755)


def test_the_px4_build_uses_the_checks_venv_not_the_users(tmp_path):
    px4 = tmp_path / "px4"
    px4.mkdir()                                           # an existing tree: nothing unpacked
    venv = tmp_path / "px4-venv"                          # the check's PX4 venv, up to date
    (venv / "bin").mkdir(parents=True)
    shutil.copy(ROOT / "tools" / "px4_sitl_requirements.txt", venv / "requirements.txt")
    _stand_in(venv / "bin" / "python", tmp_path / "px4-venv-python.log")
    (venv / "bin" / "python3").symlink_to("python")
    user = tmp_path / "user-venv"                         # the user's active venv
    (user / "bin").mkdir(parents=True)
    _stand_in(user / "bin" / "python3", tmp_path / "helper.log")
    tools = tmp_path / "tools"
    tools.mkdir()
    _stand_in(tools / "make", tmp_path / "make.log")
    env = {**os.environ, "VIRTUAL_ENV": str(user), "PATH": f"{user / 'bin'}:{tools}:{os.environ['PATH']}"}
    env.pop("CCACHE_DIR", None)
    proc = subprocess.run(["bash", str(SCRIPT), str(px4), "--duration", "5"], env=env,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    make = (tmp_path / "make.log").read_text()
    assert "VIRTUAL_ENV=<unset>" in make                  # FindPython3 cannot prefer the user's venv
    assert f"PYTHON_EXECUTABLE={venv}/bin/python" in make
    assert f"CMAKE_ARGS=-DPython3_EXECUTABLE={venv}/bin/python" in make
    assert f"python3={venv}/bin/python3" in make          # and the PX4 venv is first on PATH
    assert f"EXTERNAL_MODULES_LOCATION={px4}-modules" in make
    helper = (tmp_path / "helper.log").read_text().splitlines()   # the helper: the user's python3
    calls = [(Path(line.split()[1]).name, line.split()[2]) for line in helper if line.startswith("argv:")]
    # the modules written, the module's gtest built with the build's commands, then the flights
    assert calls == [("px4_sitl.py", "modules"), ("px4_gtest.py", "--build"), ("px4_sitl.py", "fly")]
    assert not (tmp_path / "px4-venv-python.log").exists()
