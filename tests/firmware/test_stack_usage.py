"""Worst stack path over a gcc call graph (.ci, VCG format)."""

from arva_es.firmware.stack_usage import read_call_graph, worst_stack

CI = r'''graph: { title: "lib.c"
node: { title: "top" label: "top\nlib.c:1:6\n16 bytes (static)" }
node: { title: "lib.c:helper" label: "helper\nlib.c:5:13\n40 bytes (static)" }
node: { title: "leaf" label: "leaf\nlib.c:9:6\n8 bytes (static)" }
node: { title: "__aeabi_dmul" label: "__aeabi_dmul\n<built-in>" shape : ellipse }
edge: { sourcename: "top" targetname: "lib.c:helper" label: "lib.c:2:3" }
edge: { sourcename: "top" targetname: "leaf" label: "lib.c:3:3" }
edge: { sourcename: "lib.c:helper" targetname: "leaf" label: "lib.c:6:3" }
edge: { sourcename: "leaf" targetname: "__aeabi_dmul" label: "lib.c:10:3" }
}
'''


def test_worst_path(tmp_path):
    p = tmp_path / "lib.ci"
    p.write_text(CI)
    d = worst_stack(read_call_graph([p]), "top")
    assert d.bytes == 16 + 40 + 8
    assert d.path == ("top", "helper", "leaf", "__aeabi_dmul")
    assert d.unknown == ("__aeabi_dmul",)
    assert d.bounded
    assert worst_stack(read_call_graph([p]), "helper").bytes == 48


def test_recursion_and_dynamic_frames_are_unbounded(tmp_path):
    p = tmp_path / "r.ci"
    p.write_text(CI.replace('edge: { sourcename: "leaf" targetname: "__aeabi_dmul"',
                            'edge: { sourcename: "leaf" targetname: "top"'))
    assert not worst_stack(read_call_graph([p]), "top").bounded
    q = tmp_path / "d.ci"
    q.write_text(CI.replace("40 bytes (static)", "40 bytes (dynamic)"))
    assert not worst_stack(read_call_graph([q]), "top").bounded
