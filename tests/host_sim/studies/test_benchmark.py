"""The benchmark script runs and prints its figures (no timing is asserted: the machine is shared)."""

import re

import pytest

from tests.conftest import require_tool


@pytest.mark.slow
def test_benchmark_prints_per_run_wall_time_and_runs_per_core_minute(capsys):
    """Also the campaign's real per-run cost: ES-only share, CPU-s per run all included."""
    require_tool("gcc", "the plant and the compiled loop are C")
    from arva_es.host_sim.studies.benchmark import main
    assert main(["--duration", "2", "--sil-runs", "1", "--compiled-runs", "2", "--campaign-runs", "2"]) == 0
    out = capsys.readouterr().out
    for what in ("without the localisation", "with the localisation in the loop"):
        assert re.search(rf"compiled SIL 2 s closed loop {what}: median [0-9.]+ s wall in C, [0-9.]+ s wall "
                         r"\([0-9.]+ s CPU\) per run .* [0-9]+ runs per core-minute by wall time", out), out
    assert len(re.findall(r"per run: C loop [0-9.]+ s, noise draw [0-9.]+ s, metrics [0-9.]+ s", out)) == 2, out
    assert re.search(r"localisation in the loop: \+-?[0-9.]+ s wall per run \(x[0-9.]+\)", out), out
    assert "SIL 2 s closed loop" in out and "MIL 2 s closed loop" in out
    assert re.search(r"with paper, runs 0-1: [0-2] of 2 runs \([0-9]+ %\) judged on the "
                     r"ES-only flight", out), out
    assert re.search(r"CPU-s per run in the worker: [0-9.]+ \(C loop, the mission with the ES-only flight "
                     r"alongside: [0-9.]+; the rest -?[0-9.]+", out), out
    assert re.search(r"CPU-s per run all included \(worker process, IPC, records; --jobs 1\): [0-9.]+, [0-9]+ runs "
                     r"per core-minute; 1000 runs on 2 cores: [0-9]+ s \+ the report \(same records as in-process: "
                     r"yes\)", out), out
    assert re.search(r"report with its figures [0-9.]+ s CPU", out) and "load average" in out, out


def test_zero_runs_skip_their_measurement(capsys):
    """``--sil-runs 0`` (and the other counts at 0) skip a measurement instead of taking the
    median of nothing; a negative count is refused by the parser."""
    from arva_es.host_sim.studies.benchmark import main
    assert main(["--duration", "1", "--sil-runs", "0", "--compiled-runs", "0", "--campaign-runs", "0"]) == 0
    out = capsys.readouterr().out
    assert "SIL (Python-driven) loop: skipped (--sil-runs 0)" in out
    assert "compiled SIL loop: skipped (--compiled-runs 0)" in out and "MIL 1 s closed loop" in out
    with pytest.raises(SystemExit) as exc:
        main(["--sil-runs", "-1"])
    assert exc.value.code == 2 and "expected a number of runs >= 0" in capsys.readouterr().err
