"""Campaigns: spec validation, identical records on local processes and Dask, resume after a kill, re-fly."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import require_module, require_tool

#: A small campaign: short runs, every fault kind likely, nominal starts.
SPEC = """
[campaign]
runs = 8
seed = 7
duration_s = {duration}

[victim]
distance_m = {{ uniform = [15.0, 30.0] }}
bearing_rad = {{ uniform = [-3.14159265, 3.14159265] }}
depth_m = {{ uniform = [8.0, 15.0] }}

[transmitter]
azimuth_rad = {{ uniform = [-3.14159265, 3.14159265] }}
sin_elevation = {{ uniform = [-1.0, 1.0] }}

[start]
offset_ned_m = [0.0, 0.0, 0.0]
velocity_ned_mps = [{{ uniform = [-0.3, 0.3] }}, 0.0, 0.0]

[wind]
speed_mps = {{ uniform = [0.0, 3.0] }}
direction_rad = {{ uniform = [-3.14159265, 3.14159265] }}
vertical_mps = 0.0

[estimator]
sigma = [0.02, 0.05, 0.005, 0.01]
scale = {{ uniform = [0.0, 1.0] }}

[arva]
emi_scale = {{ uniform = [0.5, 2.0] }}

[[faults]]
kind = "position_glitch"
probability = 0.5
onset_s = {{ uniform = [5.0, 10.0] }}
duration_s = {{ uniform = [0.5, 1.0] }}
magnitude = {{ uniform = [0.5, 1.0] }}

