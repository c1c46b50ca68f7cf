"""A minimal ULog writer for the replay tests, from the format's specification (PX4's
``docs/en/dev_log/ulog_file_format.md``): file header, flag bits, one format message per
topic (its fields from the generated ``.msg`` file, in the order PX4's generator lays them
out: timestamp first, then by size, largest first), the subscriptions and the data messages
in time order.

What it writes is synthetic framing around real words: :func:`flight_topics` fills
``arva_tick`` with the inputs and outputs of a host flight of the generated library (SIL),
the samples with the ones that flight's controller accepted, the fits with its
localisation's, the status with its ES steps.
"""

from __future__ import annotations

import re
import struct

import numpy as np

#: uORB type -> (ULog type, numpy type).
TYPES = {"float32": ("float", "<f4"), "float64": ("double", "<f8"), "uint64": ("uint64_t", "<u8"),
         "int64": ("int64_t", "<i8"), "uint32": ("uint32_t", "<u4"), "int32": ("int32_t", "<i4"),
         "uint16": ("uint16_t", "<u2"), "int16": ("int16_t", "<i2"), "uint8": ("uint8_t", "u1"),
         "int8": ("int8_t", "i1"), "bool": ("bool", "u1")}


def msg_fields(text: str) -> list[tuple[str, str, int]]:
    """(uORB type, name, count) of a .msg file's fields (constants and comments skipped), in
    the generator's order: timestamp first, then by element size, largest first (stable)."""
    fields = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line or "=" in line:
            continue
        kind, name = line.split()[:2]
        m = re.fullmatch(r"(\w+)(?:\[(\d+)\])?", kind)
        fields.append((m.group(1), name, int(m.group(2) or 1)))
    first = [f for f in fields if f[1] == "timestamp"]
    rest = sorted((f for f in fields if f[1] != "timestamp"), key=lambda f: -np.dtype(TYPES[f[0]][1]).itemsize)
    return first + rest


class Topic:
    """One topic of the log: its name, fields and the packed numpy record of its payload
    (numpy copies the words' bytes, so every bit, NaN payloads too, is the one given)."""

    def __init__(self, name: str, fields):
        self.name, self.fields = name, list(fields)
        self.dtype = np.dtype([(n, TYPES[t][1]) if c == 1 else (n, TYPES[t][1], (c,)) for t, n, c in self.fields])

    def format_message(self) -> bytes:
        body = ";".join(f"{TYPES[t][0]}{'' if n == 1 else f'[{n}]'} {name}" for t, name, n in self.fields)
        return f"{self.name}:{body};".encode()

    def records(self, n: int) -> np.ndarray:
        return np.zeros(n, self.dtype)


def message(kind: bytes, body: bytes) -> bytes:
    return struct.pack("<HB", len(body), kind[0]) + body


def write_ulog(path, topics: list[Topic], data: dict[str, np.ndarray], start_us: int = 0) -> bytes:
    """Write a ULog of ``data`` (topic name -> records of its Topic's dtype, ``timestamp``
    filled); messages in time order, ties in topic order; returns the bytes."""
    out = bytearray(b"ULog\x01\x12\x35\x01" + struct.pack("<Q", start_us))
    out += message(b"B", bytes(16) + bytes(24))                  # flag bits: none, no appended data
    for t in topics:
        out += message(b"F", t.format_message())
    for i, t in enumerate(topics):
        out += message(b"A", struct.pack("<BH", 0, i) + t.name.encode())
    blobs, keys = [], []
    for i, t in enumerate(topics):
        recs = np.asarray(data.get(t.name, t.records(0)), t.dtype)
        framed = np.zeros(len(recs), np.dtype([("size", "<u2"), ("kind", "u1"), ("id", "<u2"), ("payload", t.dtype)]))
        framed["size"], framed["kind"], framed["id"], framed["payload"] = 2 + t.dtype.itemsize, ord("D"), i, recs
        blobs.append(framed.view(np.uint8).reshape(len(recs), framed.dtype.itemsize))
        keys += [(int(ts), i, k) for k, ts in enumerate(recs["timestamp"])]
    for _, i, k in sorted(keys):
        out += blobs[i][k].tobytes()
    data_bytes = bytes(out)
    with open(path, "wb") as fh:
        fh.write(data_bytes)
    return data_bytes


