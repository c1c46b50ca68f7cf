"""Numpy float32 reference of the localisation unit, written from firmware/LOCATE.md.

Every operation is one binary32 numpy operation in the order the specification gives, on a
state record whose bytes equal ``arva_es_locate_state_t`` (codegen/locate.py), so that the
reference, the host build and the Cortex-M4F build can be compared word for word.  The
per-sample part of a pass is evaluated for a whole slice at once (elementwise binary32
operations are the same in any order of the samples); the running sums and the Givens
rotations are sequential, as in the C.
"""

from __future__ import annotations

import numpy as np

from arva_es.codegen import locate as spec
from arva_es.codegen import mathlib

from .float32 import cbrtf, cosf, sinf, wrap_pi

f32 = np.float32
NP = spec.N_PARAMS
ZERO, HALF, ONE, THREE = f32(0.0), f32(0.5), f32(1.0), f32(3.0)
PUSH = {k: 1 << b for k, b in spec.PUSH_BITS.items()}
STEP = {k: 1 << b for k, b in spec.STEP_BITS.items()}
IDLE, PASS = spec.PHASES["IDLE"], spec.PHASES["PASS"]
_EXP_MASK = np.uint32(0x7F800000)


def isfinite32(x) -> bool:
    return (np.asarray(x, f32).view(np.uint32) & _EXP_MASK) != _EXP_MASK