[[faults]]
kind = "arva_outlier"
probability = 0.5
onset_s = {{ uniform = [5.0, 15.0] }}
duration_s = 1.0
magnitude = {{ choice = [0.1, 10.0] }}
"""


def _spec(tmp_path: Path, duration: float = 30.0, name: str = "spec.toml") -> Path:
    p = tmp_path / name
    p.write_text(SPEC.format(duration=duration))
    return p


def _cli(*argv) -> int:
    from arva_es.cli import main
    return main([str(a) for a in argv])


def _records(out: Path) -> list[dict]:
    lines = (out / "records.jsonl").read_text().splitlines()
    return [json.loads(x) for x in lines]


# ------------------------------------------------------------------------------ the spec

@pytest.mark.slow
def test_default_spec_is_valid_and_runs_are_reproducible(paper_design):
    from arva_es.host_sim.campaigns.spec import load_spec, sample_run
    spec = load_spec()
    assert spec.runs == 1000 and spec.duration_s == 600.0 and len(spec.faults) == 7
    a, b, c = (sample_run(spec, paper_design, i).to_json() for i in (3, 3, 4))
    assert a == b and a != c
    dist = [sample_run(spec, paper_design, i).victim_plane_m for i in range(50)]
    start = paper_design.geometry.start_plane
    for x, y, depth in dist:
        assert 15.0 - 1e-9 <= ((x - start[0]) ** 2 + (y - start[1]) ** 2) ** 0.5 <= 45.0 + 1e-9
        assert 6.0 <= depth <= 16.0


def test_a_thousand_run_default_campaign_draws_a_hundred_freezes(default_design):
    """The default spec's estimator freezes (0.1-1 s): enough of them in a 1000-run campaign to
    see a rare bad one (at least 100), each within the range the blind ticks are flown for."""
    from arva_es.host_sim.campaigns.spec import load_spec, sample_run
    spec = load_spec()
    freezes = [f for i in range(spec.runs) for f in sample_run(spec, default_design, i).faults.faults
               if f.kind == "frozen_measurements"]
    assert len(freezes) >= 100
    assert all(0.1 <= f.duration_s <= 1.0 for f in freezes)


def test_wide_spec_is_wider_than_the_default_along_every_axis():
    """configs/campaign-wide.toml parses, and every range holds the default's (at least one
    end strictly beyond it where the comments say so); every fault kind is drawn with p >= 0.2,
    each at least as long and as large as the default's entry of that kind."""
    from arva_es.configs import __file__ as configs_init
    from arva_es.host_sim.campaigns.spec import load_spec
    from arva_es.host_sim.plant.faults import KINDS
    default, wide = load_spec(), load_spec(Path(configs_init).parent / "campaign-wide.toml")
    assert (wide.duration_s, wide.find_deadline_s, wide.localisation) == (600.0, 300.0, True)

    def holds(w, d, strictly: bool = True):
        (wl, wh), (dl, dh) = w.bounds, d.bounds
        assert wl <= dl and wh >= dh, (w, d)
        assert not strictly or (wl < dl or wh > dh), (w, d)
    for name in ("victim_distance_m", "victim_depth_m", "wind_speed_mps", "wind_vertical_mps", "estimator_scale",
                 "emi_scale"):
        holds(getattr(wide, name), getattr(default, name))
    for name in ("victim_bearing_rad", "transmitter_azimuth_rad", "transmitter_sin_elevation", "wind_direction_rad"):
        holds(getattr(wide, name), getattr(default, name), strictly=False)     # already every direction
    for w, d in zip(wide.start_offset_ned_m + wide.start_velocity_ned_mps,
                    default.start_offset_ned_m + default.start_velocity_ned_mps):
        holds(w, d)
    assert wide.victim_distance_m.bounds == (10.0, 60.0) and wide.victim_depth_m.bounds == (4.0, 16.0)
    assert wide.wind_speed_mps.bounds[1] == 10.0 and wide.estimator_scale.bounds[1] == 3.0
    # EMI up to the level the receiver is qualified for (a multiple of the flown level)
    from arva_es.design import load_config
    cfg = load_config("paper")
    assert wide.emi_scale.bounds[1] * cfg.sim.arva_noise_max == pytest.approx(cfg.arva.qualified_noise_max, rel=1e-3)
    assert sorted(f.kind for f in wide.faults) == sorted(KINDS)
    assert all(f.probability >= 0.2 for f in wide.faults)
    by_kind = {f.kind: f for f in default.faults}
    for f in wide.faults:
        d = by_kind.get(f.kind)
        if d is None:
            continue
        assert f.probability > d.probability, f.kind
        assert f.duration_s.bounds[1] >= d.duration_s.bounds[1] and f.magnitude.bounds[1] >= d.magnitude.bounds[1]
        assert (f.duration_s.bounds[1] > d.duration_s.bounds[1] or f.magnitude.bounds[1] > d.magnitude.bounds[1]
                or f.magnitude.bounds[0] < d.magnitude.bounds[0]), f"{f.kind}: neither longer nor larger"


@pytest.mark.parametrize("edit, message", [
    (("runs = 8", "runs = 0"), r"campaign\.runs: value 0 is out of range; allowed \[1, 1000000\]"),
    (("depth_m = {", "depht_m = {"), r"victim\.depth_m: missing \(is 'victim\.depht_m' a misspelling"),
    (("vertical_mps = 0.0", "vertical_mps = 0.0\ngust = 1"), r"wind\.gust: unknown key"),
    (("uniform = [8.0, 15.0]", "uniform = [15.0, 8.0]"), r"victim\.depth_m\.uniform: lower bound"),
    (('kind = "arva_outlier"', 'kind = "arva_explodes"'), r"faults\[1\]\.kind: 'arva_explodes' is not a fault kind"),
    (('kind = "arva_outlier"', 'kind = "track_swap"'), r"faults\[1\]\.kind: 'track_swap' is not a fault kind"),
    (("onset_s = { uniform = [5.0, 10.0] }", "onset_s = { uniform = [5.0, 25.0] }"), r"faults\[0\]: onset_s \+ duration_s"),
    (("sin_elevation = { uniform = [-1.0, 1.0] }", "sin_elevation = { uniform = [-2.0, 1.0] }"),
     r"transmitter\.sin_elevation: values from -2 to 1 are out of range"),
    (("[arva]", "[arva\n"), r"not valid TOML"),
    (("seed = 7", "seed = 7\nlocalisation = 1"), r"campaign\.localisation: expected true or false, got 1"),
])
def test_bad_spec_is_a_named_error_and_exit_2(tmp_path, capsys, edit, message):
    import re

    from arva_es.host_sim.campaigns.spec import CampaignSpecError, parse_spec
    text = SPEC.format(duration=30.0).replace(*edit)
    with pytest.raises(CampaignSpecError, match=message):
        parse_spec(text)
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    assert _cli("campaign", "--spec", bad, "--out", tmp_path / "c", "--json") == 2
    assert re.search(message, capsys.readouterr().err)
    assert not (tmp_path / "c").exists(), "nothing is written for a refused spec"


