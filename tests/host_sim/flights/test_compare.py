"""The back-to-back comparison finds a single flipped bit and passes identical implementations."""

from __future__ import annotations

import json

import numpy as np
import pytest

from arva_es import cli
from arva_es.host_sim.flights import compare
from arva_es.host_sim.flights.compare import WORD_NAMES, compare_closed_loop, compare_sequences, synthetic_inputs
from arva_es.host_sim.controllers.mil import MILController
from tests.conftest import require_module, require_tool


class BitFlip:
    """A MIL controller whose state (or output) gets one bit flipped after tick ``at``."""

    def __init__(self, design, at: int, word: str, bit: int):
        self.inner = MILController(design)
        self.name = "flipped"
        self.at, self.word, self.bit = at, word, bit
        self.k = 0

    def reset(self):
        self.inner.reset()
        self.k = 0

    def state(self):
        return self.inner.state()

    def tick(self, inp):
        out = self.inner.tick(inp)
        if self.k == self.at:
            where, name = self.word.split(".", 1)
            rec = out if where == "output" else self.inner.state()
            field, _, idx = name.partition("[")
            words = rec.reshape(1).view(np.uint32)
            offset = rec.dtype.fields[field][1] // 4 + (int(idx[:-1]) if idx else 0)
            words[offset] ^= np.uint32(1 << self.bit)
            if where == "state":
                self.inner.set_state(rec)
        self.k += 1
        return out


@pytest.fixture(scope="module")
def sequence(paper_design):
    return synthetic_inputs(paper_design, 1500, seed=4)


@pytest.mark.parametrize("word, bit", [("state.xi_roll[2]", 0), ("state.phase", 31),
                                       ("state.since_y", 3), ("output.status", 9)])
def test_a_single_flipped_bit_is_found(paper_design, sequence, word, bit):
    at = 700
    result = compare_sequences(sequence, [MILController(paper_design),
                                          BitFlip(paper_design, at, word, bit)])
    pair = result.pairs[0]
    assert not result.ok and pair.mismatched_words >= 1
    first = pair.first
    assert first.tick == at and first.word == word
    assert first.a_bits ^ first.b_bits == 1 << bit
    d = first.as_dict()
    assert d["a_hex"] == f"0x{first.a_bits:08x}" and d["b_hex"] != d["a_hex"]
    text = compare.format_report(result, paper_design.rates.ts_llc)
    assert f"tick {at}" in text and word in text and d["a_hex"] in text and d["b_hex"] in text
    if word.startswith("output"):
        assert pair.mismatched_ticks == 1        # an output flip does not propagate


def test_identical_implementations_agree(paper_design, sequence):
    result = compare_sequences(sequence, [MILController(paper_design), MILController(paper_design)])
    assert result.ok and result.mismatched_words == 0
    assert result.pairs[0].compared_words == sequence.size * len(WORD_NAMES)


def test_word_names_cover_output_and_state():
    from arva_es.codegen.layout import OUTPUT_FIELDS, STATE_FIELDS
    assert WORD_NAMES[0] == "output.thrust_n" and "state.sat[3]" == WORD_NAMES[-1]
    n_words = sum(f.count for f in OUTPUT_FIELDS) + sum(f.count for f in STATE_FIELDS)
    assert len(WORD_NAMES) == len(set(WORD_NAMES)) == n_words == 15 + 84


def test_needs_two_implementations(paper_design, sequence):
    with pytest.raises(ValueError):
        compare_sequences(sequence, [MILController(paper_design)])


@pytest.mark.slow
def test_closed_loop_60s_mil_sil_zero_mismatches(paper_design):
    require_tool("gcc", "the host C compiler builds the SIL library")
    require_module("cffi")
    from arva_es.host_sim.controllers.sil import SILController
    result = compare_closed_loop(paper_design, [MILController(paper_design),
                                                SILController(paper_design)], 60.0, seed=2)
    assert result.ticks == 60 * paper_design.rates.llc_hz
    assert result.pairs[0].mismatched_words == 0, result.pairs[0].as_dict()


