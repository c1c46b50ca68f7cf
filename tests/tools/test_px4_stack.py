"""tools/px4_stack.py on hand-written GCC call-graph info: the deepest chain, calls leaving the
units, recursion refused."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

TOOL = Path(__file__).resolve().parents[2] / "tools" / "px4_stack.py"

CI = r'''graph: { title: "m.cpp"
node: { title: "_ZN1A3RunEv" label: "virtual void A::Run()\nm.cpp:1:1\n64 bytes (static)" }
node: { title: "tick" label: "void tick()\nm.cpp:2:1\n32 bytes (static)" }
node: { title: "m.cpp:helper" label: "void helper()\nm.cpp:3:1\n200 bytes (dynamic,bounded)" }
node: { title: "publish" label: "bool publish(const void*)\nuORB.h:9:1" shape : ellipse }
edge: { sourcename: "_ZN1A3RunEv" targetname: "tick" label: "m.cpp:1:5" }
edge: { sourcename: "_ZN1A3RunEv" targetname: "publish" label: "m.cpp:1:6" }
edge: { sourcename: "tick" targetname: "m.cpp:helper" label: "m.cpp:2:5" }
edge: { sourcename: "tick" targetname: "lib_step" label: "m.cpp:2:6" }
}
'''
LIB = r'''graph: { title: "lib.c"
node: { title: "lib_step" label: "lib_step\nlib.c:1:1\n16 bytes (static)" }
}
'''


@pytest.fixture(scope="module")
def tool():
    spec = importlib.util.spec_from_file_location("px4_stack", TOOL)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_deepest_chain_across_units(tool):
    nodes, edges = tool.read_callgraph([CI, LIB])
    total, chain, external = tool.worst_path(nodes, edges, "_ZN1A3RunEv")
    assert total == 64 + 32 + 200 and chain == ["virtual void A::Run()", "void tick()", "void helper()"]
    assert external == ["bool publish(const void*)"]
    # the library's frame counts once its unit is read; without it the call is external
    nodes, edges = tool.read_callgraph([CI.replace("200 bytes", "8 bytes"), LIB])
    assert tool.worst_path(nodes, edges, "_ZN1A3RunEv")[0] == 64 + 32 + 16
    nodes, edges = tool.read_callgraph([CI.replace("200 bytes", "8 bytes")])
    total, _, external = tool.worst_path(nodes, edges, "_ZN1A3RunEv")
    assert total == 64 + 32 + 8 and "lib_step" in external


def test_recursion_has_no_static_depth(tool):
    looped = CI + 'edge: { sourcename: "m.cpp:helper" targetname: "tick" label: "m.cpp:3:5" }\n'
    nodes, edges = tool.read_callgraph([looped])
    with pytest.raises(ValueError, match="recursion"):
        tool.worst_path(nodes, edges, "_ZN1A3RunEv")
