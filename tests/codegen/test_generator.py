"""Generator behaviour: golden output, determinism, per-file hashes, refusal, --check."""

from __future__ import annotations

import re

import numpy as np
import pytest

from arva_es.codegen import generator
from arva_es.codegen.constants import design_constants
from arva_es.design import compute_design, load_config
from arva_es import cli
from arva_es.errors import DesignRefused

from .helpers import GENERATED, paper_copy


def test_golden_output_matches_committed(default_design, tmp_path, request):
    """firmware/generated/ is byte for byte what configs/default.toml, the recommended
    configuration, produces: the library a firmware developer drops in."""
    if request.config.getoption("--update-golden"):
        generator.write_sources(default_design, GENERATED)
    out = tmp_path / "gen"
    generator.write_sources(default_design, out)
    for name in generator.FILES:
        assert (out / name).read_bytes() == (GENERATED / name).read_bytes(), (
            f"{name} differs from firmware/generated/ (run pytest --update-golden or "
            "`arva-es generate` and review the diff)")


def test_two_generations_identical(paper_design):
    assert generator.generate_sources(paper_design) == generator.generate_sources(paper_design)


def test_preamble(paper_design):
    hashes = generator.file_hashes(paper_design)
    for name, text in generator.generate_sources(paper_design).items():
        head = text[:600]
        assert head.startswith("/*\n")
        assert f"{generator.GENERATOR} {generator.version()}" in head
        assert "generated, do not edit" in head
        assert "config: paper.toml" in head
        assert f"config hash: {hashes[name]['value']}" in head
        assert not re.search(r"\d{4}-\d\d-\d\d", text), f"{name} looks timestamped"
    assert hashes["arva_es_config.h"]["value"] == paper_design.config.hash


@pytest.mark.slow
def test_changed_tuning_changes_only_config_header(paper_design, tmp_path):
    design = compute_design(load_config(paper_copy(tmp_path, kappa="0.071")))
    assert design.ok
    before = generator.generate_sources(paper_design)
    after = generator.generate_sources(design)
    changed = sorted(n for n in before if before[n] != after[n])
    assert changed == ["arva_es_config.h"]
    assert "ARVA_ES_KAPPA ((arva_es_real_t)7.10000023e-02f)" in after["arva_es_config.h"]


def test_literals_round_trip_to_design_float32(paper_design):
    text = generator.generate_sources(paper_design)["arva_es_config.h"]
    found = dict(re.findall(r"#define (ARVA_ES_\w+) \(\(arva_es_real_t\)(\S+)f\)", text))
    ints = dict(re.findall(r"#define (ARVA_ES_\w+) (-?\d+) ", text))
    consts = design_constants(paper_design)
    assert len(consts) == len(found) + len(ints)
    for c in consts:
        if c.kind == "int":
            assert int(ints[c.macro]) == c.value
            continue
        lit = found[c.macro]
        assert len(lit.split("e")[0].replace("-", "").replace(".", "")) == 9
        parsed = np.float32(float(lit))
        assert parsed.view(np.uint32) == np.float32(c.value).view(np.uint32), c.macro
    assert "ARVA_ES_KAPPA ((arva_es_real_t)7.00000003e-02f) /* 0.07: " in text


def test_gain_constants_are_the_design(paper_design):
    by_name = {c.name: c for c in design_constants(paper_design)}
    k = paper_design.loops["roll"].gain[0]
    assert [by_name[f"ROLL_KN_{j}"].value for j in range(7)] == [-float(v) for v in k]
    assert by_name["VERTICAL_DPHI_2_1"].value == paper_design.loops["vertical"].im_delta[2, 1]
    assert by_name["HOVER_THRUST"].value == paper_design.limits.hover_thrust_n


def _invalid_design(tmp_path):
    design = compute_design(load_config(paper_copy(tmp_path, v_max_mps="3.0")))
    assert not design.ok and "speed" in [c.name for c in design.failed]
    return design


@pytest.mark.slow
def test_invalid_design_refused_nothing_written(tmp_path, capsys):
    cfg = paper_copy(tmp_path, v_max_mps="3.0")
    out = tmp_path / "out"
    assert cli.main(["generate", "--config", str(cfg), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "speed" in err and "no code generated" in err
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["paper.toml"]  # no staging left behind
    with pytest.raises(DesignRefused, match="speed"):
        generator.write_sources(_invalid_design(tmp_path), out)
    assert not out.exists()


def test_config_error_exit_2(tmp_path):
    cfg = paper_copy(tmp_path, kappa="-1.0")
    assert cli.main(["generate", "--config", str(cfg), "--out", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_check_exit_codes(tmp_path, capsys):
    out = tmp_path / "gen"
    assert cli.main(["generate", "--out", str(out)]) == 0
    assert cli.main(["generate", "--out", str(out), "--check"]) == 0
    with open(out / "arva_es.c", "a", encoding="utf-8") as fh:
        fh.write("/* local edit */\n")
    capsys.readouterr()
    assert cli.main(["generate", "--out", str(out), "--check"]) == 1
    assert "arva_es.c" in capsys.readouterr().err
    (out / "arva_es.c").unlink()
    assert cli.main(["generate", "--out", str(out), "--check"]) == 1


def test_committed_tree_is_current(default_design, paper_design):
    """``arva-es generate --check`` passes on the committed tree, and it is not the paper's."""
    assert generator.check_sources(default_design, GENERATED) == []
    assert generator.check_sources(paper_design, GENERATED) != []


def test_failed_render_leaves_existing_tree(paper_design, tmp_path, monkeypatch):
    out = tmp_path / "gen"
    generator.write_sources(paper_design, out)
    (out / "keep.txt").write_text("mine")
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def broken(design):
        raise RuntimeError("render failed")
    monkeypatch.setattr(generator, "generate_sources", broken)
    with pytest.raises(RuntimeError):
        generator.write_sources(paper_design, out)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    monkeypatch.undo()
    generator.write_sources(paper_design, out)   # rewrite keeps foreign files
    assert (out / "keep.txt").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gen"]


def test_strict_environment_rejects_undefined():
    import jinja2
    env = generator.make_environment()
    with pytest.raises(jinja2.UndefinedError):
        env.from_string("{{ missing }}").render()


def test_structural_hash_covers_llc_hz(paper_design):
    """arva_es.h prints the tick rate, so its hash must change with llc_hz (and only the
    structural files' hash: the tuning hash of arva_es_config.h is the config's)."""
    import dataclasses
    faster = dataclasses.replace(paper_design, rates=dataclasses.replace(paper_design.rates, llc_hz=500))
    a, b = generator.file_hashes(paper_design), generator.file_hashes(faster)
    assert a["arva_es.h"]["value"] != b["arva_es.h"]["value"]
    assert a["arva_es.c"]["value"] == a["arva_es.h"]["value"]
    assert a["arva_es_math.h"] == b["arva_es_math.h"]
    assert "llc_hz" in a["arva_es.h"]["note"]
