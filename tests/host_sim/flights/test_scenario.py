"""``arva-es sim``: JSON output, metrics.json and the figure; refusal of a failing design."""

import pytest

import json


from arva_es.cli import main as cli_main
from tests.conftest import require_tool


@pytest.mark.slow
def test_sim_json_smoke(tmp_path, capsys):
    require_tool("gcc", "the plant step is compiled C")
    out = tmp_path / "sim"
    rc = cli_main(["sim", "--mode", "mil", "--duration", "12", "--seed", "3", "--out", str(out), "--json"])
    assert rc == 0
    printed = json.loads(capsys.readouterr().out)
    written = json.loads((out / "metrics.json").read_text())
    assert printed == written
    for key in ("t_box5_s", "t_box1_s", "final_centre_error_m", "victim_projection_error_m", "max_speed_mps",
                "max_accel_mps2", "max_tracking_error_m", "steps", "wall_s", "realtime_factor", "mode",
                "seed", "duration_s", "config_hash"):
        assert key in written
    assert written["steps"] == 12 * 250 and written["mode"] == "mil" and written["seed"] == 3
    png = out / "paper_figure.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 50_000
    assert not list(out.glob("*.tmp"))


@pytest.mark.slow
def test_sim_refuses_failing_design(tmp_path, capsys):
    from arva_es.design.config import PAPER_CONFIG_PATH
    text = PAPER_CONFIG_PATH.read_text().replace("v_max_mps = 4.0", "v_max_mps = 1.0")
    cfg = tmp_path / "slow.toml"
    cfg.write_text(text)
    rc = cli_main(["sim", "--config", str(cfg), "--mode", "mil", "--duration", "1", "--out", str(tmp_path / "o")])
    assert rc == 1
    assert "speed" in capsys.readouterr().err
    assert not (tmp_path / "o" / "metrics.json").exists()


def test_sim_rejects_bad_duration(tmp_path):
    assert cli_main(["sim", "--duration", "-5", "--out", str(tmp_path)]) == 2
