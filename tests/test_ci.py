"""CI runs what the README tells a newcomer to run, with and without a virtual environment."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _readme_test_command() -> str:
    blocks = re.findall(r"```\n(.*?)\n```", (ROOT / "README.md").read_text(encoding="utf-8"), re.S)
    commands = [b.strip() for b in blocks if "pytest" in b and ".ci/install" in b]
    assert len(commands) == 1, f"the README shows one test command, found {commands}"
    return commands[0]


def test_ci_runs_the_readme_test_command_outside_and_inside_a_venv():
    run = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    command = _readme_test_command()
    lines = [ln.strip() for ln in run.splitlines() if not ln.lstrip().startswith("#")]
    legs = [i for i, ln in enumerate(lines) if ln == command]
    assert len(legs) == 2, f".ci/run runs `{command}` twice (system interpreter, venv): {legs}"
    activate = next(i for i, ln in enumerate(lines) if "bin/activate" in ln)
    assert legs[0] < activate < legs[1], "the second leg runs inside the virtual environment"
    assert any("python3 -m venv" in ln for ln in lines[:activate])
    assert "set -euo pipefail" in run


def test_ci_flies_the_px4_sitl_check_last():
    lines = [ln for ln in (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
             if ln.strip() and not ln.lstrip().startswith(("#", "echo"))]
    assert "tools/px4_sitl_check.sh" in lines[-1]