@pytest.mark.slow
@pytest.mark.arm
def test_closed_loop_with_the_orbit_schedule_mil_sil_pil_zero_mismatches(schedule_design):
    """25 s with a schedule that settles on the first orbit (9.7 s): the settle, the shrinking
    alpha and the scheduled heading gain, in MIL, SIL and PIL, bit for bit."""
    require_tool("gcc", "the host C compiler builds the SIL library")
    require_tool("arm-none-eabi-gcc", "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi")
    require_module("cffi")
    require_module("unicorn")
    require_module("elftools")
    from arva_es.firmware.pil import PILController
    from arva_es.host_sim.controllers.sil import SILController
    es = schedule_design.es
    mil = MILController(schedule_design)
    start = schedule_design.geometry.plane_to_ned(schedule_design.geometry.p_star_plane + 1.0)
    result = compare_closed_loop(schedule_design, [mil, SILController(schedule_design),
                                                   PILController(schedule_design)], 25.0, seed=3,
                                 start_ned=start)
    assert result.ticks == 25 * schedule_design.rates.llc_hz
    for pair in result.pairs:
        assert pair.mismatched_words == 0, pair.as_dict()
    st = mil.state()
    assert st["settled"] == es.settle_orbits and st["alpha_u_prev"] == np.float32(es.alpha_near)
    alpha = float(st["alpha_u_prev"] - st["alpha_e"])     # the first wrap is at 4.8 s (phase 0 -> pi):
    assert abs(alpha - es.alpha_near) < 0.1 * es.alpha_near  # the ramp turned to alpha_near there


# --------------------------------------------------------------------------- command line

@pytest.fixture
def fast_design(monkeypatch, paper_design):
    """The CLI computes the design from the config; reuse the paper design computed once per test run."""
    from arva_es import design
    monkeypatch.setattr(design, "compute_design", lambda cfg: paper_design)


def _args(modes="mil,sil", duration="2", json=False):
    return ["compare", "--modes", modes, "--duration", duration] + (["--json"] if json else [])


@pytest.mark.parametrize("modes", ["mil", "mil,foo", "sil,sil", ""])
def test_cli_rejects_bad_modes(modes, capsys):
    assert cli.main(_args(modes=modes)) == 2
    assert "--modes" in capsys.readouterr().err


@pytest.mark.parametrize("duration", ["0", "-1", "nan", "inf", "1e9"])
def test_cli_rejects_bad_duration(duration, capsys):
    assert cli.main(_args(duration=duration)) == 2
    assert "--duration" in capsys.readouterr().err


def test_cli_says_clearly_when_pil_is_unavailable(monkeypatch, capsys):
    """Before any expensive work (no design, no build)."""
    import sys
    monkeypatch.setitem(sys.modules, "arva_es.firmware.pil", None)     # import fails
    assert cli.main(_args(modes="mil,pil")) == 2
    err = capsys.readouterr().err
    assert "pil" in err and "not available" in err


def test_cli_json_and_exit_codes(monkeypatch, capsys, fast_design):
    require_tool("gcc", "the host C compiler builds the SIL library")
    assert cli.main(_args(json=True)) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["ok"] and doc["ticks"] == 500 and doc["pairs"][0]["mismatched_words"] == 0
    real_make = compare._make

    def make(mode, design):
        if mode == "sil":
            return BitFlip(design, 123, "state.alpha_e", 5)
        return real_make(mode, design)
    monkeypatch.setattr(compare, "_make", make)
    assert cli.main(_args(modes="mil,sil", json=True)) == 1
    doc = json.loads(capsys.readouterr().out)
    first = doc["pairs"][0]["first_mismatch"]
    assert first["tick"] == 123 and first["word"] == "state.alpha_e"
    assert cli.main(_args(modes="mil,sil")) == 1
    out = capsys.readouterr().out
    assert "MISMATCH" in out and "tick 123" in out and "state.alpha_e" in out
