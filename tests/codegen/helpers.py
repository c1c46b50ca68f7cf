"""Shared helpers of the codegen tests: designs from modified copies of the paper config."""

from __future__ import annotations

import re
from pathlib import Path

from arva_es.design import PAPER_CONFIG_PATH

GENERATED = Path(__file__).resolve().parents[2] / "firmware" / "generated"


def paper_copy(tmp_path: Path, **replacements: str) -> Path:
    """Write configs/paper.toml to ``tmp_path/paper.toml`` with ``key = value`` lines replaced.

    The copy keeps the file name so that only the changed values differ in the preambles.
    """
    text = PAPER_CONFIG_PATH.read_text(encoding="utf-8")
    for key, value in replacements.items():
        text, n = re.subn(rf"(?m)^{re.escape(key)}\s*=\s*[^#\n]*", f"{key} = {value} ", text)
        assert n == 1, f"{key} not found exactly once in paper.toml"
    path = tmp_path / "paper.toml"
    path.write_text(text, encoding="utf-8")
    return path