def test_wilson_interval():
    from arva_es.host_sim.campaigns.report import Z95, wilson_interval
    for k, n in ((0, 10), (8, 10), (990, 1000), (1000, 1000)):
        lo, hi = wilson_interval(k, n)
        p = k / n
        assert lo <= p <= hi
        for bound in (lo, hi):   # the Wilson bounds solve |p_hat - p| = z sqrt(p (1 - p) / n)
            assert abs(abs(p - bound) - Z95 * (bound * (1 - bound) / n) ** 0.5) < 1e-12
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == pytest.approx(1.0)


# ------------------------------------------------------------------------- the campaigns

@pytest.fixture(scope="module")
def local_campaign(tmp_path_factory):
    require_tool("gcc", "the compiled loop is C")
    out = tmp_path_factory.mktemp("local") / "c"
    spec = _spec(out.parent)
    assert _cli("campaign", "--spec", spec, "--jobs", 2, "--out", out, "--json") == 0
    return out, spec


@pytest.mark.slow
def test_local_campaign_writes_records_and_report(local_campaign):
    out, _ = local_campaign
    recs = _records(out)
    assert sorted(r["run"] for r in recs) == list(range(8))
    rep = json.loads((out / "report.json").read_text())
    assert rep["runs"] == 8 and sum(rep["outcomes"].values()) == 8
    assert rep["successes"] == rep["outcomes"]["success"]
    lo, hi = rep["success_wilson95"]
    assert lo <= rep["success_rate"] <= hi
    kinds = {f["kind"] for r in recs for f in r["scenario"]["faults"]}
    assert kinds == {"position_glitch", "arva_outlier"}
    for png in ("histograms.png", "victim_map.png", "dig_errors.png", "worst_run.png", "worst_mission_run.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "success" in (out / "report.txt").read_text()
    # the localisation flew in every run (the spec's default): dig-point figures and mission outcome
    from arva_es.host_sim.campaigns.run import MISSION_OUTCOMES
    assert {r["mission_outcome"] for r in recs} <= set(MISSION_OUTCOMES) - {"not_flown"}
    for r in recs:
        m = r["mission"]
        assert m["dig_estimates"] > 0 and m["dig_point_error_m"] >= 0.0
        # a mission that digs before its loiter centre reached the 1x1 m box is judged, as an
        # ES, on its flight without the localisation (fly_and_judge); it did enter DIG
        assert r["es_flight"] in ("mission", "es_only")
        if r["es_flight"] == "es_only":
            assert m["t_dig_entry_s"] is not None
        assert m["confidently_wrong"] == (r["mission_outcome"] == "confidently_wrong")
    assert rep["runs_with_localisation"] == 8 and sum(rep["mission_outcomes"].values()) == 8
    assert rep["dig_point_fraction"] == 1.0
    assert rep["mission_distributions"]["dig_point_error_m"]["n"] == 8
    assert rep["mission_distributions"]["dig_point_error_m"]["max"] == max(r["mission"]["dig_point_error_m"]
                                                                            for r in recs)
    text = (out / "report.txt").read_text()
    assert "mission details (localisation in the loop, 8 runs)" in text
    found = sum(r["mission_outcome"] == "found" for r in recs)
    assert rep["found_count"] == found and f"found {found}/8 = " in text.splitlines()[1]
    for r in recs:
        m = r["mission"]
        assert m["found"] == (r["mission_outcome"] == "found")
        assert (m["time_to_find_s"] is not None and m["time_to_find_s"] <= 300.0) if m["found"] else True
        # a glitch is taken into the mission frame and out again: what stays of it is two
        # ticks' estimator noise (sigma 2 cm at most in this spec)
        assert m["frame_offset_m"] <= 0.1
        if m["held_dig_error_m"] is not None:
            assert abs(m["held_dig_error_m"] - m["held_dig_error_estimator_frame_m"]) <= m["frame_offset_m"] + 1e-9
    assert rep["calibration"]["confident_estimates"] == sum(r["mission"]["confident_fits"] for r in recs)
    from arva_es.host_sim.judging.metrics import CAMPAIGN_METRICS, reported_metrics
    assert all({c.key for c in CAMPAIGN_METRICS} <= set(r["metrics"]) for r in recs)
    assert set(rep["distributions"]) == {c.key for c in reported_metrics()}


@pytest.mark.slow
def test_localisation_off_flies_the_es_alone(tmp_path):
    """campaign.localisation = false: the run is flown without a dig point and says so."""
    require_tool("gcc", "the compiled loop is C")
    from arva_es.design.config import PAPER_CONFIG_PATH
    from arva_es.host_sim.campaigns.report import summarize, summary_text
    from arva_es.host_sim.campaigns.run import run_record
    spec = SPEC.format(duration=30.0).replace("seed = 7", "seed = 7\nlocalisation = false")
    rec = run_record(3, PAPER_CONFIG_PATH.read_text(), spec)
    assert rec["mission_outcome"] == "not_flown" and rec["mission"] == {}
    on = run_record(3, PAPER_CONFIG_PATH.read_text(), SPEC.format(duration=30.0))
    assert on["mission"]["dig_estimates"] > 0 and on["digest"] != rec["digest"]
    rep = {**summarize({3: rec}, tmp_path), "out": str(tmp_path), "wall_s": 1.0, "jobs": 1,
           "scheduler": "local processes", "config_hash": "x"}
    assert rep["runs_with_localisation"] == 0 and "localisation off" in summary_text(rep)


@pytest.mark.slow
def test_dig_before_the_box_is_judged_on_an_es_only_flight():
    """Run 30 of the default campaign with the tuned configuration at the 20 s alpha filter and
    the 1.96 m orbit it was measured with (at 20 s tuned.toml's 2.77 m orbit reaches the box
    first) enters DIG (51 s) before its ES part reaches the
    1x1 m box: its ES class is that of the same run flown without the localisation, and the
    record says so; its mission verdict is still the mission flight's."""
    require_tool("gcc", "the compiled loop is C")
    from arva_es.configs import __file__ as configs_init
    from arva_es.host_sim.campaigns.run import design_of, fly, fly_and_judge, judge, judge_mission
    from arva_es.host_sim.campaigns.spec import load_spec, sample_run
    text = (Path(configs_init).parent / "tuned.toml").read_text()
    from arva_es.design.config_text import with_values
    text = with_values(text, {"alpha_filter_lambda_s": 20.0, "alpha_max": 2.5, "kappa": 0.4,
                              "alpha_near": 0.625})
    design = design_of(text)
    spec = load_spec()
    scenario = sample_run(spec, design, 30)
    verdict, mission_flight, es_flight = fly_and_judge(design, spec, scenario)
    assert verdict["es_flight"] == "es_only" and es_flight is not None
    assert "locate" not in es_flight.extra and not es_flight.inputs["dig_valid"].any()
    on_mission = judge(mission_flight, es_flight.design)
    assert on_mission["metrics"]["t_box1_s"] is None and not on_mission.pop("lost")
    assert verdict["mission"]["t_dig_entry_s"] is not None
    alone, d = fly(design, spec, scenario, localisation=False)
    es = judge(alone, d)
    es.pop("lost")
    assert {k: verdict[k] for k in es} == es and es["outcome"] == "success"
    assert {k: verdict[k] for k in ("mission_outcome", "mission_reason", "mission")} == \
        judge_mission(mission_flight, d, on_mission["outcome"], False)


def _straightforward_record(run: int, design, spec) -> dict:
    """A run's record the plain way: the mission flown, judged, and if it needs one its
    ES-only flight flown alone from tick 0: the reference the campaign's shortcuts must equal."""
    from arva_es.host_sim.campaigns.run import fly, judge, judge_mission, record_digest
    from arva_es.host_sim.campaigns.spec import sample_run
    scenario = sample_run(spec, design, run)
    mission, d = fly(design, spec, scenario)
    es = judge(mission, d)
    lost = es.pop("lost")
    verdict = judge_mission(mission, d, es["outcome"], lost, spec.find_deadline_s)
    es_only, flight = None, "mission"
    if not lost and es["metrics"]["t_box1_s"] is None and verdict["mission"].get("t_dig_entry_s") is not None:
        es_only, _ = fly(design, spec, scenario, localisation=False)
        es = judge(es_only, d)
        es.pop("lost")
        flight = "es_only"
    return {"run": run, "scenario": scenario.to_json(), **es, "es_flight": flight, **verdict,
            "digest": record_digest(mission, es_only)}


@pytest.mark.slow
def test_records_equal_the_straightforward_path(paper_design):
    """The campaign's records (one geometry per run, the ES-only flight flown alongside the
    mission in its C call, cached whole-run figures) are those of the plain per-run path, on
    runs of the default spec that need an ES-only flight and runs that do not, with faults."""
    require_tool("gcc", "the compiled loop is C")
    import dataclasses

    from arva_es.design.config import PAPER_CONFIG_PATH
    from arva_es.host_sim.campaigns.run import run_record
    from arva_es.host_sim.campaigns.spec import DEFAULT_SPEC_PATH, parse_spec
    # 150 s runs, every fault likely and inside them
    spec_text = (DEFAULT_SPEC_PATH.read_text().replace("duration_s = 600.0", "duration_s = 150.0")
                 .replace("onset_s = { uniform = [20.0, 400.0] }", "onset_s = { uniform = [20.0, 120.0] }")
                 .replace("probability = 0.1\n", "probability = 0.4\n"))
    spec = parse_spec(spec_text)
    assert spec.duration_s == 150.0
    records = [run_record(i, PAPER_CONFIG_PATH.read_text(), spec_text) for i in range(8)]
    assert records == [_straightforward_record(i, paper_design, spec) for i in range(8)]
    flights = {r["es_flight"] for r in records}
    assert flights == {"es_only", "mission"}, flights
    assert any(r["scenario"]["faults"] for r in records)
    # the localisation off: no ES-only flight alongside, the same records as the plain path too
    off = dataclasses.replace(spec, localisation=False)
    text_off = spec_text.replace("localisation = true", "localisation = false")
    assert run_record(1, PAPER_CONFIG_PATH.read_text(), text_off) == _straightforward_record(1, paper_design, off)


@pytest.mark.slow
def test_dask_local_cluster_gives_identical_records(local_campaign, tmp_path):
    require_module("distributed")
    out, spec = local_campaign
    dask_out = tmp_path / "dask"
    assert _cli("campaign", "--spec", spec, "--jobs", 2, "--scheduler", "local", "--out", dask_out,
                "--json", "--no-figures") == 0
    key = lambda r: r["run"]  # noqa: E731
    assert sorted(_records(dask_out), key=key) == sorted(_records(out), key=key)


@pytest.mark.slow
def test_refly_one_run_gives_the_same_bits(local_campaign, tmp_path, capsys):
    out, _ = local_campaign
    assert _cli("sim", "--campaign", out, "--run", 5, "--out", tmp_path / "r", "--no-figures") == 0
    assert "same bits as the campaign record: yes" in capsys.readouterr().out
    assert json.loads((tmp_path / "r" / "metrics.json").read_text())["same_bits_as_record"] is True
    assert _cli("sim", "--campaign", out, "--run", 99, "--out", tmp_path / "r") == 2


@pytest.mark.slow
def test_existing_campaign_needs_resume(local_campaign, capsys):
    out, spec = local_campaign
    assert _cli("campaign", "--spec", spec, "--out", out, "--json") == 2
    assert "--resume" in capsys.readouterr().err


@pytest.mark.slow
def test_resume_after_kill_loses_and_duplicates_nothing(local_campaign, tmp_path):
    """SIGKILL the campaign (and its workers) mid-way, cut its last line, resume: the same 8 records."""
    out_ref, _ = local_campaign
    spec = _spec(tmp_path, duration=240.0, name="slow.toml")
    out = tmp_path / "killed"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "arva_es.cli", "campaign", "--spec", str(spec), "--jobs", "1",
                             "--out", str(out), "--json", "--no-figures"], env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    rec = out / "records.jsonl"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None:
        if rec.exists() and rec.read_text().count("\n") >= 2:
            break
        time.sleep(0.02)
    assert proc.poll() is None, f"campaign ended before it could be killed: {proc.stderr.read()!r}"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done = rec.read_text().count("\n")
    assert 2 <= done < 8
    with open(rec, "a") as f:
        f.write('{"run": 7, "scenario": {"run": 7, "sim_se')     # a record cut by the kill
    assert _cli("campaign", "--out", out, "--resume", "--jobs", 2, "--json", "--no-figures") == 0
    recs = _records(out)
    assert sorted(r["run"] for r in recs) == list(range(8)), "each run exactly once"
    # same draws as the uninterrupted campaign (another duration: compare the scenarios)
    ref = {r["run"]: r["scenario"] for r in _records(out_ref)}
    assert {r["run"]: r["scenario"] for r in recs} == ref
    # the resumed runs equal a fresh flight of the same runs (of the configuration the campaign
    # was started with: the default, the recommended one)
    from arva_es.design.config import DEFAULT_CONFIG_PATH
    from arva_es.host_sim.campaigns.run import run_record
    fresh = run_record(recs[-1]["run"], DEFAULT_CONFIG_PATH.read_text(), spec.read_text())
    assert fresh == recs[-1]


