"""The random-scenario mission campaign (host_sim/studies/locate_campaign.py): scenarios that lure a
fit into a confident wrong dig point, and the scenario draw of a narrower depth range."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import require_tool


#: Scenarios that lure a fit into a confident wrong dig point: (seed, depth range, flight s,
#: depth m).  Run 70 of the default set (4.1 m): without the position noise in the weights and
#: the rival minima in the radius (firmware/LOCATE.md, "Noise model", "Publish") its fit
#: publishes a dig point 1.71 m off with a 95 % radius of 0.34 m at 27 s.  Run 6 of the 1-5 m
#: set (2.35 m): its best start converges above the plane; discarded instead of mirrored
#: ("end_start"), a fit 0.98 m off is published with a 0.30 m radius at 44 s.
LURING_CASES = {"run70": (70, (1.0, 15.0), 60.0, 4.13), "shallow_run6": (6, (1.0, 5.0), 50.0, 2.35)}


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(LURING_CASES))
def test_luring_scenarios_are_not_confident_and_wrong(case):
    """Flown again: no published fit confident enough for DIG is farther from the projection
    than the DIG radius, and the mission never holds a wrong dig point."""
    require_tool("gcc", "SIL compiles the generated C")
    from arva_es.host_sim.studies import locate_campaign as lc
    seed, depths, duration, depth = LURING_CASES[case]
    out = lc.one_run((seed, duration, depths))
    assert abs(out["depth_m"] - depth) < 0.01
    design = lc.noisy_design()
    assert out["dig_outcome"] != "confidently_wrong", out
    assert out["confident_fits"] >= 1, out        # the fit becomes confident, and is right
    assert out["confident_max_error_m"] <= design.config.mission.dig_radius_m, out
    assert out["dig_outcome"] == "found", out


def test_depth_range_keeps_the_rest_of_the_scenario(paper_design):
    from arva_es.host_sim.studies.locate_campaign import DEPTHS_M, scenario
    full = scenario(paper_design, 5)
    shallow = scenario(paper_design, 5, (1.0, 5.0))
    assert DEPTHS_M[0] <= full[2] <= DEPTHS_M[1] and 1.0 <= shallow[2] <= 5.0
    assert np.allclose(full[1], shallow[1]) and np.allclose(full[0].moment_dir, shallow[0].moment_dir)
    assert full[2] == scenario(paper_design, 5, DEPTHS_M)[2]


def _fake_run(args) -> dict:
    """A run that reports its seed and its worker's parent-death signal (Linux prctl), the
    later seeds finishing first."""
    import ctypes
    import os
    import signal
    import sys
    import time
    seed, duration, _ = args
    time.sleep(0.2 * (3 - seed))
    sig = ctypes.c_int(-1)
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(2, ctypes.byref(sig), 0, 0, 0)   # PR_GET_PDEATHSIG
    return {"seed": seed, "pid": os.getpid(), "death_signal": sig.value, "parent_signal": int(signal.SIGKILL),
            "dig_point_error_m": 0.1 * seed, "p_star_offset_m": 1.0, "t_dig_s": 30.0 + seed,
            "confident_max_error_m": None, "confident_outside": 0, "confident_fits": 1, "dig_outcome": "found",
            "phase_final": "dig", "t_dig_entry_s": 40.0}


def test_main_flies_on_the_campaign_pool_in_run_order(monkeypatch, capsys, paper_design):
    """The study's runs go to arva_es.pool's workers (they die with their parent), capped at
    the cores and the runs, and print in run order whichever finishes first."""
    import json
    import sys
    from arva_es.host_sim.studies import locate_campaign as lc
    monkeypatch.setattr(lc, "noisy_design", lambda: paper_design)
    monkeypatch.setattr("arva_es.host_sim.controllers.sil.build_library", lambda design: None)
    monkeypatch.setattr(lc, "one_run", _fake_run)
    monkeypatch.setattr("arva_es.pool.cores", lambda: 2)
    assert lc.main(["--runs", "3", "--duration", "1", "--jobs", "8"]) == 0
    out, err = capsys.readouterr()
    lines = [json.loads(x) for x in out.splitlines()]
    runs, summary = lines[:-1], lines[-1]
    assert [r["seed"] for r in runs] == [0, 1, 2]
    assert len({r["pid"] for r in runs}) <= 2 and "--jobs 8 capped at 2" in err
    if sys.platform.startswith("linux"):
        assert all(r["death_signal"] == r["parent_signal"] for r in runs)
    assert summary["runs"] == 3 and summary["t_dig_median_s"] == 31.0
