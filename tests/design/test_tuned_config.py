"""configs/tuned.toml is an overlay of configs/paper.toml retuning the ES and the strip search's
first signal and resume, and its design passes."""

import tomllib
from importlib import resources

from arva_es.design import parse_config

#: The values the tuning changed (docs/design-notes/tuning.md).
TUNED_ES = {"alpha_max": 5.0, "kappa": 0.4, "alpha_near": 1.5, "alpha_filter_lambda_s": 4.0}
#: The first signal out of the EMI floor and the resume of the strips (firmware/CONTROLLER.md, "Mission").
TUNED_MISSION = {"detect_margin": 1.5, "detect_samples": 3, "detect_window_s": 10.0, "strip_resume_s": 60.0}


def _text(name: str) -> str:
    return (resources.files("arva_es.configs") / name).read_text(encoding="utf-8")


def test_tuned_config_is_an_overlay_of_the_paper_config_setting_only_the_tuned_values():
    tuned = tomllib.loads(_text("tuned.toml"))
    assert tuned == {"extends": "paper", "es": TUNED_ES, "mission": TUNED_MISSION}
    paper = tomllib.loads(_text("paper.toml"))
    paper["es"].update(TUNED_ES)
    paper["mission"].update(TUNED_MISSION)
    full = parse_config(tomli_w_free_dump(paper), source="paper.toml with the tuned es")
    assert parse_config(_text("tuned.toml"), source="configs/tuned.toml").sha256 == full.sha256


def tomli_w_free_dump(raw: dict) -> str:
    """TOML text of a plain table tree (tomlkit writes it; values are numbers and arrays)."""
    import tomlkit
    return tomlkit.dumps(raw)


def test_tuned_design_passes_and_keeps_a_small_orbit(tuned_design):
    """The settled orbit is small (its orbit-averaged offset stays inside the 1x1 m box) and the
    large one not much larger (the deep victims, whose small orbit would be too noisy, keep it:
    at 2.77 m only the deepest victims of the default campaign end off p*)."""
    d = tuned_design
    assert d.ok, [c.name for c in d.failed]
    assert d.es.scheduled and d.es.radius_near_m < 2.0 and d.es.radius_m < 3.0