def test_mission_report_from_records(tmp_path):
    """The mission part of the report: counts and fractions over the runs that flew the
    localisation, the headline (found with its Wilson interval, time to find over all runs with
    a run not found counted beyond the deadline, dig error in both frames, calibration), the
    worst confidently wrong run (largest held error) with its reproduce command; the ES success
    rate is untouched by the mission."""
    from arva_es.host_sim.campaigns.report import summarize, summary_text, wilson_interval

    def rec(run, outcome, mission_outcome, err, held=None, depth=0.1, phase="seek", estimates=3, ttf=None,
            end=None, raw=None, conf=(0, 0)):
        mission = {"dig_point_error_m": err, "t_dig_s": 50.0 + run if err is not None and err <= 0.5 else None,
                   "depth_error_m": depth, "t_dig_entry_s": 40.0 if phase == "dig" else None,
                   "dig_hover_error_m": 0.1 if phase == "dig" else None, "dig_estimates": estimates,
                   "phase_final": phase, "confidently_wrong": mission_outcome == "confidently_wrong",
                   "max_held_error_m": held, "max_held_error_estimator_frame_m": held if raw is None else raw,
                   "found": mission_outcome == "found", "time_to_find_s": ttf,
                   "held_dig_error_m": end, "held_dig_error_estimator_frame_m": end if raw is None else raw,
                   "frame_offset_m": 0.0 if raw is None else 3.0, "confident_fits": conf[0],
                   "confident_outside": conf[1]}
        return {"run": run, "outcome": outcome, "reason": "r", "metrics": {"final_centre_error_m": 0.1},
                "es_flight": "mission", "mission_outcome": mission_outcome, "mission_reason": f"m{run}",
                "mission": mission}
    records = {0: rec(0, "success", "found", 0.1, held=0.2, phase="dig", ttf=60.0, end=0.1, conf=(40, 2)),
               1: rec(1, "success", "confidently_wrong", 0.3, held=2.0, depth=-1.5, conf=(10, 8)),
               2: rec(2, "success", "confidently_wrong", 0.2, held=4.0, phase="dig", end=4.0, raw=1.0),
               3: rec(3, "never_converges", "withheld", None, estimates=0, depth=None),
               4: {"run": 4, "outcome": "design_refused", "reason": "d", "metrics": {}, "es_flight": None,
                   "mission_outcome": "not_flown", "mission_reason": "design refused", "mission": {}},
               5: rec(5, "success", "found", 0.05, held=0.1, phase="dig", ttf=20.0, end=0.05),
               6: rec(6, "success", "late", 0.3, held=0.3, phase="dig", ttf=400.0, end=0.3)}
    rep = summarize(records, tmp_path, deadline_s=300.0)
    assert rep["successes"] == 5 and rep["runs"] == 7
    assert rep["runs_with_localisation"] == 6 and rep["confidently_wrong_count"] == 2
    assert rep["mission_outcomes"] == {"found": 2, "late": 1, "off": 0, "withheld": 1, "lost": 0,
                                       "confidently_wrong": 2, "not_flown": 1}
    assert (rep["dig_point_fraction"], rep["ends_in_dig_fraction"]) == (5 / 6, 4 / 6)
    assert (rep["found_count"], rep["found_fraction"]) == (2, 2 / 6)
    assert rep["found_wilson95"] == list(wilson_interval(2, 6))
    # 6 runs, 2 found (20 s, 60 s): the 3rd shortest (median) and the 6th (p90) are runs not found
    ttf = rep["time_to_find_s"]
    assert (ttf["runs"], ttf["found"], ttf["median"], ttf["p90"]) == (6, 2, None, None)
    assert ttf["median_beyond_deadline"] and ttf["p90_beyond_deadline"]
    assert rep["dig_error_m"]["n"] == 4 and rep["dig_error_m"]["max"] == 4.0
    assert rep["dig_error_estimator_frame_m"]["max"] == 1.0 and rep["frame_errors"] == 1
    assert rep["calibration"] == {"confident_estimates": 50, "outside_radius": 10, "outside_fraction": 0.2}
    cw = rep["mission_classes"]["confidently_wrong"]
    assert (cw["count"], cw["worst_run"], cw["worst_reason"]) == (2, 2, "m2")
    assert cw["reproduce"] == f"arva-es sim --campaign {tmp_path} --run 2"
    depth = rep["mission_distributions"]["depth_error_m"]
    assert (depth["n"], depth["max"]) == (5, 1.5)
    text = summary_text({**rep, "out": str(tmp_path), "wall_s": 1.0, "jobs": 1, "scheduler": "local processes",
                         "config_hash": "x"})
    assert "found 2/6 = 33.3 %" in text and "median > 300 s, p90 > 300 s" in text
    assert rep["confidently_wrong_estimator_frame"] == 1      # run 2's 4 m is 1 m in the published frame
    assert "confidently wrong (held a dig point > 1 m off): 2 (in the estimator's frame: 1); withheld: 1; " \
           "vehicle lost: 0" in text
    assert "10 of 50 confident estimates (20.0 %) outside" in text and "--run 2" in text
    assert text.index("found 2/6") < text.index("ES (secondary")
    # with more found runs the quantiles are the nearest-rank found times
    more = {i: rec(i, "success", "found", 0.1, phase="dig", ttf=10.0 * (i + 1), end=0.1) for i in range(9)}
    more[9] = rec(9, "success", "withheld", None)
    ttf = summarize(more, tmp_path)["time_to_find_s"]
    assert (ttf["median"], ttf["p90"], ttf["p90_beyond_deadline"]) == (50.0, 90.0, False)