#: The module's topics a flight log holds, in subscription order.
MODULE_TOPICS = (("arva_tick", "ArvaTick.msg"), ("arva_locate_sample", "ArvaLocateSample.msg"),
                 ("arva_dig_point", "ArvaDigPoint.msg"), ("arva_search_status", "ArvaSearchStatus.msg"))


def module_topics(design) -> list[Topic]:
    """The topics of the generated module's messages (their fields from the .msg files)."""
    from arva_es.codegen import px4
    files = px4.render_module(design)
    return [Topic(name, msg_fields(files[f"msg/{msg}"])) for name, msg in MODULE_TOPICS]


def flight_topics(design, result, entry_us: int = 20_000_000, flight: int = 1) -> dict[str, np.ndarray]:
    """The module's messages of a host flight (a SimResult flown with the localisation), as the
    module publishes them: a tick's words every tick from the entry, each accepted sample,
    each fit, the status on every ES step."""
    from arva_es.codegen.layout import STATUS_ARVA_ACCEPTED, STATUS_ES_RAN, status_mode
    from arva_es.codegen.px4 import TICK_FIELDS, config_id

    topics = {t.name: t for t in module_topics(design)}
    n = result.steps
    stamp = entry_us + np.arange(n, dtype=np.uint64) * np.uint64(1_000_000 // design.rates.llc_hz)
    inp, out = result.inputs, result.outputs
    tick = topics["arva_tick"].records(n)
    tick["timestamp"], tick["config_id"], tick["tick"] = stamp, config_id(design), np.arange(n)
    for f in TICK_FIELDS:
        tick[f.msg_name] = (inp if f.struct == "input" else out)[f.name]
    status = out["status"].astype(np.int64)
    acc = np.flatnonzero(status & STATUS_ARVA_ACCEPTED)
    sample = topics["arva_locate_sample"].records(len(acc))
    sample["timestamp"] = sample["timestamp_sample"] = stamp[acc]
    sample["sequence"], sample["flight"] = np.arange(1, len(acc) + 1), flight
    sample["position"], sample["field_strength"] = inp["pos_ned_m"][acc], inp["field_strength"][acc]
    es = np.flatnonzero(status & STATUS_ES_RAN)
    st = topics["arva_search_status"].records(len(es))
    st["timestamp"], st["phase"], st["status"] = stamp[es], 1 + status_mode(status[es]), out["status"][es]
    st["reference"], st["reference_plane"] = out["ref_ned_m"][es], out["ref_plane_m"][es]
    st["dig_target_plane"], st["dig_input"] = out["dig_plane_m"][es], inp["dig_valid"][es]
    track = result.extra.get("locate")
    m = 0 if track is None else len(track.estimates)
    dig = topics["arva_dig_point"].records(m)
    if m:
        e = track.estimates
        dig["timestamp"] = dig["timestamp_fit"] = entry_us + np.round(track.time_s * 1e6).astype(np.uint64)
        dig["valid"], dig["cycle"], dig["samples"], dig["flight"] = 1, e["cycle"], e["samples"], flight
        dig["transmitter"], dig["dig_point"], dig["dig_plane"] = e["transmitter_ned_m"], e["dig_ned_m"], e["dig_plane_m"]
        dig["depth"], dig["confidence_radius"] = e["depth_m"], e["radius_m"]
    return {"arva_tick": tick, "arva_locate_sample": sample, "arva_dig_point": dig, "arva_search_status": st}
