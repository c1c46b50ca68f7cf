"""QEMU whole-image runs of the tiny program: semihosting replay, fault detection."""

import pytest

from tests.conftest import require_module, require_tool
from tests.firmware import tiny_program as tiny

pytestmark = [pytest.mark.arm, pytest.mark.qemu]


@pytest.fixture(scope="module")
def tools():
    require_tool("arm-none-eabi-gcc", "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi")
    require_tool("qemu-system-arm", "apt-get install qemu-system-arm")
    require_module("elftools")


def test_qemu_replay_equals_numpy_float32(tools):
    from arva_es.firmware.build import build_image
    from arva_es.firmware.qemu_replay import replay
    x = tiny.vectors(1000)   # not a multiple of the 8-record chunk: exercises the tail
    for opt in ("O2", "Os"):
        image = build_image(tiny.sources(), opt=opt, harness=None)
        res = replay(image, x, tiny.OUT_DTYPE, tiny.STATE_DTYPE, timeout_s=60)
        ref_out, ref_state = tiny.reference(x)
        assert res.outputs.tobytes() == ref_out.tobytes()
        assert res.state.tobytes() == ref_state.tobytes()


def test_fpu_disabled_faults_and_is_reported(tools):
    """With CP10/CP11 off the first VFP instruction faults; the fault handler's error exit
    must surface as an error, not as missing or stale results."""
    from arva_es.firmware.build import build_image
    from arva_es.firmware.qemu_replay import QemuReplayError, replay
    image = build_image(tiny.sources(disable_fpu=True), harness=None)
    with pytest.raises(QemuReplayError, match="exited with"):
        replay(image, tiny.vectors(16), tiny.OUT_DTYPE, tiny.STATE_DTYPE, timeout_s=60)
