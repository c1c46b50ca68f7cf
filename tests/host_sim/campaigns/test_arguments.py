"""Every bad argument of ``arva-es campaign`` is bounded and named: exit 2, one line naming
the error, nothing written."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from arva_es import cli
from tests.processes import children, kill_parent_and_check_workers_die
from arva_es.design.config import PAPER_CONFIG_PATH

#: A small campaign without faults (short runs, nominal starts).
SPEC = """
[campaign]
runs = 4
seed = 7
duration_s = 30.0

[victim]
distance_m = { uniform = [15.0, 30.0] }
bearing_rad = { uniform = [-3.14159265, 3.14159265] }
depth_m = DEPTH

[transmitter]
azimuth_rad = { uniform = [-3.14159265, 3.14159265] }
sin_elevation = { uniform = [-1.0, 1.0] }

[start]
offset_ned_m = [0.0, 0.0, 0.0]
velocity_ned_mps = [0.0, 0.0, 0.0]

[wind]
speed_mps = 0.0
direction_rad = 0.0
vertical_mps = 0.0

[estimator]
sigma = [0.02, 0.05, 0.005, 0.01]
scale = 1.0

[arva]
emi_scale = 1.0
"""


def _spec(tmp_path: Path, depth: str = "{ uniform = [8.0, 15.0] }") -> Path:
    p = tmp_path / "spec.toml"
    p.write_text(SPEC.replace("DEPTH", depth))
    return p


def _refused(capsys, argv, *words) -> str:
    """Run the CLI, expect exit 2 and one stderr line holding every word; return that line."""
    assert cli.main([str(a) for a in argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    for w in words:
        assert w in err, (w, err)
    return err


@pytest.mark.parametrize("runs", ["0", "-3", "1000001", "1000000000000"])
def test_runs_outside_the_specs_bounds_are_refused(runs, tmp_path, capsys):
    out = tmp_path / "c"
    _refused(capsys, ["campaign", "--spec", _spec(tmp_path), "--runs", runs, "--out", out],
             "InputError", "--runs", "[1, 1000000]")
    assert not out.exists()


def test_the_spec_bounds_runs_alike(tmp_path, capsys):
    spec = _spec(tmp_path)
    spec.write_text(spec.read_text().replace("runs = 4", "runs = 1000001"))
    _refused(capsys, ["campaign", "--spec", spec, "--out", tmp_path / "c"],
             "CampaignSpecError", "campaign.runs", "[1, 1000000]")
    assert not (tmp_path / "c").exists()


def test_jobs_below_one_is_refused(tmp_path, capsys):
    _refused(capsys, ["campaign", "--spec", _spec(tmp_path), "--jobs", "0", "--out", tmp_path / "c"],
             "InputError", "--jobs must be >= 1")
    assert not (tmp_path / "c").exists()


@pytest.mark.parametrize("address", ["not a url", "tcp://localhost", "http://localhost:8786"])
def test_a_bad_scheduler_address_writes_nothing(address, tmp_path, capsys):
    _refused(capsys, ["campaign", "--spec", _spec(tmp_path), "--scheduler", address, "--out", tmp_path / "c"],
             "InputError", "--scheduler")
    assert not (tmp_path / "c").exists()


def test_an_unreachable_scheduler_writes_nothing_so_a_retry_works(tmp_path, capsys, monkeypatch):
    pytest.importorskip("dask.distributed")
    from arva_es import pool
    monkeypatch.setattr(pool, "SCHEDULER_TIMEOUT_S", 1.0)
    out = tmp_path / "c"
    _refused(capsys, ["campaign", "--spec", _spec(tmp_path), "--scheduler", "tcp://127.0.0.1:9", "--out", out],
             "InputError", "cannot reach the Dask scheduler at tcp://127.0.0.1:9")
    assert not out.exists() or list(out.iterdir()) == []


@pytest.mark.parametrize("which", ["--spec", "--config"])
def test_non_utf8_spec_or_config_is_a_named_error(which, tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_bytes("runs = 4  # caf\u00e9\n".encode("latin-1"))
    argv = ["campaign", "--out", tmp_path / "c", which, bad]
    if which == "--config":
        argv += ["--spec", _spec(tmp_path)]
    err = _refused(capsys, argv, "not UTF-8 text", str(bad))
    assert ("CampaignSpecError" if which == "--spec" else "ConfigError") in err
    assert not (tmp_path / "c").exists()


@pytest.mark.parametrize("depth", ["{ uniform = [-5.0, -1.0] }", "-2.0", "0.0", "{ normal = [1.0, 1.0] }"])
def test_a_victim_above_or_on_the_search_plane_is_refused(depth, tmp_path, capsys):
    _refused(capsys, ["campaign", "--spec", _spec(tmp_path, depth), "--out", tmp_path / "c"],
             "CampaignSpecError", "victim.depth_m", "below the search plane")
    assert not (tmp_path / "c").exists()


def _folder(tmp_path: Path, lines: list[str]) -> Path:
    """A campaign folder as ``arva-es campaign`` leaves it, with these records lines."""
    out = tmp_path / "c"
    out.mkdir()
    (out / "campaign.json").write_text(json.dumps({
        "config_source": "paper", "spec_source": "spec.toml", "runs": 4,
        "config_text": PAPER_CONFIG_PATH.read_text(encoding="utf-8"),
        "spec_text": _spec(tmp_path).read_text()}))
    (out / "records.jsonl").write_text("".join(lines))
    return out


GOOD = json.dumps({"run": 0, "outcome": "success"}) + "\n"


@pytest.mark.parametrize("lines, line, why", [
    ([GOOD, '{"run": "x"}\n'], 2, "run id"),
    ([GOOD, "garbage\n", json.dumps({"run": 1, "outcome": "success"}) + "\n"], 2, "not JSON"),
    (['[1, 2]\n', GOOD], 1, "not a JSON object"),
    ([GOOD, '{"run": -1, "outcome": "success"}\n'], 2, "run id"),
    ([GOOD, '{"run": 1}\n'], 2, "outcome"),
])
def test_a_corrupt_record_is_reported_by_line_never_cut(lines, line, why, tmp_path, capsys):
    out = _folder(tmp_path, lines)
    before = (out / "records.jsonl").read_bytes()
    _refused(capsys, ["campaign", "--out", out, "--resume"], "CampaignFolderError",
             f"records.jsonl: line {line}", why)
    assert (out / "records.jsonl").read_bytes() == before
    assert sorted(p.name for p in out.iterdir()) == ["campaign.json", "records.jsonl"]
    _refused(capsys, ["sim", "--campaign", out, "--run", "0", "--out", tmp_path / "r"],
             f"records.jsonl: line {line}")
    assert not (tmp_path / "r").exists()


def test_tune_bounds_its_trials_and_runs(tmp_path, capsys):
    spec = _spec(tmp_path)
    for argv, word in ((["--trials", "0"], "--trials"), (["--trials", "100001"], "--trials"),
                       (["--trials", "2", "--runs", "1000001"], "--runs"),
                       (["--trials", "2", "--min-success", "1.5"], "--min-success"),
                       (["--trials", "2", "--jobs", "0"], "--jobs"),
                       (["--trials", "2", "--scheduler", "nope"], "--scheduler"),
                       (["--trials", "2", "--max-minutes", "0"], "--max-minutes"),
                       (["--trials", "2", "--max-minutes", "nan"], "--max-minutes")):
        _refused(capsys, ["tune", "--spec", spec, "--out", tmp_path / "t", *argv], word)
    assert not (tmp_path / "t").exists()


@pytest.mark.slow
def test_jobs_are_capped_at_the_runs_left_and_the_cap_is_said(tmp_path, capsys):
    out = tmp_path / "c"
    assert cli.main(["campaign", "--spec", str(_spec(tmp_path)), "--runs", "2", "--jobs", "100000",
                     "--out", str(out), "--json", "--no-figures"]) == 0
    captured = capsys.readouterr()
    assert "--jobs 100000 capped at" in captured.err and "2 runs to fly" in captured.err
    report = json.loads(captured.out)
    assert report["jobs"] <= 2
    assert len((out / "records.jsonl").read_text().splitlines()) == 2


@pytest.mark.slow
@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads /proc to find the workers")
def test_campaign_workers_die_when_the_campaign_is_killed(tmp_path):
    """SIGKILL of the campaign process alone (not its group): its workers go too."""
    spec = _spec(tmp_path)
    spec.write_text(spec.read_text().replace("duration_s = 30.0", "duration_s = 600.0").replace("runs = 4", "runs = 400"))
    out = tmp_path / "c"
    proc = subprocess.Popen([sys.executable, "-m", "arva_es.cli", "campaign", "--spec", str(spec), "--jobs", "2",
                             "--out", str(out), "--json", "--no-figures"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    workers = []
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None and not (out / "records.jsonl").exists():
            time.sleep(0.05)
        while time.monotonic() < deadline and proc.poll() is None and len(workers) < 2:
            workers = children(proc.pid)
            time.sleep(0.05)
        assert proc.poll() is None and workers, "the campaign ended before it could be killed"
    finally:
        kill_parent_and_check_workers_die(proc, workers, "campaign workers")


