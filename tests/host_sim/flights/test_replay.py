"""host_sim/flights/replay.py and ``arva-es replay``: a logged flight through the library again.

The logs hold the words of host flights of the generated library (SIL, closed loop with the
localisation) in the module's topics, written by ulog_helpers.py: a replay of an unchanged
log must find every word equal, and a word changed in the file, a tick missing or another
configuration must show as such.  The PX4 SITL check replays real PX4 logs the same way
(tools/px4_sitl.py).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from arva_es import cli
from arva_es.codegen.layout import MODE_DIG, status_mode
from arva_es.errors import InputError, LogError
from arva_es.host_sim.flights import replay
from arva_es.host_sim.flights.ulog import read_flight_log

from . import ulog_helpers as U


@pytest.fixture(scope="module")
def flight(paper_design):
    from arva_es.host_sim.loops.compiled_loop import simulate_compiled
    return simulate_compiled(paper_design, 30.0, locate=True)


@pytest.fixture
def data(paper_design, flight):
    """The module's topics of the flight (a fresh copy per test: tests change them)."""
    return U.flight_topics(paper_design, flight)


@pytest.fixture(scope="module")
def log_path(paper_design, flight, tmp_path_factory):
    path = tmp_path_factory.mktemp("replay") / "flight.ulg"
    U.write_ulog(path, U.module_topics(paper_design), U.flight_topics(paper_design, flight))
    return path


def test_an_unchanged_log_replays_with_every_word_equal(paper_design, log_path, flight):
    res = replay.replay_ticks(paper_design, read_flight_log(log_path))
    assert res.ok and res.mismatched_words == 0 and res.first is None
    assert res.compared_ticks == res.logged_ticks == flight.steps and res.unchecked_ticks == 0
    assert res.compared_words == flight.steps * len(replay.OUTPUT_WORDS)
    assert res.replayed.tobytes() == flight.outputs.tobytes()
    assert "0 mismatched words, every tick checked" in replay.format_replay(res)


@pytest.mark.parametrize("word, index", [("out_thrust_n", None), ("out_ref_plane_m", 1), ("out_status", None)])
def test_one_changed_bit_is_the_first_mismatch(paper_design, data, tmp_path, word, index):
    column = data["arva_tick"][word]
    bits = column.view(np.uint32)
    if index is None:
        bits[1234] ^= 1 << 3
    else:
        bits[1234, index] ^= 1 << 3
    U.write_ulog(tmp_path / "x.ulg", U.module_topics(paper_design), data)
    res = replay.replay_ticks(paper_design, read_flight_log(tmp_path / "x.ulg"))
    assert not res.ok and res.mismatched_words == 1 and res.mismatched_ticks == 1
    m = res.first
    name = word[len("out_"):] + ("" if index is None else f"[{index}]")
    assert (m.tick, m.word, m.logged ^ m.replayed) == (1234, name, 1 << 3)
    assert m.time_s == pytest.approx(1234 / paper_design.rates.llc_hz)
    text = replay.format_replay(res)
    assert f"output.{name}" in text and "tick 1234" in text and "FAILED" in text


def test_a_changed_input_changes_what_the_library_gives(paper_design, data, tmp_path):
    """The replay runs the logged inputs: a log whose input word is not what the library got
    shows up in the outputs (here the position, read by the low-level controller at once)."""
    data["arva_tick"]["in_pos_ned_m"][2000] += np.float32(0.5)
    U.write_ulog(tmp_path / "x.ulg", U.module_topics(paper_design), data)
    res = replay.replay_ticks(paper_design, read_flight_log(tmp_path / "x.ulg"))
    assert res.first is not None and res.first.tick == 2000 and res.mismatched_ticks >= 1


def test_a_lost_tick_leaves_the_rest_of_the_entry_unchecked(paper_design, data, tmp_path):
    """Without tick 3000 the state after it is unknown: those ticks are counted, not compared;
    a second entry into Search (tick 0 again) is compared from its reset."""
    ticks = data["arva_tick"]
    n = len(ticks)
    reentry = ticks[:500].copy()
    reentry["timestamp"] += np.uint64(60_000_000)
    data["arva_tick"] = np.concatenate([np.delete(ticks, 3000), reentry])
    U.write_ulog(tmp_path / "gap.ulg", U.module_topics(paper_design), data)
    log = read_flight_log(tmp_path / "gap.ulg")
    res = replay.replay_ticks(paper_design, log)
    assert res.entries == 2 and res.gaps == 1
    assert res.unchecked_ticks == n - 3001
    assert res.compared_ticks == 3000 + 500 and res.mismatched_words == 0
    assert not res.ok and "not checked" in replay.format_replay(res)


def test_a_log_starting_after_the_entry_is_not_compared(paper_design, data, tmp_path):
    data["arva_tick"] = data["arva_tick"][10:]
    U.write_ulog(tmp_path / "late.ulg", U.module_topics(paper_design), data)
    res = replay.replay_ticks(paper_design, read_flight_log(tmp_path / "late.ulg"))
    assert res.compared_ticks == 0 and res.unchecked_ticks == res.logged_ticks and not res.ok


def test_a_flight_profile_log_is_read_but_not_replayed(paper_design, data, tmp_path):
    """The flight profile logs one tick every TICK_LOG_MS: only the entry's tick follows a
    reset, every other one follows a lost tick; the report says to log every tick."""
    from arva_es.codegen.px4 import TICK_LOG_MS
    every = TICK_LOG_MS * paper_design.rates.llc_hz // 1000
    data["arva_tick"] = data["arva_tick"][::every]
    U.write_ulog(tmp_path / "flight.ulg", U.module_topics(paper_design), data)
    res = replay.replay_ticks(paper_design, read_flight_log(tmp_path / "flight.ulg"))
    assert res.compared_ticks == 1 and res.unchecked_ticks == res.logged_ticks - 1 and not res.ok
    assert res.mismatched_words == 0
    assert "logger_topics_replay.txt" in replay.format_replay(res)


