"""host_sim's sub-packages form one layered stack: a module imports only from its own
sub-package or from those below it, and private names never cross a module boundary.

The order is the data flow of a simulation: the world (plant) is simulated, a controller
implementation flies in it (controllers), a loop runs the two together (loops), a run is
judged (judging), flights and campaigns are built from runs, studies from campaigns.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

HOST_SIM = Path(__file__).resolve().parents[2] / "host_sim"

#: The sub-packages, lowest first (the README's "where things are" follows this order).
LAYERS = ("plant", "controllers", "loops", "judging", "flights", "campaigns", "studies")


def _imports(path: Path) -> list[tuple[str, list[str], int]]:
    """Every ``arva_es.host_sim`` import of a module (lazy ones too): (module, names, line)."""
    package = path.parent.relative_to(HOST_SIM.parent).as_posix().replace("/", ".")
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            mod = mod.replace("arva_es.host_sim", "host_sim", 1)
            if mod.startswith("host_sim"):
                out.append((mod, [a.name for a in node.names], node.lineno))
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("arva_es.host_sim"):
                    out.append((a.name.replace("arva_es.host_sim", "host_sim", 1), [], node.lineno))
    return out


def _layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS else None


def modules() -> list[Path]:
    return sorted(p for p in HOST_SIM.rglob("*.py"))


def test_every_module_lives_in_a_layer():
    loose = [p.name for p in HOST_SIM.glob("*.py") if p.name != "__init__.py"]
    assert not loose, f"modules outside the sub-packages {LAYERS}: {loose}"
    assert sorted(p.name for p in HOST_SIM.iterdir() if p.is_dir() and p.name != "__pycache__") \
        == sorted(LAYERS)


@pytest.mark.parametrize("path", modules(), ids=lambda p: p.relative_to(HOST_SIM).as_posix())
def test_no_import_from_a_higher_layer_and_no_private_name(path):
    here = _layer(path.parent.relative_to(HOST_SIM.parent).as_posix().replace("/", "."))
    for mod, names, line in _imports(path):
        there = _layer(mod)
        if here is not None and there is not None:
            assert LAYERS.index(there) <= LAYERS.index(here), \
                f"{path.name}:{line} ({here}) imports {mod} ({there}), a higher layer"
        private = [n for n in names if n.startswith("_") and not n.startswith("__")]
        assert not private, f"{path.name}:{line} imports private names {private} from {mod}"


def test_no_import_cycle_between_modules():
    graph: dict[str, set[str]] = {}
    for path in modules():
        me = path.relative_to(HOST_SIM.parent).with_suffix("").as_posix().replace("/", ".")
        graph[me] = {m for m, _, _ in _imports(path) if m != me}
    seen: dict[str, int] = {}

    def visit(node, stack):
        seen[node] = 1
        for nxt in graph.get(node, ()):
            if seen.get(nxt) == 1:
                raise AssertionError("import cycle: " + " -> ".join(stack + [node, nxt]))
            if nxt not in seen:
                visit(nxt, stack + [node])
        seen[node] = 2

    for node in graph:
        if node not in seen:
            visit(node, [])


def test_the_checker_sees_a_planted_back_edge(tmp_path, monkeypatch):
    """The layering check itself: a plant module importing from campaigns is caught."""
    fake = tmp_path / "host_sim" / "plant"
    fake.mkdir(parents=True)
    bad = fake / "bad.py"
    bad.write_text("from ..campaigns.spec import load_spec\nfrom .quadrotor import _private\n")
    monkeypatch.setattr(__import__(__name__, fromlist=["HOST_SIM"]), "HOST_SIM", tmp_path / "host_sim")
    with pytest.raises(AssertionError, match="higher layer"):
        test_no_import_from_a_higher_layer_and_no_private_name(bad)
