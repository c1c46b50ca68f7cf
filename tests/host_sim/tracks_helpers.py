"""Multi-transmitter scenes for the localisation's tracks: buried transmitters with their own
pulse timing, the pulse-separating receiver flown along a scripted path around them, and the
call sequence a caller makes (a push per report, a work step at ``locate.work_hz``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arva_es.host_sim.plant.pulse_receiver import PulseReceiver
from arva_es.host_sim.plant.transmitter import Transmitter


@dataclass(frozen=True)
class Push:
    """One receiver report as the caller hands it over (position at the pulse's middle)."""

    pos_ned: np.ndarray
    field: float
    track: int
    flags: int
    sources: tuple[int, ...]


STEP = None     #: a work step in a call sequence


def buried(design, plane_xy, depth_m, axis_ned, **timing) -> Transmitter:
    """A transmitter ``depth_m`` below the search plane at plane point ``plane_xy``."""
    geo = design.geometry
    p = geo.plane_to_ned(np.asarray(plane_xy, float)) + geo.plane_rotation[:, 2] * depth_m
    return Transmitter(tuple(map(float, p)), tuple(map(float, axis_ned)), **timing)


def orbit_path(centre_xy, t: float, leave_s: float | None = None) -> np.ndarray:
    """Plane point at time ``t``: 20 s approach from 20 m west, then orbits of 6 m (0.25 rad/s)
    around ``centre_xy``; from ``leave_s`` (if given) 30 s out to 20 m north and back, then the
    orbits again (a second look, as after the signal was lost)."""
    c = np.asarray(centre_xy, float)
    if t < 20.0:
        return c + np.array([-20.0 + 14.0 * t / 20.0, 0.0])
    if leave_s is not None and leave_s <= t < leave_s + 30.0:
        a = np.pi + 0.25 * (leave_s - 20.0)
        edge = c + 6.0 * np.array([np.cos(a), np.sin(a)])
        u = (t - leave_s) / 15.0
        far = c + np.array([0.0, 20.0])
        return edge + (far - edge) * (u if u <= 1.0 else 2.0 - u)
    if leave_s is not None and t >= leave_s + 30.0:
        t = t - 30.0
    a = np.pi + 0.25 * (t - 20.0)
    return c + 6.0 * np.array([np.cos(a), np.sin(a)])


def call_sequence(design, transmitters, duration_s, centre_xy, seed=1, faults=(), leave_s=None):
    """The calls of a caller over ``duration_s``: :class:`Push` items and ``STEP``."""
    geo = design.geometry
    dt = design.rates.ts_llc
    every = design.rates.llc_hz // design.config.locate.work_hz
    rx = PulseReceiver(design, transmitters, np.random.default_rng(seed), faults=faults)
    calls = []
    for k in range(int(round(duration_s / dt))):
        t = k * dt
        for r in rx.tick(t, geo.plane_to_ned(orbit_path(centre_xy, t, leave_s))):
            mid = geo.plane_to_ned(orbit_path(centre_xy, r.t_s + 0.5 * r.length_s, leave_s))
            calls.append(Push(mid.astype(np.float32), float(np.float32(r.field)), r.track, r.flags, r.sources))
        if k % every == 0:
            calls.append(STEP)
    return calls


def replay(unit, calls, check=None):
    """Make the calls on ``unit`` (init first); the list of return values.  ``check(i, bits)``,
    if given, is called after every call."""
    unit.init()
    out = []
    for i, c in enumerate(calls):
        bits = unit.step() if c is STEP else unit.push(c.pos_ned, c.field, c.track, c.flags)
        out.append(bits)
        if check is not None:
            check(i, bits)
    return out
