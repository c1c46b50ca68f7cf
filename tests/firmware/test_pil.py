"""The generated controller on the Cortex-M4F (unicorn and QEMU) against the host build (SIL),
bit for bit, on vectors recorded from the closed loop and on vectors that exercise the
protections."""

import numpy as np
import pytest

from tests.conftest import require_module, require_tool

pytestmark = pytest.mark.arm

#: Closed-loop recording: 12 s = 3000 ticks, 120 ES steps, 12 ARVA samples.
RECORD_S = 12.0


def _need_arm():
    require_tool("arm-none-eabi-gcc", "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi")
    require_module("unicorn")
    require_module("elftools")


@pytest.fixture(scope="module")
def sil(paper_design):
    require_tool("gcc")
    require_module("cffi")
    from arva_es.host_sim.controllers.sil import SILController
    return SILController(paper_design)


@pytest.fixture(scope="module")
def vectors(paper_design, sil):
    """Recorded closed-loop inputs, then a frozen estimator (the last record repeated beyond the
    blind-tick horizon), then a stretch of bad inputs (NaN / out-of-range field samples, an
    absurd position, a non-finite rate) appended after them."""
    from arva_es.host_sim.loops.closed_loop import simulate
    from arva_es.host_sim.controllers.protocol import INPUT_DTYPE
    run = simulate(paper_design, sil, RECORD_S, seed=3)
    bad = np.repeat(run.inputs[-1:], 300)
    bad["arva_new"][::25] = 1
    bad["field_strength"][0::75] = np.nan
    bad["field_strength"][25::75] = 1e-12       # below MIN_FIELD
    bad["field_strength"][50::75] = 2.0         # above MAX_FIELD
    bad["pos_ned_m"][100, 0] = 1e6
    bad["rates_body_rps"][200, 2] = np.inf
    frozen = np.repeat(run.inputs[-1:], paper_design.rates.blind_ticks + 30)
    x = np.concatenate([run.inputs, frozen, bad]).astype(INPUT_DTYPE)
    return x


def _host(sil, x):
    sil.reset()
    outs = np.empty(len(x), dtype=sil.tick(x[0]).dtype)
    sil.reset()
    states = []
    for k in range(len(x)):
        outs[k] = sil.tick(x[k])
        states.append(sil.state())
    return outs, np.stack(states)


@pytest.fixture(scope="module")
def host_result(sil, vectors):
    return _host(sil, vectors)


def _words(a):
    a = np.ascontiguousarray(a)
    return a.view(np.uint32).reshape(len(a), -1)


def test_vectors_cover_every_path(host_result):
    from arva_es.host_sim.controllers.protocol import (STATUS_ARVA_ACCEPTED, STATUS_ARVA_REJECTED, STATUS_BLIND,
                                                       STATUS_ES_RAN, STATUS_INPUT_INVALID)
    status = host_result[0]["status"]
    # the frozen stretch: blind ticks, beyond the horizon too
    assert np.any((status & STATUS_BLIND != 0) & (status & STATUS_INPUT_INVALID != 0))
    for bit in (STATUS_ARVA_ACCEPTED, STATUS_ARVA_REJECTED, STATUS_ES_RAN, STATUS_INPUT_INVALID, STATUS_BLIND):
        assert np.any(status & bit), f"status bit {bit:#x} never set by the vectors"


@pytest.mark.parametrize("opt", ["O2", "Os"])
def test_unicorn_equals_host(paper_design, vectors, host_result, opt):
    _need_arm()
    from arva_es.firmware.pil import PILController
    pil = PILController(paper_design, opt=opt)
    outs, states = host_result
    got_out = np.empty_like(outs)
    got_state = []
    for k in range(len(vectors)):
        got_out[k] = pil.tick(vectors[k])
        got_state.append(pil.state())
    bad_out = np.argwhere(_words(got_out) != _words(outs))
    bad_state = np.argwhere(_words(np.stack(got_state)) != _words(states))
    assert bad_out.size == 0, f"first mismatched (tick, output word): {bad_out[:5].tolist()}"
    assert bad_state.size == 0, f"first mismatched (tick, state word): {bad_state[:5].tolist()}"


