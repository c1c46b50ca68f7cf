"""``arva-es tune``: configuration rewriting, the search space, the overlay it writes, the objective,
and a two-trial search end to end."""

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
    from arva_es.design.config_text import key_path
    from arva_es.design import parse_config
    from arva_es.design.config_text import with_values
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
    # an overlay of the start that stands for exactly the best trial's configuration
    assert tuned == parse_config(with_values(PAPER_CONFIG_PATH.read_text(), res["best"]["values"]))
    text = (out / "tuned.toml").read_text()
    header = text[:text.index("\n\n")]
    assert all(line.startswith("# ") for line in header.splitlines())
    flat = " ".join(line[2:] for line in header.splitlines())
    assert flat.startswith("Written by `arva-es tune`") and str(spec) in flat
    assert "each of 2 trial(s) flew 3 runs" in flat and "Wilson 95 % lower bound" in flat
    assert "lowest median time to find" in flat
    assert "An overlay of the start" in flat
    assert "Azzollini" not in text                         # nothing of the start is copied
    assert re.search(r'(?m)^extends = "paper"$', text)
    settings = re.findall(r"(?m)^(\w+) = [^#\n]*# tuned; start: (\S+)$", text)
    changed = {k for k, v in res["best"]["values"].items()
               if v != getattr(getattr(base, key_path(k).split(".")[0]), k)}
    assert {k for k, _ in settings} == changed             # only what the search changed, each marked
    assert len(re.findall(r"(?m)^\w+ = ", text)) == len(settings) + 1
    err = capsys.readouterr().err
    assert "trial 1/2: " in err and "trial 2/2: " in err
    for t in res["trials"]:
        flown = len((out / f"trial-{t['trial']:03d}" / "records.jsonl").read_text().splitlines())
        assert flown == t["runs"] and (flown == 3) == (not t["stopped"])
    assert not res["best"]["stopped"]
    assert json.loads((out / f"trial-{res['best']['trial']:03d}" / "report.json").read_text())["runs"] == 3


def test_trial_parameters_map_to_the_configuration():
    """The gain is searched as kappa*alpha and the small orbit as a ratio of the large one, the
    first-signal rule and the aperture pattern with a switch each, the localisation's work rate
    among the divisors of the tick's; trial 0, the starting
    configuration's own parameters, writes it back unchanged."""
    from importlib import resources

    from arva_es.design import parse_config
    from arva_es.host_sim.campaigns.tune import config_values, start_params, trial_config
    params = {"alpha_max": 5.0, "kappa_alpha": 1.5, "omega_rad_s": 0.6, "alpha_filter_lambda_s": 3.0,
              "lowpass_cutoff_hz": 0.2, "alpha_near_ratio": 0.3, "settle_step_m": 0.8, "settle_orbits": 1,
              "detect_above_floor": True, "detect_margin": 2.0, "detect_samples": 2, "strip_resume_s": 90.0,
              "aperture_on": True, "aperture_time_s": 80.0, "aperture_entry_radius_m": 4.0,
              "dig_release_radius_m": 1.5, "work_hz": 250}
    for name, start in (("tuned.toml", (5.0, 2.0, 0.3, 2, True, False)),
                        ("paper.toml", (20.0, 1.4, 1.0, 2, False, False)),
                        ("default.toml", (5.0, 2.0, 0.3, 2, True, True))):
        text = (resources.files("arva_es.configs") / name).read_text(encoding="utf-8")
        base = start_params(text)
        assert (base["alpha_max"], base["kappa_alpha"], base["alpha_near_ratio"], base["settle_orbits"],
                base["detect_above_floor"], base["aperture_on"]) == start
        assert trial_config(text, base) == text, name
        cfg = parse_config(trial_config(text, params))
        es, mis = cfg.es, cfg.mission
        assert (es.alpha_max, es.kappa, es.alpha_near, es.settle_step_m, es.settle_orbits) == (5.0, 0.3, 1.5, 0.8, 1)
        assert (es.omega_rad_s, es.alpha_filter_lambda_s) == (0.6, 3.0)
        assert (mis.detect_margin, mis.detect_samples, mis.strip_resume_s) == (2.0, 2, 90.0)
        assert (mis.aperture_time_s, mis.aperture_entry_radius_m) == (80.0, 4.0)
        assert (mis.dig_release_radius_m, cfg.locate.work_hz) == (1.5, 250)
        off = parse_config(trial_config(text, {**params, "detect_above_floor": False, "aperture_on": False}))
        assert (off.mission.detect_margin, off.mission.aperture_time_s) == (0.0, 0.0)   # the paper's rule, no pattern
        start_cfg = parse_config(text)
        assert off.mission.aperture_entry_radius_m == start_cfg.mission.aperture_entry_radius_m   # moot: kept
    odd = config_values({**params, "alpha_max": 3.14159, "kappa_alpha": 1.0, "alpha_near_ratio": 1.0})
    assert (odd["alpha_max"], odd["kappa"], odd["alpha_near"]) == (3.142, 0.3183, 3.142)   # 4 digits, near <= max


