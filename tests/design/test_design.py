"""The whole design: checks, derived figures, the command's JSON and exit codes."""

import json
import math
import re
import subprocess
import sys

import pytest

from arva_es.design import compute_design, parse_config
from arva_es.design.config import PAPER_CONFIG_PATH

TEXT = PAPER_CONFIG_PATH.read_text()


def test_default_design_passes_every_check(paper_design):
    assert paper_design.ok, [c.detail for c in paper_design.failed]
    names = {c.name for c in paper_design.checks}
    for required in ("stable:roll", "stable:yaw", "time_scale:pitch", "tracking:vertical",
                     "speed", "acceleration", "hover_thrust", "hover_torque", "recovery"):
        assert required in names


def test_derived_figures_and_erratum(paper_design):
    es = paper_design.es
    assert math.isclose(es.speed_mps, math.sqrt(20 * 0.65))
    assert math.isclose(es.radius_m, math.sqrt(20 / 0.65))
    assert abs(es.radius_m - 5.547) < 1e-3      # not the paper's 3.6 m
    assert math.isclose(es.centripetal_mps2, es.speed_mps * 0.65)
    assert es.centripetal_mps2 * 0.99 < paper_design.max_ref_accel_mps2 < 3.0


def test_design_is_immutable(paper_design):
    with pytest.raises(Exception):
        paper_design.loops["roll"].gain[0, 0] = 1.0
    with pytest.raises(Exception):
        paper_design.es.kappa = 1.0


@pytest.mark.parametrize("pattern, repl, failing", [
    (r"^v_max_mps = 4\.0", "v_max_mps = 3.0", "speed"),
    (r"^a_max_mps2 = 3\.0", "a_max_mps2 = 1.0", "acceleration"),
    (r"^bandwidth_ratio_min = 10\.0", "bandwidth_ratio_min = 50.0", "time_scale:roll"),
    (r"^mass_kg = 1\.5", "mass_kg = 3.0", "hover_thrust"),
    (r"^shaper_kv_per_s = 4\.0", "shaper_kv_per_s = 8.0", "shaper_jerk"),
])
@pytest.mark.slow
def test_a_failing_check_is_reported(pattern, repl, failing):
    text, n = re.subn(pattern, repl, TEXT, flags=re.M)
    assert n == 1
    d = compute_design(parse_config(text))
    assert not d.ok
    assert failing in {c.name for c in d.failed}


@pytest.mark.slow
def test_design_command_json(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "arva_es.cli", "design", "--json"],
                          capture_output=True, text=True, check=True)
    out = json.loads(proc.stdout)
    for key in ("config_hash", "rates_hz", "es", "gains", "spectral_radius", "bandwidth_ratio",
                "victim_plane", "victim_projection_plane", "p_star_plane", "p_star_offset_m", "checks"):
        assert key in out
    assert set(out["es"]) >= {"alpha_max", "kappa", "omega", "lambda_s", "speed_mps", "radius_m",
                              "max_ref_accel_mps2"}
    assert set(out["gains"]) == {"roll", "pitch", "yaw", "vertical"}
    assert len(out["gains"]["roll"]) == 7 and len(out["gains"]["vertical"]) == 5
    assert set(out["bandwidth_ratio"]) == {"roll", "pitch", "vertical"}
    assert all(c["ok"] for c in out["checks"])


@pytest.mark.slow
def test_design_command_exits_1_on_failed_check(tmp_path):
    bad = tmp_path / "slow.toml"
    bad.write_text(re.sub(r"^v_max_mps = 4\.0", "v_max_mps = 3.0", TEXT, flags=re.M))
    proc = subprocess.run([sys.executable, "-m", "arva_es.cli", "design", "--config", str(bad)],
                          capture_output=True, text=True)
    assert proc.returncode == 1
    assert "FAIL  speed" in proc.stdout


@pytest.mark.parametrize("threshold, ok", [(0.4, True), (0.3, False), (0.6, False), (10.0, False)])
def test_nav_step_threshold_between_the_noise_and_the_steps(paper_design, threshold, ok):
    """Check nav_step alone (it needs no design recomputation): at 3x the estimator noise
    0.3 m is 5 innovation standard deviations, a few false steps per flight; above 0.5 m a
    drawn step could pass unseen."""
    import dataclasses

    from arva_es.design.analysis import nav_innovation_std, nav_step_check
    cfg = paper_design.config
    mission = dataclasses.replace(cfg.mission, nav_step_m=threshold)
    d = dataclasses.replace(paper_design, config=dataclasses.replace(cfg, mission=mission))
    c = nav_step_check(d)
    assert c.ok == ok, c.detail
    # the innovation: position noise, plus the smoothed prediction's own (a tenth of it)
    sigma = nav_innovation_std(cfg.sim, paper_design.rates.ts_llc, 3.0)
    assert 3.0 * cfg.sim.noise_position_m < sigma < 1.01 * 3.0 * cfg.sim.noise_position_m
