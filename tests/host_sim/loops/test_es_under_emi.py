"""Flown: the noise-aware ES heading gain closes in from far away under strong EMI, where the
constant-gain law (the same tuning without the gain limit) random-walks away (CONTROLLER.md, "ES under
EMI").  Campaign runs of the far, noisy class (38-45 m, 2-3x EMI), 150 s each."""

import dataclasses
import re
from importlib import resources

import pytest

from arva_es.design.config_text import with_values
from tests.conftest import require_module, require_tool
from arva_es.host_sim.campaigns.run import design_of, fly, judge
from arva_es.host_sim.campaigns.spec import parse_spec, sample_run

#: Four 150 s flights of two designs: the full suite flies them; the fast tier checks the same
#: law on the check's prediction (tests/design/test_es_noise.py, the random walk without the
#: limit and the close-in with it).
pytestmark = pytest.mark.slow

#: Runs of the far spec that diverged with kappa 0.4 unlimited (campaign, 600 s).
RUNS = (13, 41)
DURATION_S = 150.0


def _text(name: str) -> str:
    return (resources.files("arva_es.configs") / name).read_text(encoding="utf-8")


def _far_spec():
    text = _text("campaign-default.toml")
    text, n1 = re.subn(r"^distance_m = \{ uniform = \[15\.0, 45\.0\] \}", "distance_m = { uniform = [38.0, 45.0] }",
                       text, flags=re.M)
    text, n2 = re.subn(r"^emi_scale = \{ uniform = \[0\.5, 3\.0\] \}", "emi_scale = { uniform = [2.0, 3.0] }",
                       text, flags=re.M)
    assert n1 == n2 == 1
    # no faults: the runs' geometry, EMI and noise are drawn before them and stay the same
    return dataclasses.replace(parse_spec(text), duration_s=DURATION_S, faults=())


@pytest.fixture(scope="module")
def flights():
    require_tool("gcc", "the compiled closed loop")
    require_module("cffi")
    spec = _far_spec()
    # the experiment of CONTROLLER.md "ES under EMI", with the tuning it was measured with (the
    # 20 s alpha filter and the 1.96 m orbit: with tuned.toml's 4 s, or its 2.48 m orbit, these
    # two starts close in even without the limit)
    tuned = _text("tuned.toml")
    tuned = with_values(tuned, {"alpha_filter_lambda_s": 20.0, "alpha_max": 2.5, "kappa": 0.4,
                                "alpha_near": 0.625})
    # and the first-signal rule it was measured with (paper.toml's: the ES starts on the first
    # sample, never returns to the strips): tuned.toml's detection above the EMI floor waits for
    # three samples, which changes where the ES starts and what these two runs show
    tuned = with_values(tuned, {"mission.detect_margin": 0.0, "mission.detect_samples": 1,
                                "mission.strip_resume_s": 86400.0})
    unlimited = with_values(tuned, {"heading_noise_max_rad": 1000.0})
    out = {}
    for name, text in (("limited", tuned), ("unlimited", unlimited)):
        d = design_of(text)
        if name == "unlimited":          # refused by es_noise: flown against the check's advice
            assert [c.name for c in d.failed] == ["es_noise"]
            d = dataclasses.replace(d, checks=tuple(c for c in d.checks if c.name != "es_noise"))
        else:
            assert d.ok
        for run in RUNS:
            scenario = sample_run(spec, d, run)
            assert scenario.faults.emi_scale > 2.5 and not scenario.faults.faults
            result, rd = fly(d, spec, scenario)
            out[name, run] = judge(result, rd)
    return out


@pytest.mark.parametrize("run", RUNS)
def test_far_noisy_start_reaches_the_1m_box_with_the_gain_limit(flights, run):
    m = flights["limited", run]["metrics"]
    assert m["start_error_m"] > 38.0
    assert m["t_box1_s"] is not None and m["final_centre_error_m"] < 0.5


@pytest.mark.parametrize("run", RUNS)
def test_the_same_start_walks_away_without_it(flights, run):
    m = flights["unlimited", run]["metrics"]
    assert m["t_box1_s"] is None and m["final_centre_error_m"] > m["start_error_m"] + 10.0
