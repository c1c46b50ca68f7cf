"""`arva-es run`, the README's main job: design, generate and the SIL scenario, end to end."""

import pytest

import json

from arva_es.cli import main
from arva_es.codegen import generator
from arva_es.design import compute_design, load_config


@pytest.mark.slow
@pytest.mark.parametrize("config", [None, "paper"])
def test_run_end_to_end(tmp_path, capsys, config):
    """The recommended configuration (the default) and the paper's both find the victim in
    the paper scenario within 150 s; the paper's loiter centre also reaches the 5x5 m box,
    the paper's figure (the recommended one digs before its centre gets there)."""
    out = tmp_path / "paper"
    argv = ["run", "--duration", "150", "--out", str(out)] + (["--config", config] if config else [])
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "checks pass" in text and str(out / "metrics.json") in text
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["found"] and metrics["time_to_find_s"] <= 150.0 and metrics["held_dig_error_m"] <= 0.5
    if config == "paper":
        # the ES figures are those of the ES part of the mission: it reaches the 5x5 m box, and
        # the 1x1 m box unless the mission has moved on to the dig point first
        assert metrics["t_box5_s"] is not None
        assert metrics["t_box1_s"] is not None or metrics["t_dig_entry_s"] is not None, metrics["phases"]
    assert (out / "paper_figure.png").stat().st_size > 50_000
    assert sorted(p.name for p in (out / "generated").iterdir()) == [
        "arva_es.c", "arva_es.h", "arva_es_config.h", "arva_es_locate.c", "arva_es_locate.h",
        "arva_es_math.c", "arva_es_math.h"]
    if config is None:
        assert generator.check_sources(compute_design(load_config("default")), out / "generated") == []


@pytest.mark.slow
def test_run_exits_1_when_the_victim_is_not_found(tmp_path, capsys):
    assert main(["run", "--duration", "20", "--out", str(tmp_path / "short")]) == 1
    assert "did not find the victim within 20 s" in capsys.readouterr().err
