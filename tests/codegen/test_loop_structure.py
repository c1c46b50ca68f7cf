"""What codegen derives from the loop declaration: struct layout, constant titles, C sizes."""

from __future__ import annotations

import re

import pytest

from arva_es.codegen import generator
from arva_es.codegen.layout import STATE_FIELDS
from arva_es.design.loop_structure import LOOPS

from .helpers import GENERATED


def test_state_struct_has_the_declared_internal_model_and_saturation_words():
    fields = {f.name: f for f in STATE_FIELDS}
    im = [n for n in fields if n.startswith("xi_")]
    assert im == [f"xi_{lp.name}" for lp in LOOPS if lp.has_internal_model]
    assert all(fields[f"xi_{lp.name}"].count == lp.im_order for lp in LOOPS if lp.has_internal_model)
    assert fields["sat"].count == len(LOOPS)


def test_generated_c_sizes_are_the_declared_ones():
    c = (GENERATED / "arva_es.c").read_text()
    for lp in LOOPS:
        assert f"arva_es_{lp.name}_kn[{lp.n_state}]" in c
        if lp.has_internal_model:
            assert f"_internal_model(state->xi_{lp.name}, e[{lp.states[0].axis}]);" in c
            assert f"_internal_model(arva_es_real_t xi[{lp.im_order}], arva_es_real_t e)" in c
        assert f"output->{lp.output_word} = (float)arva_es_safe_clamp(u[{lp.index}]" in c
    assert f"arva_es_real_t u[{len(LOOPS)}];" in c and f"int32_t sat[{len(LOOPS)}];" in c
    for lp in LOOPS:      # the law reads the attitude through euler/rates (measured or predicted)
        for s in lp.states[1:]:
            if s.role in ("angle", "rate"):
                word = f"{'euler' if s.field == 'euler_rad' else 'rates'}[{s.axis}]"
                assert f"(arva_es_real_t){word}" in c, s.word
            else:
                assert f"input->{s.word}" in c, s.word
    h = (GENERATED / "arva_es_config.h").read_text()
    for lp in LOOPS:
        assert f"/* --- {lp.title} --- */" in h


def test_templates_carry_no_loop_sizes():
    """The low-level loop code of the template takes every size and index from the context."""
    text = (generator.TEMPLATE_DIR / "arva_es.c.j2").read_text()
    start = text.index("/* Gain tables")
    end = text.index("static const arva_es_real_t arva_es_r_p")
    llc = text[text.index("ARVA_ES_HOT arva_es_real_t arva_es_im_part"):text.index("uint32_t arva_es_llc_step")]
    for part in (text[start:end], llc):
        code = re.sub(r"/\*.*?\*/|\{\{.*?\}\}|\{%.*?%\}", "", part, flags=re.S)
        literal = re.findall(r"(?:_kn|\bu|\bsat|\bxi|dphi|\bgd|\bt)\[\d|\b[ir] < \d|_part\([^,]*, \d", code)
        assert not literal, "a literal loop size or index in the template"


def test_a_design_that_differs_from_the_declaration_is_refused(paper_design, monkeypatch):
    monkeypatch.setattr(generator, "loop_sizes", lambda d: {lp.name: 1 for lp in LOOPS})
    with pytest.raises(ValueError, match="differ from the declaration"):
        generator.generate_sources(paper_design)