def test_a_campaign_metric_is_declared_once(monkeypatch, tmp_path):
    """A reported figure named in CAMPAIGN_METRICS gets a distribution, a row of the summary and
    a histogram with nothing else to edit (judge records every CAMPAIGN_METRICS key: checked on
    the flown campaign, test_local_campaign_writes_records_and_report)."""
    import matplotlib.pyplot as plt
    from arva_es.host_sim.campaigns import report
    from arva_es.host_sim.judging import metrics
    extra = metrics.CampaignMetric("max_speed_mps", "max speed", "m/s", reported=True)
    table = tuple(c for c in metrics.CAMPAIGN_METRICS if c.key != extra.key) + (extra,)
    monkeypatch.setattr(metrics, "CAMPAIGN_METRICS", table)
    records = {i: {"run": i, "outcome": "success", "reason": "r", "es_flight": "mission",
                   "metrics": {"t_box5_s": 50.0 + i, "t_box1_s": 80.0 + i, "final_centre_error_m": 0.1,
                               "max_speed_mps": 3.0 + i},
                   "mission_outcome": "not_flown", "mission_reason": "off", "mission": {}}
               for i in range(3)}
    rep = report.summarize(records, tmp_path)
    assert rep["distributions"]["max_speed_mps"] == {"n": 3, "median": 4.0, "p90": 4.8, "max": 5.0}
    text = report.summary_text({**rep, "out": str(tmp_path), "wall_s": 1.0, "jobs": 1,
                                "scheduler": "local processes", "config_hash": "x"})
    assert any(line.startswith("max speed") and "5.00 m/s" in line for line in text.splitlines())
    fig = report.histograms_figure(records)
    try:
        assert [ax.get_xlabel() for ax in fig.axes] == ["t_box5 (s)", "t_box1 (s)", "final error (m)",
                                                       "max speed (m/s)"]
    finally:
        plt.close(fig)


