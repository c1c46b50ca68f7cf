"""Configuration overlays (``extends``) and value changes that keep the file's comments."""

import pytest

from arva_es.design.config import PAPER_CONFIG_PATH, load_config, parse_config
from arva_es.design.config_text import key_path, with_values
from arva_es.errors import ConfigError


def test_an_overlay_is_its_base_with_its_own_values(tmp_path):
    over = tmp_path / "faster.toml"
    over.write_text('extends = "paper"\n[es]\nalpha_max = 30.0\n', encoding="utf-8")
    paper, faster = load_config("paper"), load_config(over)
    assert faster.es.alpha_max == 30.0 and faster.es.kappa == paper.es.kappa
    assert faster.vehicle == paper.vehicle and faster.sha256 != paper.sha256


def test_an_overlay_of_an_overlay_resolves_a_path_beside_it(tmp_path):
    (tmp_path / "a.toml").write_text('extends = "paper"\n[es]\nalpha_max = 30.0\n', encoding="utf-8")
    (tmp_path / "b.toml").write_text('extends = "a.toml"\n[es]\nkappa = 0.1\n', encoding="utf-8")
    b = load_config(tmp_path / "b.toml")
    assert (b.es.alpha_max, b.es.kappa) == (30.0, 0.1)


def test_an_overlay_with_the_base_s_values_has_the_base_s_hash(tmp_path):
    (tmp_path / "same.toml").write_text('extends = "paper"\n[rates]\nllc_hz = 250\n', encoding="utf-8")
    assert load_config(tmp_path / "same.toml").sha256 == load_config("paper").sha256


@pytest.mark.parametrize("body, match", [
    ('extends = "nope"\n', "nope"),
    ("extends = 3\n", "must name a configuration"),
    ('extends = "paper"\n[es]\nalpha_maxx = 1.0\n', "alpha_maxx: unknown key"),
    ('extends = "paper"\n[es]\nalpha_max = -1.0\n', "out of range"),
])
def test_a_bad_overlay_is_a_named_config_error(tmp_path, body, match):
    (tmp_path / "bad.toml").write_text(body, encoding="utf-8")
    with pytest.raises(ConfigError, match=match):
        load_config(tmp_path / "bad.toml")


def test_an_extends_cycle_is_an_error_not_a_hang(tmp_path):
    (tmp_path / "a.toml").write_text('extends = "b.toml"\n', encoding="utf-8")
    (tmp_path / "b.toml").write_text('extends = "a.toml"\n', encoding="utf-8")
    with pytest.raises(ConfigError, match="cycle"):
        load_config(tmp_path / "a.toml")


def test_with_values_keeps_comments_and_validates():
    text = PAPER_CONFIG_PATH.read_text(encoding="utf-8")
    new = with_values(text, {"alpha_max": 25.0, "es.kappa": 0.2})
    cfg = parse_config(new)
    assert (cfg.es.alpha_max, cfg.es.kappa) == (25.0, 0.2)
    kept = [ln for ln in text.splitlines() if ln.lstrip().startswith("#")]
    assert kept == [ln for ln in new.splitlines() if ln.lstrip().startswith("#")]
    changed = [(a, b) for a, b in zip(text.splitlines(), new.splitlines()) if a != b]
    assert len(changed) == 2 and all("#" not in a or a.split("#", 1)[1] == b.split("#", 1)[1]
                                      for a, b in changed)
    with pytest.raises(ConfigError, match="out of range"):
        with_values(text, {"alpha_max": -1.0})


def test_with_values_adds_a_key_an_overlay_leaves_to_its_base():
    new = with_values('extends = "paper"\n', {"heading_noise_max_rad": 0.5})
    assert parse_config(new).arva.heading_noise_max_rad == 0.5


def test_key_path_names_the_table_of_a_bare_key_once():
    assert key_path("alpha_max") == "es.alpha_max"
    with pytest.raises(ConfigError, match="no configuration key"):
        key_path("no_such_key")


def test_with_values_can_mark_the_lines_it_writes():
    from arva_es.design.config import PAPER_CONFIG_PATH
    text = with_values(PAPER_CONFIG_PATH.read_text(encoding="utf-8"), {"kappa": 0.1}, comment="tuned")
    assert [line for line in text.splitlines() if line.startswith("kappa =")] == ["kappa = 0.1  # tuned"]
