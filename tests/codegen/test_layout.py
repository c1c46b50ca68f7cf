"""The C structs equal the numpy record layouts of host_sim/controllers/protocol.py, field for field and
byte for byte (offsets measured on the compiled header)."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest

from arva_es.codegen import layout, toolchain
from arva_es.host_sim.controllers.protocol import INPUT_DTYPE, OUTPUT_DTYPE, STATE_DTYPE
from tests.conftest import require_tool

from .helpers import GENERATED

KIND_TO_NUMPY = {"f32": "<f4", "real": "<f4", "i32": "<i4", "u32": "<u4"}  # independent of layout.py
DTYPES = {"input": INPUT_DTYPE, "output": OUTPUT_DTYPE, "state": STATE_DTYPE}


@pytest.mark.parametrize("struct", sorted(DTYPES))
def test_fields_match_dtype(struct):
    dtype = DTYPES[struct]
    fields = layout.STRUCTS[struct]
    assert [f.name for f in fields] == list(dtype.names)
    for f in fields:
        sub = dtype.fields[f.name][0]
        assert sub.base.str == np.dtype(KIND_TO_NUMPY[f.kind]).str, f.name
        assert (int(np.prod(sub.shape)) if sub.shape else 1) == f.count, f.name


def test_compiled_offsets_match_dtype(tmp_path):
    require_tool(toolchain.HOST_CC)
    lines = ['#include <stddef.h>', '#include <stdint.h>', '#include "arva_es.h"']
    table = []
    for struct, fields in layout.STRUCTS.items():
        for f in fields:
            table.append(f"offsetof(arva_es_{struct}_t, {f.name})")
        table.append(f"sizeof(arva_es_{struct}_t)")
    lines.append(f"const uint32_t layout_table[{len(table)}] = {{" +
                 ", ".join(f"(uint32_t){t}" for t in table) + "};")
    src = tmp_path / "layout_probe.c"
    src.write_text("\n".join(lines) + "\n")
    lib = ctypes.CDLL(str(toolchain.compile_shared_library([src], "layout_probe",
                                                           include_dirs=[GENERATED])))
    got = list((ctypes.c_uint32 * len(table)).in_dll(lib, "layout_table"))
    want = []
    for struct, fields in layout.STRUCTS.items():
        dtype = DTYPES[struct]
        want += [dtype.fields[f.name][1] for f in fields] + [dtype.itemsize]
    assert got == want