@pytest.mark.qemu
@pytest.mark.parametrize("opt", ["O2", "Os"])
def test_qemu_equals_host(paper_design, vectors, host_result, opt):
    _need_arm()
    require_tool("qemu-system-arm", "apt-get install qemu-system-arm")
    from arva_es.firmware.build import build_design_image
    from arva_es.firmware.qemu_replay import replay
    from arva_es.host_sim.controllers.protocol import OUTPUT_DTYPE, STATE_DTYPE
    res = replay(build_design_image(paper_design, opt=opt), vectors, OUTPUT_DTYPE, STATE_DTYPE,
                 timeout_s=120)
    outs, states = host_result
    bad = np.argwhere(_words(res.outputs) != _words(outs))
    assert bad.size == 0, f"first mismatched (tick, output word): {bad[:5].tolist()}"
    assert res.state.tobytes() == states[-1].tobytes()


def test_closed_loop_pil_equals_sil(paper_design, sil):
    """The PIL controller flying the closed loop itself (its outputs drive the plant)."""
    _need_arm()
    from arva_es.host_sim.loops.closed_loop import simulate
    from arva_es.firmware.pil import PILController
    pil = PILController(paper_design)
    a = simulate(paper_design, pil, 3.0, seed=5)
    b = simulate(paper_design, sil, 3.0, seed=5)
    assert a.outputs.tobytes() == b.outputs.tobytes()
    assert a.true_state.tobytes() == b.true_state.tobytes()
    assert pil.state().tobytes() == sil.state().tobytes()


def test_unicorn_equals_host_through_detection_loss_and_resume(quick_resume_design):
    """The first signal out of the EMI floor, a hold and the resumed strips (configs/tuned.toml,
    tests/host_sim/loops/test_strip_search.py): the Cortex-M4F build gives the host's words."""
    _need_arm()
    require_tool("gcc")
    require_module("cffi")
    from arva_es.codegen.layout import MODE_HOLD, MODE_STRIP, status_mode
    from arva_es.firmware.pil import PILController
    from arva_es.host_sim.controllers.sil import SILController
    from tests.host_sim.loops.test_strip_search import quick_resume_flight
    x = quick_resume_flight(quick_resume_design).inputs
    outs, states = _host(SILController(quick_resume_design), x)
    mode = status_mode(outs["status"])
    assert np.any(mode == MODE_HOLD) and mode[-1] == MODE_STRIP
    pil = PILController(quick_resume_design)
    got_out = np.empty_like(outs)
    for k in range(len(x)):
        got_out[k] = pil.tick(x[k])
    bad = np.argwhere(_words(got_out) != _words(outs))
    assert bad.size == 0, f"first mismatched (tick, output word): {bad[:5].tolist()}"
    assert pil.state().tobytes() == states[-1].tobytes()


def test_fused_build_differs(paper_design, vectors, host_result):
    """Without -ffp-contract=off (GNU C mode) gcc fuses multiply-adds into vfma; the same
    comparison must then find mismatched words - it is able to fail."""
    _need_arm()
    from arva_es.firmware.build import build_design_image
    from arva_es.firmware.emulator import CortexM4Emulator
    image = build_design_image(paper_design, fuse_multiply_add=True)
    emu = CortexM4Emulator(image.elf)
    s, i, o = (emu.symbol(n).address for n in ("pil_state", "pil_input", "pil_output"))
    outs, _ = host_result
    emu.call("arva_es_init", s)
    n = 1000
    got = np.empty(n, outs.dtype)
    for k in range(n):
        emu.write(i, vectors[k:k + 1].tobytes())
        emu.call("arva_es_tick", s, i, o)
        got[k] = np.frombuffer(emu.read(o, outs.dtype.itemsize), outs.dtype)[0]
    assert np.count_nonzero(_words(got) != _words(outs[:n])) > 0


def test_instruction_counts_per_tick(paper_design, vectors):
    _need_arm()
    from arva_es.firmware.metrics import classify_ticks, instruction_stats, replay_counts
    counts = replay_counts(paper_design, vectors[:600], "O2")
    stats = instruction_stats(counts)
    assert stats["llc_tick"]["ticks"] > 0 and stats["es_tick"]["ticks"] > 0
    assert stats["arva_sample"]["ticks"] > 0
    # the ES step adds work to a low-level tick; counts are whole, positive numbers
    assert stats["es_tick"]["mean"] > stats["llc_tick"]["mean"] > 50
    masks = classify_ticks(counts.status)
    invalid = int(np.count_nonzero(counts.status & 1))
    assert sum(int(m.sum()) for m in masks.values()) + invalid == 600
