"""``arva-es tune``: configuration rewriting, the objective, and a two-trial search end to end."""

from __future__ import annotations

import json
import re

import pytest

from tests.conftest import require_module, require_tool
from tests.host_sim.campaigns.test_campaign import _cli, _spec


def test_with_values_sets_each_key_and_keeps_its_comment():
    from arva_es.design import parse_config
    from arva_es.design.config import PAPER_CONFIG_PATH
    from arva_es.errors import ConfigError
    from arva_es.host_sim.campaigns.tune import with_values
    text = with_values(PAPER_CONFIG_PATH.read_text(), {"kappa": 0.11, "lowpass_cutoff_hz": 0.3})
    cfg = parse_config(text)
    assert (cfg.es.kappa, cfg.arva.lowpass_cutoff_hz) == (0.11, 0.3)
    assert "kappa = 0.11         # paper" in text          # the comment stays
    with pytest.raises(ConfigError, match="no_such_key: no configuration key"):
        with_values(text, {"no_such_key": 1.0})


def _mission(outcome, ttf=None):
    return {"outcome": "success", "mission_outcome": outcome, "mission": {"time_to_find_s": ttf}}


def test_objective_is_the_median_time_to_find_and_ranks_infeasible_behind_feasible():
    from arva_es.host_sim.campaigns.tune import trial_value
    good = {0: _mission("found", 50.0), 1: _mission("found", 70.0), 2: _mission("withheld")}
    v, s = trial_value(good, 600.0, 0.5)
    assert s["feasible"] and v == 70.0 and s["found"] == 2      # nearest rank: the 2nd of 3
    v, s = trial_value({**good, 3: _mission("withheld")}, 600.0, 0.5)
    assert s["feasible"] and v == 70.0                            # 2nd of 4
    v, s = trial_value({**good, 3: _mission("late", 400.0), 4: _mission("off")}, 600.0, 0.0)
    assert v == 600.0                                             # 3rd of 5 is not found: the duration
    bad = {0: _mission("found", 10.0), 1: _mission("withheld")}
    w, s = trial_value(bad, 600.0, 0.99)
    assert not s["feasible"] and w > 600.0 and s["found_rate"] == 0.5
    worse = {0: _mission("withheld"), 1: _mission("withheld")}
    assert trial_value(worse, 600.0, 0.99)[0] > w
    wrong = {0: _mission("found", 10.0), 1: _mission("confidently_wrong")}
    x, s = trial_value(wrong, 600.0, 0.0)
    assert not s["feasible"] and x > 600.0 and s["confidently_wrong"] == 1   # never feasible when wrong


def test_a_trial_feasible_on_few_runs_says_so():
    from arva_es.host_sim.campaigns.tune import trial_line, trial_value
    recs = {i: _mission("found", 50.0 + i) for i in range(10)}
    _, s = trial_value(recs, 600.0, 0.99)
    assert s["feasible"] and s["few_runs"] and s["found"] == 10
    line = trial_line(0, 3, s, {"alpha_max": 5.0, "settle_orbits": 2}, 0.99)
    assert line.startswith("trial 1/3: alpha_max 5, settle_orbits 2 -> found 10/10, Wilson 95 % lower bound "
                           "72.2 % (target 99 %), confidently wrong 0, median time to find 54.0 s; feasible on "
                           "10 runs only")
    assert "confirm with more --runs" in line
    _, s = trial_value(recs, 600.0, 0.5)
    assert s["feasible"] and not s["few_runs"]
    assert trial_line(0, 3, s, {"alpha_max": 5.0}, 0.5).endswith("; feasible")
    _, s = trial_value({0: _mission("confidently_wrong")}, 600.0, 0.0)
    assert trial_line(0, 1, s, {}, 0.0).endswith("; infeasible (1 confidently wrong)")
    _, s = trial_value({0: _mission("withheld"), 1: _mission("found", 40.0), 2: _mission("off")}, 600.0, 0.0)
    assert "median time to find not found (counted as 600 s);" in trial_line(0, 1, s, {}, 0.0)


