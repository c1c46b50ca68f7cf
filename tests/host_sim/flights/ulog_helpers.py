"""A minimal ULog writer for the replay tests, from the format's specification (PX4's
``docs/en/dev_log/ulog_file_format.md``): file header, flag bits, one format message per
topic (its fields from the generated ``.msg`` file, in the order PX4's generator lays them
out: by size, largest first), the subscriptions and the data messages in time order.

What it writes is synthetic framing around real words: the tests fill ``arva_tick`` with the
inputs and outputs of a host flight of the generated library (SIL), the samples with the
ones that flight's controller accepted, the fits with its localisation's.
"""

from __future__ import annotations

import re
import struct

import numpy as np

#: uORB type -> (ULog type, struct code, bytes).
TYPES = {"float32": ("float", "f", 4), "float64": ("double", "d", 8), "uint64": ("uint64_t", "Q", 8),
         "int64": ("int64_t", "q", 8), "uint32": ("uint32_t", "I", 4), "int32": ("int32_t", "i", 4),
         "uint16": ("uint16_t", "H", 2), "int16": ("int16_t", "h", 2), "uint8": ("uint8_t", "B", 1),
         "int8": ("int8_t", "b", 1), "bool": ("bool", "?", 1)}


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
    rest = sorted((f for f in fields if f[1] != "timestamp"), key=lambda f: -TYPES[f[0]][2])
    return first + rest


class Topic:
    """One topic of the log: its name, fields and struct packing (float32 words packed as
    their bits, so that every bit, NaN payloads too, is the one given)."""

    def __init__(self, name: str, fields):
        self.name, self.fields = name, list(fields)
        codes = "".join(f"{n}{'I' if t == 'float32' else TYPES[t][1]}" for t, _, n in self.fields)
        self.pack = struct.Struct("<" + codes)

    def format_message(self) -> bytes:
        body = ";".join(f"{TYPES[t][0]}{'' if n == 1 else f'[{n}]'} {name}" for t, name, n in self.fields)
        return f"{self.name}:{body};".encode()

    def payload(self, row: dict) -> bytes:
        out = []
        for t, name, n in self.fields:
            values = np.asarray(row.get(name, 0)).reshape(-1)
            if len(values) != n:
                raise ValueError(f"{self.name}.{name}: {len(values)} values, {n} expected")
            for v in values:
                if t == "float32":
                    out.append(int(np.asarray(v, np.float32).view(np.uint32)))
                elif t == "bool":
                    out.append(bool(v))
                elif t == "float64":
                    out.append(float(v))
                else:
                    out.append(int(v))
        return self.pack.pack(*out)


def message(kind: bytes, body: bytes) -> bytes:
    return struct.pack("<HB", len(body), kind[0]) + body


def write_ulog(path, topics: list[Topic], rows: list[tuple[int, int, dict]], start_us: int = 0) -> bytes:
    """Write a ULog: ``rows`` are (timestamp, topic index, field values); returns the bytes."""
    out = bytearray(b"ULog\x01\x12\x35\x01" + struct.pack("<Q", start_us))
    out += message(b"B", bytes(16) + bytes(24))                  # flag bits: none, no appended data
    for t in topics:
        out += message(b"F", t.format_message())
    for i, t in enumerate(topics):
        out += message(b"A", struct.pack("<BH", 0, i) + t.name.encode())
    for stamp, i, row in sorted(rows, key=lambda r: r[0]):
        out += message(b"D", struct.pack("<H", i) + topics[i].payload({**row, "timestamp": stamp}))
    data = bytes(out)
    with open(path, "wb") as fh:
        fh.write(data)
    return data


#: The module's topics a flight log holds, in subscription order.
MODULE_TOPICS = (("arva_tick", "ArvaTick.msg"), ("arva_locate_sample", "ArvaLocateSample.msg"),
                 ("arva_dig_point", "ArvaDigPoint.msg"), ("arva_search_status", "ArvaSearchStatus.msg"))


def module_topics(design) -> list[Topic]:
    """The topics of the generated module's messages (their fields from the .msg files)."""
    from arva_es.codegen import px4
    files = px4.render_module(design)
    return [Topic(name, msg_fields(files[f"msg/{msg}"])) for name, msg in MODULE_TOPICS]


def flight_rows(design, result, entry_us: int = 20_000_000, flight: int = 1) -> list[tuple[int, int, dict]]:
    """The module's messages of a host flight (a SimResult flown with the localisation), as the
    module publishes them: a tick's words every tick from the entry, each accepted sample, each
    fit, the status on every ES step."""
    from arva_es.codegen.layout import STATUS_ARVA_ACCEPTED, STATUS_ES_RAN
    from arva_es.codegen.px4 import TICK_FIELDS, config_id

    tick_us = 1_000_000 // design.rates.llc_hz
    cid = config_id(design)
    rows = []
    seq = 0
    for k in range(result.steps):
        inp, out = result.inputs[k], result.outputs[k]
        stamp = entry_us + k * tick_us
        words = {f.msg_name: (inp if f.struct == "input" else out)[f.name] for f in TICK_FIELDS}
        rows.append((stamp, 0, {"config_id": cid, "tick": k, **words}))
        if int(out["status"]) & STATUS_ARVA_ACCEPTED:
            seq += 1
            rows.append((stamp, 1, {"timestamp_sample": stamp, "sequence": seq, "flight": flight,
                                    "position": inp["pos_ned_m"], "field_strength": inp["field_strength"]}))
        if int(out["status"]) & STATUS_ES_RAN:
            rows.append((stamp, 3, {"phase": 1 + ((int(out["status"]) >> 8) & 3), "status": out["status"],
                                    "reference": out["ref_ned_m"], "reference_plane": out["ref_plane_m"],
                                    "dig_target_plane": out["dig_plane_m"], "dig_input": int(inp["dig_valid"])}))
    track = result.extra.get("locate")
    for t, e in zip(track.time_s if track is not None else [], track.estimates if track is not None else []):
        stamp = entry_us + int(round(t * 1e6))
        rows.append((stamp, 2, {"timestamp_fit": stamp, "valid": True, "cycle": e["cycle"],
                                "samples": e["samples"], "flight": flight, "transmitter": e["transmitter_ned_m"],
                                "dig_point": e["dig_ned_m"], "dig_plane": e["dig_plane_m"], "depth": e["depth_m"],
                                "confidence_radius": e["radius_m"]}))
    return rows
