"""The generated PX4 module's topics read back from a ULog, or a named error saying why not.

The module logs the library's words of every tick (``arva_tick``: the input and output
structs of codegen/layout.py, field for field), the samples it handed to the localisation,
the localisation's fits and the mission phase (codegen/px4.py).  :func:`read_flight_log`
turns them into the numpy records the host builds use.  A file that is not a ULog, a ULog
cut inside a message, one whose messages do not follow each other (a corrupt section), or
one without ``arva_tick`` (another vehicle's log, or the logger was not given the module's
topic list) is a :class:`arva_es.errors.LogError`: one line, never a traceback.  A ULog cut
exactly between two messages is a shorter flight: nothing in the format marks its end.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from arva_es.codegen.px4 import TICK_FIELDS, TICK_TOPIC
from arva_es.errors import LogError
from arva_es.host_sim.controllers.protocol import INPUT_DTYPE, OUTPUT_DTYPE

#: The first seven bytes of every ULog file (magic and the fixed byte 0x12 0x35; the eighth
#: byte is the version).
ULOG_MAGIC = b"ULog\x01\x12\x35"
#: File header: magic, version, uint64 start time.
HEADER_BYTES = 16
#: Message types of the ULog format (PX4's ``ULogMessageType``): flag bits, format, info,
#: multiple info, parameter, default parameter, add/remove subscription, data, logging,
#: tagged logging, sync, dropout.
MESSAGE_TYPES = frozenset(b"BFIMPQARDLCSO")
#: The module's other topics the replay reads when they are there.
OPTIONAL_TOPICS = ("arva_locate_sample", "arva_dig_point", "arva_search_status")


@dataclass
class FlightLog:
    """The module's topics of one log (instance 0), in log order.

    Attributes
    ----------
    path : Path
    time_us : (n,) uint64
        ``arva_tick.timestamp`` of each tick.
    tick : (n,) uint32
        Ticks since the Search mode was entered (0: the state was reset before it).
    config_id : (n,) uint32
        First 32 bits of the config hash of the library that ran.
    inputs, outputs : (n,) INPUT_DTYPE / OUTPUT_DTYPE
        The words the library got and gave.
    topics : dict
        The optional topics present (name -> field name -> array, pyulog's flattening:
        ``position[0]`` ...).
    dropouts : int
        Logger dropouts (buffer overruns: data lost in the file).
    """

    path: Path
    time_us: np.ndarray
    tick: np.ndarray
    config_id: np.ndarray
    inputs: np.ndarray
    outputs: np.ndarray
    topics: dict
    dropouts: int


def check_framing(data: bytes, name: str) -> None:
    """Walk the ULog's messages from the header to the end of ``data``.

    Raises
    ------
    LogError
        Not a ULog header; a file cut inside the header; a message whose type is none of the format's (a corrupt section:
        the walk has left the message boundaries); the last message cut short (truncated).
    """
    if not data or data[:len(ULOG_MAGIC)] != ULOG_MAGIC[:len(data)]:
        raise LogError(f"{name} is not a ULog file (no ULog header)")
    if len(data) < HEADER_BYTES:
        raise LogError(f"{name} is truncated: {len(data)} bytes, inside the {HEADER_BYTES}-byte ULog header")
    pos, end = HEADER_BYTES, len(data)
    while pos < end:
        if end - pos < 3:
            raise LogError(f"{name} is truncated: {end - pos} byte(s) of a message header at byte {pos}")
        size, kind = struct.unpack_from("<HB", data, pos)
        if kind not in MESSAGE_TYPES:
            raise LogError(f"{name} is corrupt: no ULog message at byte {pos} (type byte 0x{kind:02x})")
        if pos + 3 + size > end:
            raise LogError(f"{name} is truncated: the message at byte {pos} needs {size + 3} bytes, "
                           f"{end - pos} are left")
        pos += 3 + size


def _parse(path: Path):
    """pyulog's reading of the module's topics; any failure of the parser is a LogError."""
    from pyulog import ULog

    try:
        return ULog(str(path), message_name_filter_list=[TICK_TOPIC, *OPTIONAL_TOPICS])
    except Exception as exc:      # a damaged file can raise anything inside the parser
        raise LogError(f"{path} cannot be parsed as a ULog ({type(exc).__name__}: {exc})") from None


def _records(path: Path, fields: dict, which: str, dtype: np.dtype, n: int) -> np.ndarray:
    """The ``which`` (input, output) records of arva_tick's ``in_``/``out_`` fields."""
    out = np.zeros(n, dtype)
    for f in (f for f in TICK_FIELDS if f.struct == which):
        names = [f.msg_name] if f.count == 1 else [f"{f.msg_name}[{i}]" for i in range(f.count)]
        missing = [k for k in names if k not in fields]
        if missing:
            raise LogError(f"{path}: {TICK_TOPIC} has no field {missing[0]}: logged by a module of "
                           "another library layout (regenerate it with this arva-es)")
        column = np.column_stack([fields[k] for k in names]) if f.count > 1 else fields[names[0]]
        want = dtype.fields[f.name][0].base
        if np.asarray(column).dtype.itemsize != want.itemsize or np.asarray(column).dtype.kind != want.kind:
            raise LogError(f"{path}: {TICK_TOPIC}.{names[0]} is {np.asarray(column).dtype}, "
                           f"the library's word is {want}")
        out[f.name] = column.reshape(out[f.name].shape)
    return out


def read_flight_log(path: str | Path) -> FlightLog:
    """Read the module's topics of a ULog file.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    FlightLog

    Raises
    ------
    LogError
        The file is not a ULog, is truncated inside a message or corrupt, or holds no
        ``arva_tick`` message (:func:`check_framing` and the messages say which).
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise LogError(f"{path} cannot be read ({exc.strerror or exc})") from None
    check_framing(data, str(path))
    ulog = _parse(path)
    if ulog.file_corruption:
        raise LogError(f"{path} is corrupt: pyulog skipped bytes to find the next message")
    found = {d.name: d.data for d in ulog.data_list if d.multi_id == 0}
    if TICK_TOPIC not in found:
        raise LogError(f"{path} has no {TICK_TOPIC} messages: not a flight of the arva-es module's "
                       "Search mode, or PX4's logger was not given the module's topics "
                       "(logging/logger_topics_replay.txt of the module folder)")
    t = found[TICK_TOPIC]
    for key in ("timestamp", "tick", "config_id"):
        if key not in t:
            raise LogError(f"{path}: {TICK_TOPIC} has no field {key}: logged by another module")
    n = len(t["timestamp"])
    return FlightLog(path=path, time_us=np.asarray(t["timestamp"], np.uint64),
                     tick=np.asarray(t["tick"], np.uint32), config_id=np.asarray(t["config_id"], np.uint32),
                     inputs=_records(path, t, "input", INPUT_DTYPE, n),
                     outputs=_records(path, t, "output", OUTPUT_DTYPE, n),
                     topics={k: v for k, v in found.items() if k in OPTIONAL_TOPICS},
                     dropouts=len(ulog.dropouts))