@pytest.mark.slow
def test_two_trials_write_the_tuned_configuration(tmp_path, capsys):
    require_tool("gcc", "the compiled loop is C")
    require_module("optuna")
    from arva_es.design import load_config
    from arva_es.design.config import PAPER_CONFIG_PATH
    spec = _spec(tmp_path, duration=30.0)
    out = tmp_path / "tune"
    code = _cli("tune", "--config", "paper", "--spec", spec, "--trials", 2, "--runs", 3, "--jobs", 2,
                "--min-success", 0.0, "--out", out, "--json", "--no-figures")
    assert code == 0
    res = json.loads((out / "tune.json").read_text())
    assert len(res["trials"]) == 2
    base = load_config(PAPER_CONFIG_PATH)
    assert res["trials"][0]["values"]["kappa"] == base.es.kappa      # trial 0 is the given tuning
    assert res["trials"][0]["values"]["settle_orbits"] == base.es.settle_orbits
    assert res["trials"][1]["values"] != res["trials"][0]["values"]
    tuned = load_config(out / "tuned.toml")
    assert tuned.es.kappa == res["best"]["values"]["kappa"]
    text = (out / "tuned.toml").read_text()
    header = text[:text.index("\n\n")]
    assert all(line.startswith("# ") for line in header.splitlines())
    flat = " ".join(line[2:] for line in header.splitlines())
    assert flat.startswith("Written by `arva-es tune`") and str(spec) in flat
    assert "each of 2 trial(s) flew 3 runs" in flat and "Wilson 95 % lower bound" in flat
    assert "lowest median time to find" in flat
    assert "Azzollini" not in text                         # the start's own header is gone
    marked = [k for k in res["best"]["values"] if re.search(rf"(?m)^{k}\s*=[^#\n]*#\s*tuned$", text)]
    assert marked == list(res["best"]["values"])           # the start is a full file: every line is there
    err = capsys.readouterr().err
    assert "trial 1/2: " in err and "trial 2/2: " in err
    for t in res["trials"]:
        flown = len((out / f"trial-{t['trial']:03d}" / "records.jsonl").read_text().splitlines())
        assert flown == t["runs"] and (flown == 3) == (not t["stopped"])
    assert not res["best"]["stopped"]
    assert json.loads((out / f"trial-{res['best']['trial']:03d}" / "report.json").read_text())["runs"] == 3


def test_trial_parameters_map_to_the_configuration():
    """The gain is searched as kappa*alpha and the small orbit as a ratio of the large one;
    trial 0, the starting configuration's own parameters, writes it back unchanged."""
    from importlib import resources

    from arva_es.design import parse_config
    from arva_es.host_sim.campaigns.tune import config_values, start_params, trial_config
    params = {"alpha_max": 5.0, "kappa_alpha": 1.5, "omega_rad_s": 0.6, "alpha_filter_lambda_s": 3.0,
              "lowpass_cutoff_hz": 0.2, "alpha_near_ratio": 0.3, "settle_step_m": 0.8, "settle_orbits": 1}
    for name, start in (("tuned.toml", (5.0, 2.0, 0.3, 2)), ("paper.toml", (20.0, 1.4, 1.0, 2))):
        text = (resources.files("arva_es.configs") / name).read_text(encoding="utf-8")
        base = start_params(text)
        assert (base["alpha_max"], base["kappa_alpha"], base["alpha_near_ratio"], base["settle_orbits"]) == start
        assert trial_config(text, base) == text, name
        es = parse_config(trial_config(text, params)).es
        assert (es.alpha_max, es.kappa, es.alpha_near, es.settle_step_m, es.settle_orbits) == (5.0, 0.3, 1.5, 0.8, 1)
        assert (es.omega_rad_s, es.alpha_filter_lambda_s) == (0.6, 3.0)
    odd = config_values({**params, "alpha_max": 3.14159, "kappa_alpha": 1.0, "alpha_near_ratio": 1.0})
    assert (odd["alpha_max"], odd["kappa"], odd["alpha_near"]) == (3.142, 0.3183, 3.142)   # 4 digits, near <= max


def test_suggest_draws_every_parameter_of_the_space_within_its_range():
    require_module("optuna")
    import optuna

    from arva_es.host_sim.campaigns.tune import SPACE, suggest
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=3))
    for _ in range(20):
        p = suggest(study.ask())
        assert set(p) == {name for name, *_ in SPACE}
        for name, lo, hi, _ in SPACE:
            assert lo <= p[name] <= hi, name
        assert isinstance(p["settle_orbits"], int)


def test_rungs_and_hopeless_trials():
    from arva_es.host_sim.campaigns.tune import hopeless, rungs, trial_value
    assert rungs(200) == [50, 100, 200] and rungs(3) == [1, 2, 3] and rungs(1) == [1]
    _, s = trial_value({i: _mission("found", 40.0) for i in range(45)} | {45 + i: _mission("withheld") for i in range(5)},
                       600.0, 0.97)
    assert hopeless(s, 200, 0.97) is None                    # 195 of 200 still reachable
    assert "even if every run left is found" in hopeless(s, 200, 0.98)
    _, s = trial_value({0: _mission("found", 40.0), 1: _mission("confidently_wrong")}, 600.0, 0.0)
    assert hopeless(s, 200, 0.0) == "1 confidently wrong"


@pytest.mark.slow
def test_a_hopeless_trial_stops_after_its_first_rung(tmp_path, capsys):
    """30 s runs never reach the dig point: at a 100 % target the first run already decides."""
    require_tool("gcc", "the compiled loop is C")
    require_module("optuna")
    out = tmp_path / "tune"
    code = _cli("tune", "--spec", _spec(tmp_path, duration=30.0), "--trials", 1, "--runs", 4, "--jobs", 1,
                "--min-success", 1.0, "--out", out, "--json", "--no-figures")
    assert code == 1 and not (out / "tuned.toml").exists()
    trial = json.loads((out / "tune.json").read_text())["trials"][0]
    assert trial["runs"] == 1 and "even if every run left is found" in trial["stopped"]
    assert len((out / "trial-000" / "records.jsonl").read_text().splitlines()) == 1
    assert "stopped after 1 runs" in capsys.readouterr().err