def test_from_the_paper_the_space_reaches_the_recommended_configuration():
    """Every value default.toml changes from paper.toml (the ES tuning, the first-signal rule,
    the strip resume, the aperture pattern) is a searched parameter: trial 0 of a tuning from
    default.toml, written over paper.toml, is default.toml, and it lies inside the space."""
    from arva_es.design import load_config, parse_config
    from arva_es.design.config import PAPER_CONFIG_PATH, read_config_text
    from arva_es.host_sim.campaigns.tune import SPACE, start_params, trial_config
    params = start_params(read_config_text("default")[0])
    assert parse_config(trial_config(PAPER_CONFIG_PATH.read_text(), params)) == load_config("default")
    for name, lo, hi, _ in SPACE:
        assert lo <= params[name] <= hi, name


def test_the_tuned_file_is_an_overlay_of_its_start(tmp_path):
    """A packaged start is named by its name, a file by its path from the tuning folder; the
    overlay stands for the start with the tuned values and sets nothing else."""
    from arva_es.design import load_config, parse_config
    from arva_es.design.config import PAPER_CONFIG_PATH, read_config_text
    from arva_es.host_sim.campaigns.tune import extends_of, tuned_text
    out = tmp_path / "runs" / "tune"
    out.mkdir(parents=True)
    assert extends_of("paper", out) == extends_of(str(PAPER_CONFIG_PATH), out) == "paper"
    assert extends_of(None, out) == "default"
    mine = tmp_path / "mine.toml"
    mine.write_text('extends = "tuned"\n\n[es]\nkappa = 0.5\n')
    assert extends_of(str(mine), out) == "../../mine.toml"
    values = {"kappa": 0.45, "alpha_max": 5.0, "aperture_time_s": 90.0}     # alpha_max is tuned's already
    text = tuned_text(read_config_text(str(mine))[0], extends_of(str(mine), out), values, "# head\n\n")
    assert text.startswith('# head\n\nextends = "../../mine.toml"\n')
    assert "alpha_max" not in text and "kappa = 0.45 # tuned; start: 0.5" in text
    assert "aperture_time_s = 90.0 # tuned; start: 0" in text
    (out / "tuned.toml").write_text(text)
    got = load_config(out / "tuned.toml")
    from arva_es.design.config_text import with_values
    assert got == parse_config(with_values(mine.read_text(), values, source=str(mine)))
    assert (got.es.kappa, got.es.alpha_near, got.mission.aperture_time_s) == (0.45, 1.5, 90.0)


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
        assert isinstance(p["aperture_on"], bool) and isinstance(p["detect_above_floor"], bool)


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
    """30 s runs never reach the dig point: at a 100 % target the first run already decides.
    With --max-minutes spent by the first trial, the second never starts."""
    require_tool("gcc", "the compiled loop is C")
    require_module("optuna")
    out = tmp_path / "tune"
    code = _cli("tune", "--spec", _spec(tmp_path, duration=30.0), "--trials", 2, "--runs", 4, "--jobs", 1,
                "--min-success", 1.0, "--max-minutes", 1e-4, "--out", out, "--json", "--no-figures")
    assert code == 1 and not (out / "tuned.toml").exists()
    (trial,) = json.loads((out / "tune.json").read_text())["trials"]
    assert trial["runs"] == 1 and "even if every run left is found" in trial["stopped"]
    assert len((out / "trial-000" / "records.jsonl").read_text().splitlines()) == 1
    assert not (out / "trial-001").exists()
    err = capsys.readouterr().err
    assert "stopped after 1 runs" in err and "--max-minutes 0.0001 reached after 1 of 2 trials" in err