def test_what_if_needs_the_logged_rate_and_samples(paper_design, data, tmp_path):
    from types import SimpleNamespace
    log = read_flight_log(_write(paper_design, data, tmp_path / "a.ulg"))
    faster = SimpleNamespace(rates=SimpleNamespace(llc_hz=2 * paper_design.rates.llc_hz),
                             config=SimpleNamespace(source="faster.toml"))
    with pytest.raises(InputError, match="open-loop replay needs the logged ticks"):
        replay.what_if(paper_design, faster, log)
    del data["arva_locate_sample"]
    log = read_flight_log(_write(paper_design, data, tmp_path / "b.ulg"))
    with pytest.raises(LogError, match="no arva_locate_sample"):
        replay.what_if(paper_design, paper_design, log)


def _write(design, data, path):
    U.write_ulog(path, U.module_topics(design), data)
    return path


def test_another_configuration_than_the_flown_one_is_refused(tuned_design, log_path):
    with pytest.raises(InputError, match="flown with config 0x"):
        replay.replay_ticks(tuned_design, read_flight_log(log_path))


def test_the_command_finds_the_flown_configuration(log_path, tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main(["replay", str(log_path), "--out", str(out), "--no-figure", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["ok"] and report["mismatched_words"] == 0 and report["config"].endswith("paper.toml")
    assert json.loads((out / "replay.json").read_text())["compared_ticks"] == report["compared_ticks"]
    assert not (out / "replay_figure.png").exists()


@pytest.mark.slow
def test_the_command_fails_on_a_mismatch(paper_design, data, tmp_path, capsys):
    data["arva_tick"]["out_thrust_n"][10] += np.float32(1.0)
    U.write_ulog(tmp_path / "x.ulg", U.module_topics(paper_design), data)
    assert cli.main(["replay", str(tmp_path / "x.ulg"), "--out", str(tmp_path / "o"), "--no-figure"]) == 1
    text = capsys.readouterr().out
    assert "1 of" in text and "first mismatch" in text and "output.thrust_n" in text


# ------------------------------------------------------------------ a whole mission (slow)


@pytest.fixture(scope="module")
def mission_log(paper_design, tmp_path_factory):
    """The paper scenario to past its DIG entry (102.8 s with the paper configuration)."""
    from arva_es.host_sim.loops.compiled_loop import simulate_compiled
    result = simulate_compiled(paper_design, 130.0, locate=True)
    assert np.any(status_mode(result.outputs["status"]) == MODE_DIG)
    path = tmp_path_factory.mktemp("mission") / "mission.ulg"
    U.write_ulog(path, U.module_topics(paper_design), U.flight_topics(paper_design, result))
    return path, result


@pytest.mark.slow
def test_a_looser_dig_threshold_would_have_dug_earlier(paper_design, mission_log, tmp_path):
    """--config with a larger DIG radius: the same fits (the localisation is unchanged), the
    first one confident enough earlier, and the ES in open loop enters DIG earlier than the
    flight did."""
    path, result = mission_log
    other = tmp_path / "loose.toml"
    other.write_text('extends = "paper"\n[mission]\ndig_radius_m = 1.0\ndig_release_radius_m = 1.5\n')
    from arva_es.design import compute_design, load_config
    w = replay.what_if(paper_design, compute_design(load_config(other)), read_flight_log(path))
    loc, mis = w["localisation"], w["mission"]
    assert loc["config"]["dig_plane_m"] == loc["flown_config"]["dig_plane_m"] and w["dig_point_moved_m"] == 0.0
    assert loc["config"]["confident_at_s"] < loc["flown_config"]["confident_at_s"]
    flown_dig = mis["logged"]["dig_at_s"]
    assert flown_dig == pytest.approx(float(np.flatnonzero(status_mode(result.outputs["status"]) == MODE_DIG)[0])
                                      / paper_design.rates.llc_hz)
    assert mis["config_open_loop"]["dig_at_s"] < flown_dig
    text = replay.format_what_if(w)
    assert "loose" in text and "DIG at" in text


@pytest.mark.slow
def test_a_localisation_setting_changes_the_fits(paper_design, mission_log, tmp_path):
    path, _ = mission_log
    other = tmp_path / "later.toml"
    other.write_text('extends = "paper"\n[locate]\nfit_min_samples = 40\n')
    from arva_es.design import compute_design, load_config
    w = replay.what_if(paper_design, compute_design(load_config(other)), read_flight_log(path))
    loc = w["localisation"]
    assert loc["config"]["fits"] < loc["flown_config"]["fits"]
    assert loc["logged"]["fits"] > 0


@pytest.mark.slow
def test_the_command_draws_the_mission_figure(mission_log, tmp_path, capsys):
    path, _ = mission_log
    other = tmp_path / "loose.toml"
    other.write_text('extends = "paper"\n[mission]\ndig_radius_m = 1.0\ndig_release_radius_m = 1.5\n')
    out = tmp_path / "out"
    assert cli.main(["replay", str(path), "--out", str(out), "--config", str(other)]) == 0
    text = capsys.readouterr().out
    assert "0 mismatched words" in text and "with loose" in text
    png = (out / "replay_figure.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 50_000
    report = json.loads((out / "replay.json").read_text())
    assert report["what_if"]["mission"]["config_open_loop"]["dig_at_s"] is not None