#: Default-campaign runs whose samples lure a fit into a confident wrong dig point unless the
#: radius covers rival minima and an inconsistent fit is withheld (firmware/LOCATE.md,
#: "Publish"): tuned run 112 (no fault; its fit alternates between minima 3.6 m apart, the
#: wrong one 3.68 m off) and paper run 275 (an EKF position step and a wild sample: a fit
#: 3.89 m off, reduced chi-square 46).
LURING_RUNS = (("tuned.toml", 112), ("paper.toml", 275))


@pytest.mark.slow
@pytest.mark.parametrize("config,run", LURING_RUNS)
def test_luring_runs_hold_no_wrong_dig_point(config, run):
    """Flown again in the compiled loop: no fit confident enough for DIG lies farther than
    the confident-miss limit from the projection, and the mission is not confidently wrong."""
    require_tool("gcc", "the compiled loop is C")
    from arva_es.configs import __file__ as configs_init
    from arva_es.host_sim.campaigns.run import design_of, fly, judge_mission
    from arva_es.host_sim.campaigns.spec import load_spec, sample_run
    from arva_es.host_sim.studies.locate_campaign import WRONG_M
    design = design_of((Path(configs_init).parent / config).read_text())
    spec = load_spec()
    result, d = fly(design, spec, sample_run(spec, design, run))
    est = result.extra["locate"].estimates
    err = np.linalg.norm(est["dig_plane_m"].astype(float) - d.geometry.victim_projection_plane, axis=1)
    confident = est["radius_m"] <= design.config.mission.dig_radius_m
    assert len(est) and not np.any(err[confident] > WRONG_M), (err[confident], est["radius_m"][confident])
    verdict = judge_mission(result, d, "success", False)
    assert verdict["mission_outcome"] != "confidently_wrong", verdict
