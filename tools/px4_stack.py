#!/usr/bin/env python3
"""Worst static stack depth of the PX4 module's work items, from GCC's call-graph info.

PX4 SITL (posix) reports no stack use of its work queues (``work_queue status`` shows rates,
not stacks; there is no ``top``).  This compiles the module's sources with the build's own
compile commands plus ``-fstack-usage -fcallgraph-info=su`` and walks the call graph from each
work item's ``Run()``: the deepest chain of frames inside the module (its C++, the glue and the
controller library).  Calls leaving the module (uORB, perf counters, PX4's logging) are listed
with the frame they are called from and count 0: add their own depth for a bound of the queue.

    tools/px4_stack.py --build PX4_DIR/build/px4_sitl_default [--module arva_search]
"""

from __future__ import annotations

import argparse
import json
import re
import shlex
import subprocess
import sys
import tempfile
from pathlib import Path

_NODE = re.compile(r'^node: \{ title: "([^"]+)" label: "([^"]*)"(.*)\}$')
_EDGE = re.compile(r'^edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')
_FRAME = re.compile(r"\\n(\d+) bytes \((static|dynamic|dynamic,bounded)\)$")


def read_callgraph(texts) -> tuple[dict[str, tuple[str, int | None, str]], dict[str, set[str]]]:
    """Nodes (title -> (name, frame bytes or None for a function outside these units, kind))
    and call edges of GCC ``.ci`` files (VCG).  A function's title is its mangled name, with
    the unit prepended for a static (local) one."""
    nodes: dict[str, tuple[str, int | None, str]] = {}
    edges: dict[str, set[str]] = {}
    for text in texts:
        for line in text.splitlines():
            m = _NODE.match(line)
            if m:
                title, label = m.group(1), m.group(2)
                frame = _FRAME.search(label)
                name = label.split("\\n", 1)[0]
                if frame:
                    nodes[title] = (name, int(frame.group(1)), frame.group(2))
                elif title not in nodes:
                    nodes[title] = (name, None, "external")
                continue
            m = _EDGE.match(line)
            if m:
                edges.setdefault(m.group(1), set()).add(m.group(2))
    return nodes, edges


def worst_path(nodes, edges, root: str) -> tuple[int, list[str], list[str]]:
    """(bytes, chain of names, external functions reached) of the deepest chain from
    ``root``; a recursive cycle raises ValueError (its depth has no static bound)."""
    external: set[str] = set()
    memo: dict[str, tuple[int, list[str]]] = {}

    def depth(title: str, stack: tuple[str, ...]) -> tuple[int, list[str]]:
        if title in stack:
            raise ValueError(f"recursion through {nodes.get(title, (title,))[0]}")
        if title in memo:
            return memo[title]
        name, frame, _ = nodes.get(title, (title, None, "external"))
        if frame is None:
            external.add(name)
            return 0, []
        best, chain = 0, []
        for callee in sorted(edges.get(title, ())):
            d, c = depth(callee, stack + (title,))
            if d > best:
                best, chain = d, c
        memo[title] = (frame + best, [name] + chain)
        return memo[title]

    total, chain = depth(root, ())
    return total, chain, sorted(external)


def compile_callgraphs(build: Path, module: str, work: Path) -> list[str]:
    """The ``.ci`` texts of the module's sources compiled as the build compiles them."""
    texts = []
    for entry in json.loads((build / "compile_commands.json").read_text()):
        source = Path(entry["file"])
        if f"/{module}/" not in entry["file"] or source.suffix not in (".c", ".cpp"):
            continue
        if f"/{module}_sim/" in entry["file"] or "Test" in source.name:
            continue
        args = shlex.split(entry["command"])
        out = work / (source.name + ".o")
        args[args.index("-o") + 1] = str(out)
        subprocess.run(args + ["-fstack-usage", "-fcallgraph-info=su"], cwd=entry["directory"],
                       check=True, capture_output=True, text=True)
        texts.append(out.with_suffix(".ci").read_text() if out.with_suffix(".ci").exists()
                     else Path(str(out)[:-2] + ".ci").read_text())
    if not texts:
        raise SystemExit(f"px4_stack: no source of {module} in {build / 'compile_commands.json'}")
    return texts


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="px4_stack", description=__doc__.splitlines()[0])
    ap.add_argument("--build", required=True, help="PX4 build folder (build/px4_sitl_default)")
    ap.add_argument("--module", default="arva_search")
    args = ap.parse_args(argv)
    from arva_es.codegen.px4 import class_name
    cls = class_name(args.module)
    with tempfile.TemporaryDirectory() as tmp:
        nodes, edges = read_callgraph(compile_callgraphs(Path(args.build), args.module, Path(tmp)))
    for item in (cls, cls + "Locate"):
        mangled = f"_ZN{len(item)}{item}3RunEv"
        total, chain, external = worst_path(nodes, edges, mangled)
        print(f"{item}::Run(): {total} B deepest in the module: " + " -> ".join(chain))
        print(f"  calls leaving the module (not counted): {', '.join(external)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