def cbrtf_vec(x: np.ndarray) -> np.ndarray:
    """Elementwise the library's cube root (CONTROLLER.md, "Cube root") on a float32 array."""
    x = np.asarray(x, f32)
    with np.errstate(all="ignore"):
        y = (x.view(np.uint32) // np.uint32(3) + np.uint32(mathlib.CBRT_MAGIC)).view(f32)
        for _ in range(mathlib.CBRT_HALLEY_STEPS):
            t = (y * y) * y
            y = (y * ((x + x) + t)) / ((x + t) + t)
        return y + (x / (y * y) - y) * f32(mathlib.ONE_THIRD)


def axis_vectors(az, el):
    """``m``, ``dm/daz``, ``dm/del`` of the axis at (az, el)."""
    ca, sa, ce, se = cosf(az), sinf(az), cosf(el), sinf(el)
    m = np.array([ce * ca, ce * sa, se], f32)
    ma = np.array([-(ce * sa), ce * ca, ZERO], f32)
    me = np.array([-(se * ca), -(se * sa), ce], f32)
    return m, ma, me


_ROT = {n: f32(spec.LM[f"ROT_{n}"][0]) for n in ("SUM_MIN", "SUM_MAX", "UP", "DOWN")}


def givens(a: np.float32, b: np.float32) -> tuple[np.float32, np.float32, np.float32]:
    """``(r, c, s)`` of the rotation of (a, b) as the C's givens: the plain formula inside
    [ROT_SUM_MIN, ROT_SUM_MAX], else on ``a``, ``b`` scaled by a power of two and r scaled back."""
    with np.errstate(all="ignore"):
        s2 = a * a + b * b
        if s2 >= _ROT["SUM_MIN"] and s2 <= _ROT["SUM_MAX"]:
            rr = np.sqrt(s2)
            return rr, a / rr, b / rr
        up, down = (_ROT["UP"], _ROT["DOWN"]) if s2 < _ROT["SUM_MIN"] else (_ROT["DOWN"], _ROT["UP"])
        a_s, b_s = a * up, b * up
        rs = np.sqrt(a_s * a_s + b_s * b_s)
        return rs * down, a_s / rs, b_s / rs


def givens_row(r: np.ndarray, z: np.ndarray, v: np.ndarray, j0: int) -> None:
    """Rotate row ``v`` (6 Jacobian entries, residual) into R (6 x 6 view) and z, in place."""
    for j in range(j0, NP):
        b = v[j]
        if b > ZERO or b < ZERO:  # as the C: no float ==, a NaN b skips the rotation
            r[j, j], c, sn = givens(r[j, j], b)
            t = r[j, j + 1:].copy()
            vk = v[j + 1:NP].copy()
            r[j, j + 1:] = c * t + sn * vk
            v[j + 1:NP] = c * vk - sn * t
            t = z[j]
            z[j] = c * t + sn * v[NP]
            v[NP] = c * v[NP] - sn * t


class LocateReference:
    """The localisation unit in numpy float32.

    Parameters
    ----------
    design : design.Design
        Sizes and constants (the same values codegen prints into arva_es_locate.h).
    """

    name = "mil"

    def __init__(self, design, state: np.ndarray | None = None):
        self.k = {c.name[len("LOCATE_"):]: (f32(c.value) if c.kind == "real" else int(c.value))
                  for c in spec.constants(design)}
        self.dtype = spec.state_dtype(design.config)
        # a 0-d view into a tracks record (one slot's fit), or a record of its own
        self.s = np.zeros((), self.dtype) if state is None else state
        k = self.k
        self.rp = np.array([[k[f"R_P_{i}_{j}"] for j in range(3)] for i in range(3)], f32)
        self.op = np.array([k[f"O_P_{i}"] for i in range(3)], f32)
        self.depths = [k[f"DEPTH_{i}"] for i in range(k["N_DEPTHS"])]
        self.axes = [(k[f"AXIS_AZ_{i}"], k[f"AXIS_EL_{i}"]) for i in range(len(spec.START_AXES))]

    # ------------------------------------------------------------------ interface

    def init(self) -> None:
        self.s[...] = np.zeros((), self.dtype)

    def state(self) -> np.ndarray:
        return self.s.copy()

    def push(self, pos_ned, field) -> int:
        h = f32(field)
        pos = np.asarray(pos_ned, f32)
        rejected = self.sample_check(pos, h)
        if rejected:
            return rejected
        return self.store(self.to_plane(pos), *self.condition(h))

    def sample_check(self, pos, h) -> int:
        """REJECTED_FIELD or REJECTED_POSITION if the sample is not used, else 0."""
        k = self.k
        if not (h >= k["MIN_FIELD"] and h <= k["MAX_FIELD"]):
            return PUSH["REJECTED_FIELD"]
        for x in pos:
            if not (x >= -k["POS_LIMIT"] and x <= k["POS_LIMIT"]):
                return PUSH["REJECTED_POSITION"]
        return 0

    def to_plane(self, pos) -> np.ndarray:
        d = pos - self.op
        rp = self.rp
        return np.array([(rp[0, j] * d[0] + rp[1, j] * d[1]) + rp[2, j] * d[2] for j in range(3)], f32)

    def condition(self, h):
        """``(y, w)``: the conditioned sample and its weight."""
        k = self.k
        y = ONE / cbrtf(h)
        qn = k["FIELD_NOISE"] / h
        e = y * np.sqrt(qn * qn + k["REL2"])
        return y, THREE / np.sqrt(e * e + k["POS_VAR9"])

    def store(self, pp, y, w) -> int:
        """Store a valid sample: anchor, thinning, ring, archive; the push bits."""
        s, k = self.s, self.k
        if s["anchor_set"] == 0:
            s["anchor"][:] = pp
            s["anchor_set"] = 1
        p = pp - s["anchor"]
        bits = PUSH["ACCEPTED"]
        if s["ring_count"] > 0:
            dx, dy, dz = p - s["ring_last"]
            if (dx * dx + dy * dy) + dz * dz < k["RING_SPACING2"] and s["ring_thinned"] + 1 < k["RING_HOLD"]:
                s["ring_thinned"] += 1
                return bits | PUSH["THINNED"]
        s["ring_thinned"] = 0
        s["ring_last"][:] = p
        nr = k["RECENT"]
        if s["ring_count"] < nr:
            i = int(s["ring_count"])
            s["ring_count"] += 1
        else:
            i = int(s["ring_head"])
            bits |= self._archive_offer(s["ring_p"][3 * i:3 * i + 3].copy(), s["ring_y"][i],
                                        s["ring_w"][i])
            s["ring_head"] = i + 1 if i + 1 < nr else 0
        s["ring_p"][3 * i:3 * i + 3] = p
        s["ring_y"][i] = y
        s["ring_w"][i] = w
        return bits

    def step(self, estimate: np.ndarray) -> int:
        """One work call; ``estimate`` (0-d ESTIMATE_DTYPE) is written when PUBLISHED."""
        s, k = self.s, self.k
        if s["phase"] == IDLE:
            if s["ring_count"] + s["arch_count"] < k["MIN_SAMPLES"]:
                return STEP["WAITING"]
            return self._begin_cycle()
        self._pass_rows()
        if s["row"] < s["n_fit"]:
            return STEP["ROWS"]
        converged = False
        if isfinite32(s["cand_cost"]) and (s["have_acc"] == 0 or s["cand_cost"] < s["cost"]):
            converged = bool(s["have_acc"] != 0 and
                             s["cost"] - s["cand_cost"] <= k["CONVERGED_REL"] * s["cand_cost"])
            s["theta"][:] = s["cand"]
            s["rmat"][:] = s["cand_rmat"]
            s["rz"][:] = s["cand_rz"]
            s["cost"] = s["cand_cost"]
            s["have_acc"] = 1
            lam = s["lam"] * k["LAMBDA_DOWN"]
            s["lam"] = k["LAMBDA_MIN"] if lam < k["LAMBDA_MIN"] else lam
        else:
            s["lam"] = s["lam"] * k["LAMBDA_UP"]
        s["iter"] += 1
        if (s["have_acc"] == 0 or converged or s["iter"] >= k["MAX_ITER"]
                or s["lam"] > k["LAMBDA_MAX"]):
            return STEP["ITERATION"] | self._end_start(estimate)
        self._lm_step()
        return STEP["ITERATION"]

    # ------------------------------------------------------------------ internals

    def _archive_offer(self, p, y, w) -> int:
        s, k = self.s, self.k
        n = int(s["arch_count"])
        ap = s["arch_p"]
        for i in range(n):
            dx = ap[3 * i] - p[0]
            dy = ap[3 * i + 1] - p[1]
            dz = ap[3 * i + 2] - p[2]
            if (dx * dx + dy * dy) + dz * dz < k["SPACING2"]:
                return 0
        if n < k["ARCHIVE"]:
            i = n
            s["arch_count"] = n + 1
        else:
            ay = s["arch_y"]
            i = 0
            for j in range(1, k["ARCHIVE"]):
                if ay[j] > ay[i]:
                    i = j
            if not (y < ay[i]):
                return 0
        ap[3 * i:3 * i + 3] = p
        s["arch_y"][i] = y
        s["arch_w"][i] = w
        return PUSH["ARCHIVED"]

    def _clear_candidate(self) -> None:
        s = self.s
        s["row"] = 0
        s["cand_cost"] = ZERO
        s["cand_rmat"][:] = ZERO
        s["cand_rz"][:] = ZERO

    def _begin_start(self, st: int) -> None:
        s = self.s
        s["start"] = st
        if st == 0:
            s["cand"][:] = s["warm"]
        else:
            depth = self.depths[(st - 1) // len(self.axes)]
            az, el = self.axes[(st - 1) % len(self.axes)]
            seed = s["seed"]
            mz = sinf(el)
            g = ONE + THREE * (mz * mz)
            f = depth * (ONE / cbrtf(np.sqrt(g)))
            s["cand"][:] = [seed[0], seed[1], seed[2] + depth, az, el, seed[3] / f]
        s["mirrored"] = 0
        self._restart_iteration()

    def _restart_iteration(self) -> None:
        s = self.s
        s["iter"] = 0
        s["have_acc"] = 0
        s["lam"] = self.k["LAMBDA_START"]
        s["cost"] = ZERO
        self._clear_candidate()

    def _begin_cycle(self) -> int:
        s = self.s
        nr, na = int(s["ring_count"]), int(s["arch_count"])
        n = nr + na
        s["fit_p"][:3 * nr] = s["ring_p"][:3 * nr]
        s["fit_p"][3 * nr:3 * n] = s["arch_p"][:3 * na]
        s["fit_y"][:nr] = s["ring_y"][:nr]
        s["fit_y"][nr:n] = s["arch_y"][:na]
        s["fit_w"][:nr] = s["ring_w"][:nr]
        s["fit_w"][nr:n] = s["arch_w"][:na]
        s["n_fit"] = n
        best = int(np.argmin(s["fit_y"][:n]))          # first minimum, as the strict < in C
        s["seed"][:3] = s["fit_p"][3 * best:3 * best + 3]
        s["seed"][3] = s["fit_y"][best]
        s["start_ok"][:] = 0
        s["have_best"] = 0
        s["best_cost"] = ZERO
        s["phase"] = PASS
        self._begin_start(0 if s["have_warm"] != 0 else 1)
        return STEP["CYCLE_STARTED"]

    def _pass_rows(self) -> None:
        s = self.s
        th = s["cand"].copy()
        lo = int(s["row"])
        hi = min(lo + self.k["ROWS_PER_STEP"], int(s["n_fit"]))
        m, ma, me = axis_vectors(th[3], th[4])
        p = s["fit_p"][3 * lo:3 * hi].reshape(-1, 3)
        w, yv = s["fit_w"][lo:hi], s["fit_y"][lo:hi]
        with np.errstate(all="ignore"):
            dx, dy, dz = p[:, 0] - th[0], p[:, 1] - th[1], p[:, 2] - th[2]
            r2 = (dx * dx + dy * dy) + dz * dz
            r = np.sqrt(r2)
            kk = (dx * m[0] + dy * m[1]) + dz * m[2]
            kr = kk / r2
            g = ONE + THREE * (kk * kr)
            s6 = ONE / cbrtf_vec(np.sqrt(g))
            f = r * s6
            res = w * (th[5] * f - yv)
            q = kk / (r * g)
            ir = ONE / r
            wcs = (w * th[5]) * s6
            wcsq = wcs * q
            rows = np.empty((hi - lo, NP + 1), f32)
            rows[:, 0] = -(wcs * (dx * ir - q * (m[0] - kr * dx)))
            rows[:, 1] = -(wcs * (dy * ir - q * (m[1] - kr * dy)))
            rows[:, 2] = -(wcs * (dz * ir - q * (m[2] - kr * dz)))
            rows[:, 3] = -(wcsq * ((dx * ma[0] + dy * ma[1]) + dz * ma[2]))
            rows[:, 4] = -(wcsq * ((dx * me[0] + dy * me[1]) + dz * me[2]))
            rows[:, 5] = w * f
            rows[:, 6] = res
            sq = res * res
            cost = s["cand_cost"]
            rm = s["cand_rmat"].reshape(NP, NP)
            rz = s["cand_rz"]
            for i in range(hi - lo):
                cost = cost + sq[i]
                givens_row(rm, rz, rows[i], 0)
        s["cand_cost"] = cost
        s["row"] = hi

    def _lm_step(self) -> None:
        s, k = self.s, self.k
        a = s["rmat"].reshape(NP, NP).copy()
        b = s["rz"].copy()
        rm = s["rmat"].reshape(NP, NP)
        sl = np.sqrt(s["lam"])
        for j in range(NP):
            c2 = ZERO
            for i in range(j + 1):
                c2 = c2 + rm[i, j] * rm[i, j]
            cn = np.sqrt(c2)
            if cn < k["COLUMN_FLOOR"]:
                cn = k["COLUMN_FLOOR"]
            v = np.zeros(NP + 1, f32)
            v[j] = sl * cn
            with np.errstate(all="ignore"):
                givens_row(a, b, v, j)
        dl = np.zeros(NP, f32)
        with np.errstate(all="ignore"):
            for i in range(NP - 1, -1, -1):
                acc = b[i]
                for kk in range(i + 1, NP):
                    acc = acc + a[i, kk] * dl[kk]
                dl[i] = -(acc / a[i, i])
        th = s["theta"]
        cand = s["cand"]
        for i in range(3):
            cand[i] = th[i] + _clamp(dl[i], k["MAX_STEP_M"])
        cand[3] = wrap_pi(th[3] + _clamp(dl[3], k["MAX_STEP_RAD"]))
        cand[4] = wrap_pi(th[4] + _clamp(dl[4], k["MAX_STEP_RAD"]))
        cand[5] = th[5] + _clamp(dl[5], k["MAX_STEP_SCALE"] * th[5])
        self._clear_candidate()

    def _end_start(self, estimate) -> int:
        s, k = self.s, self.k
        if s["have_acc"] != 0 and not (s["anchor"][2] + s["theta"][2] > ZERO) and s["mirrored"] == 0:
            tz = s["anchor"][2] + s["theta"][2]
            s["cand"][:] = s["theta"]
            s["cand"][2] = -tz - s["anchor"][2]
            s["cand"][4] = -s["theta"][4]
            s["mirrored"] = 1
            self._restart_iteration()
            return 0
        bits = STEP["START_DONE"]
        ok = s["have_acc"] != 0 and s["anchor"][2] + s["theta"][2] > ZERO
        st = int(s["start"])
        s["start_ok"][st] = 1 if ok else 0
        s["start_xy"][2 * st:2 * st + 2] = s["theta"][:2]
        s["start_cost"][st] = s["cost"]
        if ok and (s["have_best"] == 0 or s["cost"] < s["best_cost"]):
            s["best"][:] = s["theta"]
            s["best_rmat"][:] = s["rmat"]
            s["best_cost"] = s["cost"]
            s["have_best"] = 1
        if s["start"] + 1 < k["N_STARTS"]:
            self._begin_start(int(s["start"]) + 1)
            return bits
        s["cycles"] += 1
        s["phase"] = IDLE
        if s["have_best"] != 0:
            self._publish(estimate)
            return bits | STEP["PUBLISHED"]
        return bits | STEP["FIT_FAILED"]

    def _publish(self, e) -> None:
        s, k = self.s, self.k
        t = s["anchor"] + s["best"][:3]
        rp, op = self.rp, self.op
        e["cycle"] = s["cycles"]
        e["samples"] = s["n_fit"]
        e["transmitter_plane_m"] = t
        e["transmitter_ned_m"] = [((rp[i, 0] * t[0] + rp[i, 1] * t[1]) + rp[i, 2] * t[2]) + op[i]
                                  for i in range(3)]
        e["dig_plane_m"] = t[:2]
        e["dig_ned_m"] = [(rp[i, 0] * t[0] + rp[i, 1] * t[1]) + op[i] for i in range(3)]
        e["depth_m"] = t[2]
        best = s["best"]
        m, _, _ = axis_vectors(best[3], best[4])
        e["axis_plane"] = m
        c = best[5]
        with np.errstate(all="ignore"):
            e["strength"] = k["FOUR_PI"] / ((c * c) * c)
            e["cost"] = s["best_cost"]
            vf = s["best_cost"] / f32(int(s["n_fit"]) - NP)
            if not (vf > ONE):
                vf = ONE
            e["variance_factor"] = vf
            rb = s["best_rmat"].reshape(NP, NP)
            u = np.zeros((NP, NP), f32)
            for j in range(NP):
                u[j, j] = ONE / rb[j, j]
                for i in range(j - 1, -1, -1):
                    acc = ZERO
                    for kk in range(i + 1, j + 1):
                        acc = acc + rb[i, kk] * u[kk, j]
                    u[i, j] = -(acc / rb[i, i])
            sxx = sxy = syy = szz = ZERO
            for kk in range(NP):
                sxx = sxx + u[0, kk] * u[0, kk]
                sxy = sxy + u[0, kk] * u[1, kk]
                syy = syy + u[1, kk] * u[1, kk]
                szz = szz + u[2, kk] * u[2, kk]
            sxx, sxy, syy, szz = vf * sxx, vf * sxy, vf * syy, vf * szz
            hd = HALF * (sxx - syy)
            lmax = HALF * (sxx + syy) + np.sqrt(hd * hd + sxy * sxy)
            lim = s["best_cost"] + k["CHI2_99_6DOF"] * vf
            amb = ZERO
            for j in range(k["N_STARTS"]):
                if s["start_ok"][j] != 0 and s["start_cost"][j] <= lim:
                    dx = s["start_xy"][2 * j] - best[0]
                    dy = s["start_xy"][2 * j + 1] - best[1]
                    d = np.sqrt(dx * dx + dy * dy)
                    if d > amb:
                        amb = d
            radius = k["CHI2_95_2DOF_SQRT"] * np.sqrt(lmax) + amb
            dsig = np.sqrt(szz)
        if isfinite32(radius) and isfinite32(dsig) and vf <= k["MAX_VF"]:
            e["radius_m"], e["depth_sigma_m"] = radius, dsig
        else:
            e["radius_m"] = e["depth_sigma_m"] = k["RADIUS_UNKNOWN"]
        s["warm"][:] = s["best"]
        s["have_warm"] = 1


def _clamp(x, lim):
    if x > lim:
        return lim
    if x < -lim:
        return -lim
    if not (x <= lim):          # NaN: no step
        return ZERO
    return x
