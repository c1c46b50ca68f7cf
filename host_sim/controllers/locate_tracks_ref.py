"""Numpy float32 reference of the localisation's tracks (several transmitters), written from
firmware/LOCATE.md, "Tracks".

One record with the bytes of ``arva_es_locate_tracks_t`` (codegen/locate.py): per slot a
receiver identifier and one fit, which is :class:`~.locate_ref.LocateReference` working on a
view of that slot's state, so a slot's fit is the single-transmitter unit operation for
operation.
"""

from __future__ import annotations

import numpy as np

from arva_es.codegen import locate as spec

from .locate_ref import IDLE, ONE, PUSH, STEP, THREE, LocateReference, axis_vectors, cbrtf, f32

INT32_MAX = 2 ** 31 - 1


class LocateTracksReference:
    """The tracks in numpy float32 (interface: ``init``, ``push``, ``step``, ``state``).

    Parameters
    ----------
    design : design.Design
        Sizes and constants (``locate.max_transmitters`` slots).
    """

    name = "mil"

    def __init__(self, design):
        self.dtype = spec.tracks_dtype(design.config)
        self.n = design.config.locate.max_transmitters
        self.t = np.zeros((), self.dtype)
        self.fits = [LocateReference(design, self.t["fit"][i:i + 1].reshape(())) for i in range(self.n)]
        self.k = self.fits[0].k
        self.init()

    def _est(self, i: int) -> np.ndarray:
        return self.t["est"][i:i + 1].reshape(())

    def init(self) -> None:
        t = self.t
        t["current"] = -1
        for i in range(self.n):
            self.fits[i].init()
            self._free(i)
        t["clock"], t["next"], t["merges"] = 0, 0, 0

    def state(self) -> np.ndarray:
        return self.t.copy()

    def _free(self, i: int) -> None:
        t = self.t
        t["used"][i], t["ident"][i], t["heard"][i], t["strikes"][i], t["have_est"][i] = 0, spec.NO_TRACK, 0, 0, 0
        f = t["fit"][i:i + 1].reshape(())       # the counters and flags only (LOCATE.md, "Tracks")
        for name in ("anchor_set", "ring_count", "ring_head", "ring_thinned", "arch_count",
                     "have_warm", "cycles"):
            f[name] = 0
        f["phase"] = IDLE
        self._est(i)[...] = np.zeros((), spec.ESTIMATE_DTYPE)
        if t["current"] == i:
            t["current"] = -1

    def _gated(self, i: int) -> bool:
        t = self.t
        return bool(t["used"][i] != 0 and t["have_est"][i] != 0
                    and t["est"][i]["radius_m"] <= self.k["MERGE_RADIUS"])

    def _explains(self, i: int, pp, y, w) -> bool:
        s = self.t["fit"][i]
        th = s["warm"]
        m, _, _ = axis_vectors(th[3], th[4])
        with np.errstate(all="ignore"):
            dx = (pp[0] - s["anchor"][0]) - th[0]
            dy = (pp[1] - s["anchor"][1]) - th[1]
            dz = (pp[2] - s["anchor"][2]) - th[2]
            r2 = (dx * dx + dy * dy) + dz * dz
            k = (dx * m[0] + dy * m[1]) + dz * m[2]
            g = ONE + THREE * (k * (k / r2))
            f = np.sqrt(r2) * (ONE / cbrtf(np.sqrt(g)))
            res = w * (th[5] * f - y)
            return bool(res * res <= self.k["GATE2"] * self.t["est"][i]["variance_factor"])

    def _explaining_slot(self, skip: int, unbound: bool, pp, y, w) -> int:
        for i in range(self.n):
            if (i != skip and (not unbound or self.t["ident"][i] == spec.NO_TRACK)
                    and self._gated(i) and self._explains(i, pp, y, w)):
                return i
        return -1

    def _open_slot(self, track: int) -> int:
        t = self.t
        pick = next((i for i in range(self.n) if t["used"][i] == 0), -1)
        if pick < 0:
            for i in range(self.n):
                if t["have_est"][i] == 0 and (pick < 0 or t["heard"][i] < t["heard"][pick]):
                    pick = i
        if pick >= 0:
            self._free(pick)
            t["used"][pick] = 1
            t["ident"][pick] = track
        return pick

    def _bind(self, i: int, track: int) -> None:
        t = self.t
        t["ident"][t["ident"] == track] = spec.NO_TRACK
        t["ident"][i] = track
        t["strikes"][i] = 0

    def push(self, pos_ned, field, track: int, flags: int) -> int:
        t, k = self.t, self.k
        if flags & spec.FLAG_OVERLAP:
            return PUSH["REJECTED_OVERLAP"]
        if track < 0:
            return PUSH["REJECTED_TRACK"]
        h = f32(field)
        pos = np.asarray(pos_ned, f32)
        unit = self.fits[0]
        rejected = unit.sample_check(pos, h)
        if rejected:
            return rejected
        pp = unit.to_plane(pos)
        y, w = unit.condition(h)
        extra = 0
        used = [i for i in range(self.n) if t["used"][i] != 0]
        slot = next((i for i in reversed(used) if t["ident"][i] == track), -1)
        if slot >= 0 and len(used) > 1 and self._gated(slot):
            if self._explains(slot, pp, y, w):
                t["strikes"][slot] = 0
            else:
                t["strikes"][slot] += 1
                if t["strikes"][slot] < k["GATE_STRIKES"]:
                    return PUSH["REJECTED_RESIDUAL"]
                t["strikes"][slot] = 0
                i = self._explaining_slot(slot, False, pp, y, w)
                if i >= 0:
                    t["ident"][slot] = spec.NO_TRACK
                    self._bind(i, track)
                    extra = PUSH["REBOUND"]
                    slot = i
        elif slot < 0:
            slot = self._explaining_slot(-1, True, pp, y, w)
            if slot < 0:
                slot = self._open_slot(track)
                if slot >= 0:
                    extra = PUSH["OPENED"]
                else:
                    slot = self._explaining_slot(-1, False, pp, y, w)
            if slot >= 0 and extra == 0:
                self._bind(slot, track)
                extra = PUSH["REBOUND"]
        if slot < 0:
            slot = self._open_slot(track)
            if slot < 0:
                return PUSH["REJECTED_FULL"]
            extra |= PUSH["OPENED"]
        if t["clock"] < INT32_MAX:
            t["clock"] += 1
        t["heard"][slot] = t["clock"]
        return self.fits[slot].store(pp, y, w) | extra

    def step(self) -> int:
        t, k = self.t, self.k
        if t["current"] < 0:
            j = int(t["next"]) if 0 <= t["next"] < self.n else 0
            for _ in range(self.n):
                f = t["fit"][j]
                found = t["used"][j] != 0 and f["ring_count"] + f["arch_count"] >= k["MIN_SAMPLES"]
                if found:
                    t["current"] = j
                j = j + 1 if j + 1 < self.n else 0
                if found:
                    break
            if t["current"] < 0:
                return STEP["WAITING"]
            t["next"] = j
        i = int(t["current"])
        bits = self.fits[i].step(self._est(i))
        if t["fit"][i]["phase"] == IDLE:
            t["current"] = -1
        if bits & STEP["PUBLISHED"]:
            t["have_est"][i] = 1
            bits |= self._merge_check(i)
        return bits

    def _merge_check(self, x: int) -> int:
        t, k = self.t, self.k
        ex = t["est"][x]
        if not ex["radius_m"] <= k["MERGE_RADIUS"]:
            return 0
        for j in range(self.n):
            ej = t["est"][j]
            if j != x and t["used"][j] != 0 and t["have_est"][j] != 0 and ej["radius_m"] <= k["MERGE_RADIUS"]:
                with np.errstate(all="ignore"):
                    dx = ex["dig_plane_m"][0] - ej["dig_plane_m"][0]
                    dy = ex["dig_plane_m"][1] - ej["dig_plane_m"][1]
                    dz = ex["depth_m"] - ej["depth_m"]
                    rs = ex["radius_m"] + ej["radius_m"]
                    ds = k["DEPTH_K"] * (ex["depth_sigma_m"] + ej["depth_sigma_m"])
                    same = dx * dx + dy * dy <= rs * rs and dz * dz <= ds * ds
                if same:
                    keep, lose = (j, x) if ej["radius_m"] < ex["radius_m"] else (x, j)
                    if t["heard"][lose] > t["heard"][keep]:
                        t["ident"][keep] = t["ident"][lose]
                        t["strikes"][keep] = 0
                    self._free(lose)
                    t["merges"] += 1
                    return STEP["MERGED"]
        return 0


__all__ = ["LocateTracksReference"]
