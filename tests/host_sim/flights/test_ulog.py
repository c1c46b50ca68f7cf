"""host_sim/flights/ulog.py: the module's topics read back from a ULog, and every way a file
can fail to be one, as one named error.

The logs are written by tests/host_sim/flights/ulog_helpers.py (the ULog format from its
specification) around the words of a host flight of the generated library: synthetic
framing, real words.  pyulog, the reader the replay uses, reads them.
"""

from __future__ import annotations

import struct

import numpy as np
import numpy.lib.recfunctions  # noqa: F401 - repack_fields
import pytest

from arva_es import cli
from arva_es.errors import LogError
from arva_es.host_sim.flights.ulog import HEADER_BYTES, check_framing, read_flight_log

from . import ulog_helpers as U


@pytest.fixture(scope="module")
def flight(paper_design):
    from arva_es.host_sim.loops.compiled_loop import simulate_compiled
    return simulate_compiled(paper_design, 30.0, locate=True)


@pytest.fixture(scope="module")
def log_bytes(paper_design, flight, tmp_path_factory):
    path = tmp_path_factory.mktemp("ulog") / "flight.ulg"
    return path, U.write_ulog(path, U.module_topics(paper_design), U.flight_topics(paper_design, flight))


def _boundaries(data: bytes) -> list[int]:
    """Offsets where a message starts (and the end)."""
    pos, out = HEADER_BYTES, []
    while pos < len(data):
        out.append(pos)
        pos += 3 + struct.unpack_from("<H", data, pos)[0]
    return out + [len(data)]


def test_the_words_read_back_bit_for_bit(log_bytes, flight):
    log = read_flight_log(log_bytes[0])
    assert len(log.tick) == flight.steps and list(log.tick[:3]) == [0, 1, 2]
    assert log.inputs.tobytes() == flight.inputs.tobytes()
    assert log.outputs.tobytes() == flight.outputs.tobytes()
    assert set(log.topics) == {"arva_locate_sample", "arva_dig_point", "arva_search_status"}
    assert log.dropouts == 0


def test_a_nan_payload_survives_the_log(paper_design, flight, tmp_path):
    """The words are compared as bits: a NaN's payload must come back as it went in."""
    data = U.flight_topics(paper_design, flight)
    data["arva_tick"]["in_pos_ned_m"][7, 0] = np.uint32(0x7fc0beef).view(np.float32)
    U.write_ulog(tmp_path / "nan.ulg", U.module_topics(paper_design), data)
    log = read_flight_log(tmp_path / "nan.ulg")
    assert log.inputs["pos_ned_m"][7].view(np.uint32)[0] == 0x7fc0beef


@pytest.mark.parametrize("where", ["header", "flag bits", "format", "subscription", "first data",
                                   "middle data", "last data"])
def test_truncated_inside_a_message_is_a_named_error(log_bytes, where, tmp_path):
    path, data = log_bytes
    starts = _boundaries(data)
    kinds = [data[p + 2] for p in starts[:-1]]
    first = {k: starts[kinds.index(k)] for k in (ord("B"), ord("F"), ord("A"), ord("D"))}
    cut = {"header": 10, "flag bits": first[ord("B")] + 5, "format": first[ord("F")] + 20,
           "subscription": first[ord("A")] + 4, "first data": first[ord("D")] + 9,
           "middle data": starts[len(starts) // 2] + 1, "last data": len(data) - 1}[where]
    assert cut not in starts
    bad = tmp_path / "cut.ulg"
    bad.write_bytes(data[:cut])
    with pytest.raises(LogError, match="inside the 16-byte ULog header" if where == "header" else "truncated"):
        read_flight_log(bad)


def test_cut_between_messages_is_a_shorter_flight(log_bytes, tmp_path):
    """Nothing in the format marks a log's end: a cut on a message boundary reads as a log
    that ends there (the ticks it holds still replay)."""
    path, data = log_bytes
    starts = _boundaries(data)
    cut = starts[len(starts) // 2]
    short = tmp_path / "short.ulg"
    short.write_bytes(data[:cut])
    log = read_flight_log(short)
    assert 0 < len(log.tick) < len(read_flight_log(path).tick)
    assert list(log.tick) == list(range(len(log.tick)))


def test_a_broken_message_boundary_is_corrupt(log_bytes, tmp_path):
    path, data = log_bytes
    starts = _boundaries(data)
    p = starts[len(starts) // 3]
    bad = bytearray(data)
    bad[p + 2] = 0x00                                  # no ULog message type
    (tmp_path / "bad.ulg").write_bytes(bytes(bad))
    with pytest.raises(LogError, match="corrupt"):
        read_flight_log(tmp_path / "bad.ulg")


def test_another_vehicles_log_names_the_missing_topic(tmp_path):
    status = U.Topic("vehicle_status", [("uint64", "timestamp", 1), ("uint8", "nav_state", 1),
                                        ("uint8", "arming_state", 1)])
    recs = status.records(50)
    recs["timestamp"], recs["nav_state"], recs["arming_state"] = 1000 * np.arange(50), 4, 2
    U.write_ulog(tmp_path / "other.ulg", [status], {"vehicle_status": recs})
    with pytest.raises(LogError, match="no arva_tick messages"):
        read_flight_log(tmp_path / "other.ulg")


def test_a_tick_message_of_another_layout_is_refused(paper_design, flight, tmp_path):
    topics = U.module_topics(paper_design)
    topics[0] = U.Topic("arva_tick", [f for f in topics[0].fields if f[1] != "out_status"])
    data = U.flight_topics(paper_design, flight)
    data["arva_tick"] = np.lib.recfunctions.repack_fields(data["arva_tick"][list(topics[0].dtype.names)])
    U.write_ulog(tmp_path / "old.ulg", topics, data)
    with pytest.raises(LogError, match="no field out_status"):
        read_flight_log(tmp_path / "old.ulg")


@pytest.mark.parametrize("content", [b"", b"hello, this is not a log\n", b"ULog\x02\x12\x35\x01" + bytes(8), bytes(64)])
def test_not_a_ulog(tmp_path, content):
    (tmp_path / "x.ulg").write_bytes(content)
    with pytest.raises(LogError, match="not a ULog file"):
        check_framing(content, "x.ulg")
    with pytest.raises(LogError, match="not a ULog file"):
        read_flight_log(tmp_path / "x.ulg")


@pytest.mark.parametrize("make", ["missing", "text", "truncated", "foreign"])
def test_the_command_gives_one_named_line_and_exit_2(log_bytes, tmp_path, capsys, make):
    path, data = log_bytes
    target = tmp_path / "log.ulg"
    if make == "text":
        target.write_text("not a log\n")
    elif make == "truncated":
        target.write_bytes(data[:len(data) // 2 + 1] if (len(data) // 2 + 1) not in _boundaries(data)
                           else data[:len(data) // 2 + 2])
    elif make == "foreign":
        baro = U.Topic("sensor_baro", [("uint64", "timestamp", 1), ("float32", "pressure", 1)])
        recs = baro.records(10)
        recs["timestamp"], recs["pressure"] = np.arange(10), 1e5
        U.write_ulog(target, [baro], {"sensor_baro": recs})
    out = tmp_path / "out"
    assert cli.main(["replay", str(target), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("arva-es replay: LogError: "), err
    assert "Traceback" not in err[0] and not out.exists()
