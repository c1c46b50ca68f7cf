"""Unicorn harness on a tiny program: results, instruction counts, errors."""

import struct

import numpy as np
import pytest

from tests.conftest import require_module, require_tool
from tests.firmware import tiny_program as tiny

pytestmark = pytest.mark.arm


@pytest.fixture(scope="module")
def tiny_image():
    require_tool("arm-none-eabi-gcc", "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi")
    require_module("unicorn")
    require_module("elftools")
    from arva_es.firmware.build import build_image
    return build_image(tiny.sources(), harness=None, keep=["tiny_step", "pil_in", "pil_out", "st"])


def _run(emu, x):
    from arva_es.firmware.emulator import CortexM4Emulator  # noqa: F401  (import check)
    s, i, o = (emu.symbol(n).address for n in ("st", "pil_in", "pil_out"))
    emu.write(s, b"\0" * 4)
    out = np.zeros(len(x), tiny.OUT_DTYPE)
    counts = []
    for k in range(len(x)):
        emu.write(i, x[k:k + 1].tobytes())
        emu.call("tiny_step", s, i, o)
        out[k] = np.frombuffer(emu.read(o, tiny.OUT_DTYPE.itemsize), tiny.OUT_DTYPE)[0]
        counts.append(emu.last_instructions)
    state = np.frombuffer(emu.read(s, 4), tiny.STATE_DTYPE)[0]
    return out, state, counts


def test_unicorn_equals_numpy_float32(tiny_image):
    from arva_es.firmware.emulator import CortexM4Emulator
    x = tiny.vectors(300)
    out, state, _ = _run(CortexM4Emulator(tiny_image.elf), x)
    ref_out, ref_state = tiny.reference(x)
    assert out.tobytes() == ref_out.tobytes()
    assert state.tobytes() == ref_state.tobytes()


def test_block_counts_equal_per_instruction_counts(tiny_image):
    from arva_es.firmware.emulator import CortexM4Emulator
    x = tiny.vectors(60, seed=3)
    _, _, fast = _run(CortexM4Emulator(tiny_image.elf, count_instructions=True), x)
    _, _, exact = _run(CortexM4Emulator(tiny_image.elf, exact_counts=True), x)
    assert fast == exact
    assert len(set(fast)) > 5          # the loop makes the count depend on the data
    assert min(fast) > 5


def test_thumb_instruction_lengths():
    from arva_es.firmware.emulator import thumb_instruction_count
    # movs r0,#1 (16) ; vmul.f32 s0,s0,s1 (32: ee20 0a20) ; bx lr (16)
    code = struct.pack("<H", 0x2001) + struct.pack("<HH", 0xEE20, 0x0A20) + struct.pack("<H", 0x4770)
    assert thumb_instruction_count(code) == 3


def test_call_errors_are_reported(tiny_image):
    from arva_es.firmware.emulator import CortexM4Emulator, EmulationError
    emu = CortexM4Emulator(tiny_image.elf)
    with pytest.raises(EmulationError, match="no symbol"):
        emu.call("does_not_exist")
    # a null state pointer: the store faults (unmapped memory) and is reported, not ignored
    i, o = emu.symbol("pil_in").address, emu.symbol("pil_out").address
    with pytest.raises(EmulationError, match="tiny_step"):
        emu.call("tiny_step", 0x40, i, o)


def test_fused_build_is_detected(tiny_image):
    """Contraction on (GNU C mode): a*b+c becomes one vfma and the comparison must fail."""
    from arva_es.firmware.build import build_image
    from arva_es.firmware.emulator import CortexM4Emulator
    fused = build_image(tiny.sources(), harness=None, fuse_multiply_add=True,
                        keep=["tiny_step", "pil_in", "pil_out", "st"])
    x = tiny.vectors(300)
    out, _, _ = _run(CortexM4Emulator(fused.elf), x)
    ref_out, _ = tiny.reference(x)
    mismatched = np.count_nonzero(out["y"].view(np.uint32) != ref_out["y"].view(np.uint32))
    assert mismatched > 0
