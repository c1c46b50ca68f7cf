"""The configuration reference is the schema's, and CI runs the README's test command."""

from pathlib import Path

from arva_es.design.config import reference_markdown

ROOT = Path(__file__).resolve().parents[2]


def test_docs_embed_the_current_configuration_reference():
    assert reference_markdown() in (ROOT / "docs" / "configuration.md").read_text(encoding="utf-8")


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    command = "bash .ci/install && python3 -m pytest -q"
    assert f"```\n{command}\n```" in readme
    assert command in (ROOT / ".ci" / "run").read_text()
