"""`arva-es run`, the README's main job: design, generate and the SIL scenario, end to end."""

import pytest

import json

from arva_es.cli import main


@pytest.mark.slow
def test_run_end_to_end(tmp_path, capsys):
    out = tmp_path / "paper"
    assert main(["run", "--duration", "150", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "checks pass" in text and str(out / "metrics.json") in text
    metrics = json.loads((out / "metrics.json").read_text())
    # the ES figures are those of the ES part of the mission: it reaches the 5x5 m box, and the
    # 1x1 m box unless the mission has moved on to the dig point first
    assert metrics["t_box5_s"] is not None
    assert metrics["t_box1_s"] is not None or metrics["t_dig_entry_s"] is not None, metrics["phases"]
    assert (out / "paper_figure.png").stat().st_size > 50_000
    assert sorted(p.name for p in (out / "generated").iterdir()) == [
        "arva_es.c", "arva_es.h", "arva_es_config.h", "arva_es_locate.c", "arva_es_locate.h",
        "arva_es_math.c", "arva_es_math.h"]


@pytest.mark.slow
def test_run_exits_1_when_the_search_has_not_settled(tmp_path, capsys):
    assert main(["run", "--duration", "20", "--out", str(tmp_path / "short")]) == 1
    assert "did not settle" in capsys.readouterr().err
