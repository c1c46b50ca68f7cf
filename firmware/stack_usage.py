"""Worst-case stack depth of an entry point from gcc's ``-fstack-usage`` and
``-fcallgraph-info=su`` output (the ``.ci`` call graph carries each function's frame).

The depth of a function is its own frame plus the deepest of its callees; a callee without
stack information (an external routine, e.g. a libgcc helper) is listed in ``unknown`` and
counted as zero, a dynamic frame or a recursion makes the bound invalid (``bounded`` False).
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

_NODE = re.compile(r'node:\s*\{\s*title:\s*"([^"]+)"\s*label:\s*"([^"]*)"')
_EDGE = re.compile(r'edge:\s*\{\s*sourcename:\s*"([^"]+)"\s*targetname:\s*"([^"]+)"')
_FRAME = re.compile(r"(\d+) bytes \(([^)]*)\)")


@dataclass(frozen=True)
class StackDepth:
    """Worst path from an entry point and its total depth in bytes."""

    entry: str
    bytes: int
    path: tuple[str, ...]
    unknown: tuple[str, ...]   # callees on some path without stack information
    bounded: bool              # every frame static and no recursion


@dataclass
class CallGraph:
    frames: dict[str, tuple[int, bool]]   # node -> (bytes, static?)
    calls: dict[str, set[str]]
    names: dict[str, str]                 # node title -> function name

    def node(self, function: str) -> str:
        """Title of the node of a function name (static functions are ``file:name``)."""
        if function in self.frames or function in self.calls:
            return function
        hits = [t for t, n in self.names.items() if n == function]
        if len(hits) != 1:
            raise KeyError(f"function {function!r} {'not found' if not hits else 'ambiguous'} "
                           "in the call graph")
        return hits[0]


def read_call_graph(files: Iterable[Path]) -> CallGraph:
    """Merge the ``.ci`` files of several objects into one graph."""
    graph = CallGraph(frames={}, calls={}, names={})
    for path in files:
        text = Path(path).read_text()
        for title, label in _NODE.findall(text):
            graph.names[title] = label.split("\\n", 1)[0]
            m = _FRAME.search(label)
            if m:
                graph.frames[title] = (int(m.group(1)), m.group(2).startswith("static"))
        for src, dst in _EDGE.findall(text):
            graph.calls.setdefault(src, set()).add(dst)
    return graph


def worst_stack(graph: CallGraph, entry: str) -> StackDepth:
    """Deepest path from ``entry`` through the call graph.

    Parameters
    ----------
    graph : CallGraph
        From :func:`read_call_graph`.
    entry : str
        Function name, e.g. ``"arva_es_tick"``.

    Returns
    -------
    StackDepth
    """
    unknown: set[str] = set()
    bounded = True
    memo: dict[str, tuple[int, tuple[str, ...]]] = {}

    def depth(node: str, active: frozenset[str]) -> tuple[int, tuple[str, ...]]:
        nonlocal bounded
        if node in active:
            bounded = False                      # recursion: no static bound
            return 0, ()
        if node in memo:
            return memo[node]
        frame = graph.frames.get(node)
        if frame is None:
            unknown.add(graph.names.get(node, node))
            own = 0
        else:
            own, static = frame
            bounded = bounded and static
        best, best_path = 0, ()
        for callee in sorted(graph.calls.get(node, ())):
            d, p = depth(callee, active | {node})
            if d > best or not best_path:
                best, best_path = d, p
        memo[node] = (own + best, (graph.names.get(node, node),) + best_path)
        return memo[node]

    total, path = depth(graph.node(entry), frozenset())
    return StackDepth(entry=entry, bytes=total, path=path, unknown=tuple(sorted(unknown)),
                      bounded=bounded)
