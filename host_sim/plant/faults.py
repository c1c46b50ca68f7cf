"""Declarative faults for the closed loop: what goes wrong with the measurements, and when.

A :class:`FaultScenario` is a list of timed :class:`Fault` events plus scenario-wide
off-nominal conditions (start offset and velocity, EMI scale, estimator-noise scale, wind).
:func:`arva_es.host_sim.loops.closed_loop.simulate` applies it to what the controller receives; the
plant itself is never touched (a fault is a wrong *measurement*, not a wrong vehicle).  The
compiled closed loop of ``arva-es campaign`` implements the same semantics, so they are
stated here exactly.

Time and windows
----------------
Tick ``k`` is at ``t = k * dt`` (``dt = 1 / llc_hz``).  A fault is *active* on tick ``k``
when ``onset_s <= t < onset_s + duration_s`` (a half-open window; ``duration_s = inf`` is
allowed for the kinds that say so).  Its *end* is ``onset_s + duration_s``, except for
``position_step`` and ``position_reset`` whose end is ``onset_s`` (the jump is the event; the
offset stays).

The measurement of one tick, in this order
------------------------------------------
1. ``meas`` = the plant's true ``[pos, vel, ZYX euler, body rates]`` (12 values).
2. Estimator noise: ``meas + noise_scale * sigma * N(0, 1)`` with ``sigma`` from
   ``config.sim.noise_*`` (drawn in the closed loop's usual chunks, whatever the faults).
3. ``position_step`` / ``position_reset`` / ``position_glitch`` add ``magnitude * unit(vector)``
   (NED, metres) to the three position values while active (``position_step`` and
   ``position_reset``: from onset to the end of the run).  Several add up.  A
   ``position_step`` is unsignalled (an estimator jump nobody reports); a ``position_reset``
   is signalled as PX4's estimator signals its resets: the reset words below count it.
4. ``frozen_measurements``: while active, the 12 values and the reset words are those
   delivered on the last tick before the window (after steps 2-3 of that tick): the
   estimator output is stale.
5. Invalid groups: ``nav_invalid_all`` sets all 12 values to NaN; ``posvel_invalid`` the six
   position and velocity values (attitude and rates stay valid); ``attitude_invalid`` the six
   angle and rate values.  NaN is how the controller's interface marks an invalid group (the
   PX4 converter writes NaN when ``xy_valid`` etc. are false).
6. The values are rounded to float32 into the input record.

The reset words of one tick (``xy_reset_counter``, ``delta_xy_m``, ``z_reset_counter``,
``delta_z_m``, as in PX4's ``vehicle_local_position``): each ``position_reset`` active at the
tick's time (after step 4's freeze: the time of the tick whose values are delivered) whose
offset has a horizontal part increments ``xy_reset_counter``, one with a vertical part
``z_reset_counter``; each delta is the offset (float32) of the latest such reset by onset (the
later in the list on a tie), 0 before the first.  The invalid groups of step 5 leave them as
they are (PX4 publishes the counters with invalid positions too).

The ARVA receiver of one tick
-----------------------------
The receiver (:class:`~arva_es.host_sim.plant.receiver.ArvaSensor`) is sampled as without faults
(same random draws), then:

* ``arva_silence``: while active, ``arva_new = 0`` and ``field_strength`` keeps the last
  value delivered before the window (the receiver says nothing new).
* ``arva_outlier``: every sample delivered while active (``arva_new = 1``) is replaced by:
  ``variant = "scale"``: ``magnitude * |h_m|`` (e.g. 0.1, 10); ``"min_field"`` /
  ``"max_field"``: the design's accepted extreme ``arva.min_field`` / ``arva.max_field``;
  ``"nan"``: NaN.  The replaced value is also what is held until the next sample.  To hit
  exactly one sample, give a window of one ARVA period starting at a sample time.

The pulse-separating receiver's faults
--------------------------------------
The kinds of :data:`RECEIVER_KINDS` act on the track identifiers of
:class:`~arva_es.host_sim.plant.pulse_receiver.PulseReceiver`, which the closed loop does not fly
yet: :class:`FaultInjector` and the compiled loop refuse a scenario that holds one (a clear
error, never a fault silently not applied), and campaign specs do not draw them.  An overlap
*ends* on the tick the receiver reports it (the first tick on which no pulse is on).

* ``track_swap``: for every overlap that ends while active, the confirmed tracks whose next
  pulse was predicted inside it (onset between the overlap's start minus the tracker's gate and
  its end) exchange identifiers, rotated by one in ascending identifier order (with two: they
  swap); with fewer than two such tracks nothing happens.  The swap is permanent: from then on
  each transmitter's pulses carry the other's identifier, as after a real mis-association.
* ``track_loss``: for every overlap that ends while active, those tracks are dropped; their
  transmitters' next pulses are unattributed again and open new tracks with new identifiers.

Scenario-wide conditions
------------------------
``start_offset_ned_m`` is added to ``scenario.start_ned_m``; ``start_velocity_ned_mps`` is the
initial velocity (the vehicle is level, rotors at hover thrust).  ``emi_scale`` multiplies
``sim.arva_noise_max`` and ``sim.arva_bias``; ``noise_scale`` multiplies every estimator
noise sigma; ``wind_ned_mps`` (if given) replaces ``sim.wind_ned_mps``.

Vehicle lost
------------
:func:`arva_es.host_sim.judging.metrics.vehicle_lost` judges a run: lost if the true tilt (angle
between body z and inertial z, ``arccos(cos(roll) cos(pitch))``) ever exceeds 90 deg, if the
state stops being finite or the run ended early (the plant refused a command), or if, in any
*recovery window*, the *believed* position (true position plus the active position offsets of
step 3, i.e. the noise-free measurement) is more than 2 m from the controller's reference
output ``ref_ned_m`` on any tick.  A recovery window starts 10 s after the end of each fault
(and 10 s after t = 0 when the start is off-nominal) and lasts until the onset of the next
fault or the end of the run; the run must reach each window's start.  A fault that never
ends (``duration_s = inf``) opens its window 10 s after its onset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

#: Measurement indices of the four groups (closed-loop measurement vector order).
POSITION, VELOCITY, ANGLE, RATE = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)

#: Every fault kind and whether it may last for ever (``duration_s = inf``).
KINDS = {
    "nav_invalid_all": False,
    "posvel_invalid": False,
    "attitude_invalid": False,
    "position_step": True,
    "position_reset": True,
    "position_glitch": False,
    "frozen_measurements": False,
    "arva_silence": True,
    "arva_outlier": False,
}
OUTLIER_VARIANTS = ("scale", "min_field", "max_field", "nan")
#: The pulse-separating receiver's fault kinds (not flown by the closed loop) and whether they may last for ever.
RECEIVER_KINDS = {
    "track_swap": False,
    "track_loss": False,
}

#: The kinds whose offset stays from the onset to the end of the run (no duration).
STAYING = ("position_step", "position_reset")
#: The kinds that move the estimator's position (step 3).
POSITION_KINDS = ("position_step", "position_reset", "position_glitch")

#: Recovery criterion of :func:`metrics.vehicle_lost`.
RECOVERY_DELAY_S = 10.0
RECOVERY_RADIUS_M = 2.0
MAX_TILT_RAD = math.pi / 2


class FaultError(ValueError):
    """A fault or scenario description is malformed (unknown kind, negative time, ...)."""


@dataclass(frozen=True)
class Fault:
    """One timed fault.

    Parameters
    ----------
    kind : str
        One of :data:`KINDS` or :data:`RECEIVER_KINDS` (see the module docstring for each one's effect).
    onset_s : float
        Start of the active window, s (>= 0).
    duration_s : float
        Length of the window, s (> 0; ``inf`` only for the kinds :data:`KINDS` allows).
        Ignored by ``position_step`` and ``position_reset``, whose offset lasts to the end of
        the run.
    magnitude : float
        Position offset in m (``position_*``) or the scale factor (``arva_outlier`` ``scale``).
    vector : 3 floats
        Direction of a position offset, NED (normalised here; default north).
    variant : str
        ``arva_outlier`` only: one of :data:`OUTLIER_VARIANTS`.
    """

    kind: str
    onset_s: float
    duration_s: float = 0.0
    magnitude: float = 0.0
    vector: tuple[float, float, float] = (1.0, 0.0, 0.0)
    variant: str = "scale"

    def __post_init__(self):
        kinds = {**KINDS, **RECEIVER_KINDS}
        if self.kind not in kinds:
            raise FaultError(f"unknown fault kind {self.kind!r} (one of {', '.join(kinds)})")
        if not (math.isfinite(self.onset_s) and self.onset_s >= 0.0):
            raise FaultError(f"{self.kind}: onset_s must be finite and >= 0, got {self.onset_s}")
        if self.kind not in STAYING:
            if not (self.duration_s > 0.0) or (math.isinf(self.duration_s) and not kinds[self.kind]):
                raise FaultError(f"{self.kind}: duration_s must be positive"
                                 f"{'' if kinds[self.kind] else ' and finite'}, got {self.duration_s}")
        if not math.isfinite(self.magnitude):
            raise FaultError(f"{self.kind}: magnitude must be finite, got {self.magnitude}")
        v = np.asarray(self.vector, dtype=float)
        if v.shape != (3,) or not np.all(np.isfinite(v)) or not np.linalg.norm(v) > 0:
            raise FaultError(f"{self.kind}: vector must be a finite nonzero 3-vector, got {self.vector}")
        if self.kind == "arva_outlier" and self.variant not in OUTLIER_VARIANTS:
            raise FaultError(f"arva_outlier: variant {self.variant!r} not in {OUTLIER_VARIANTS}")
        if self.kind == "arva_outlier" and self.variant == "scale" and not self.magnitude > 0:
            raise FaultError(f"arva_outlier scale: magnitude must be > 0, got {self.magnitude}")

    @property
    def end_s(self) -> float:
        """When the fault is over for the recovery criterion (onset for a step)."""
        return self.onset_s if self.kind in STAYING else self.onset_s + self.duration_s

    def active(self, t):
        """Whether the fault acts on a tick at time ``t`` (a float, or an array of times: a mask)."""
        if self.kind in STAYING:
            return t >= self.onset_s
        return (self.onset_s <= t) & (t < self.onset_s + self.duration_s)

    @property
    def offset_ned(self) -> np.ndarray:
        v = np.asarray(self.vector, dtype=float)
        return self.magnitude * v / np.linalg.norm(v)


@dataclass(frozen=True)
class FaultScenario:
    """Timed faults plus the off-nominal conditions of one run (see the module docstring)."""

    faults: tuple[Fault, ...] = ()
    start_offset_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    start_velocity_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    emi_scale: float = 1.0
    noise_scale: float = 1.0
    wind_ned_mps: tuple[float, float, float] | None = None
    name: str = field(default="", compare=False)

    def __post_init__(self):
        object.__setattr__(self, "faults", tuple(self.faults))
        for label in ("start_offset_ned_m", "start_velocity_ned_mps") + (
                ("wind_ned_mps",) if self.wind_ned_mps is not None else ()):
            v = np.asarray(getattr(self, label), dtype=float)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise FaultError(f"{label} must be a finite 3-vector, got {getattr(self, label)}")
        for label in ("emi_scale", "noise_scale"):
            v = getattr(self, label)
            if not (math.isfinite(v) and v >= 0.0):
                raise FaultError(f"{label} must be finite and >= 0, got {v}")

    @property
    def off_nominal_start(self) -> bool:
        return bool(np.any(np.asarray(self.start_offset_ned_m) != 0.0)
                    or np.any(np.asarray(self.start_velocity_ned_mps) != 0.0))

    def require_closed_loop_kinds(self) -> None:
        """Raise :class:`FaultError` when a fault is of a kind the closed loop does not apply."""
        other = sorted({f.kind for f in self.faults if f.kind not in KINDS})
        if other:
            raise FaultError(f"{', '.join(other)}: a fault of the pulse-separating receiver, which the "
                             f"closed loop does not fly (closed-loop kinds: {', '.join(KINDS)})")

    def position_offset(self, t: float) -> np.ndarray:
        """Sum of the active position offsets at time ``t`` (NED, m)."""
        out = np.zeros(3)
        for f in self.faults:
            if f.kind in POSITION_KINDS and f.active(t):
                out += f.offset_ned
        return out

    def position_offsets(self, t: np.ndarray) -> np.ndarray:
        """:meth:`position_offset` at each time of ``t`` ((n,) -> (n, 3)): the same sums in the
        same order, one array operation per fault instead of a loop over ticks."""
        t = np.asarray(t, dtype=float)
        out = np.zeros((len(t), 3))
        for f in self.faults:
            if f.kind in POSITION_KINDS:
                out[f.active(t)] += f.offset_ned
        return out

    def reset_words(self, t: float) -> tuple[int, tuple[float, float], int, float]:
        """``(xy_reset_counter, delta_xy_m, z_reset_counter, delta_z_m)`` at time ``t`` (the
        module docstring's rule, before the freeze)."""
        xy = z = 0
        dxy, dz = (0.0, 0.0), 0.0
        on_xy = on_z = -math.inf
        for f in self.faults:
            if f.kind != "position_reset" or not f.active(t):
                continue
            o = f.offset_ned
            if o[0] != 0.0 or o[1] != 0.0:
                xy += 1
                if f.onset_s >= on_xy:
                    on_xy, dxy = f.onset_s, (float(np.float32(o[0])), float(np.float32(o[1])))
            if o[2] != 0.0:
                z += 1
                if f.onset_s >= on_z:
                    on_z, dz = f.onset_s, float(np.float32(o[2]))
        return xy, dxy, z, dz

    def recovery_windows(self, run_end_s: float) -> list[tuple[float, float]]:
        """``[(start, stop), ...]`` in which the believed position must stay within 2 m of the
        reference: from 10 s after each fault's end (after its onset if it never ends; after
        t = 0 for an off-nominal start) to the next onset after that end, or ``run_end_s``.
        Windows cut to nothing by a later fault are dropped."""
        ends = [f.end_s if math.isfinite(f.end_s) else f.onset_s for f in self.faults]
        if self.off_nominal_start:
            ends.append(0.0)
        onsets = [f.onset_s for f in self.faults]
        out = []
        for e in sorted(set(ends)):
            stop = min([o for o in onsets if o > e] + [run_end_s])
            start = e + RECOVERY_DELAY_S
            if start < stop or stop == run_end_s:
                out.append((start, stop))
        return out


class FaultInjector:
    """Applies a :class:`FaultScenario` tick by tick (steps 3-5 and the ARVA rules).

    Parameters
    ----------
    scenario : FaultScenario
    design : design.Design
        For the accepted ARVA extremes (``min_field`` / ``max_field`` outliers).
    """

    def __init__(self, scenario: FaultScenario, design):
        scenario.require_closed_loop_kinds()
        self.scenario = scenario
        self.min_field = float(design.arva.min_field)
        self.max_field = float(design.arva.max_field)
        f = scenario.faults
        self._offsets = [x for x in f if x.kind in POSITION_KINDS]
        #: whether the run signals resets (the closed loop writes the reset words only then)
        self.signals_resets = any(x.kind == "position_reset" for x in f)
        self._frozen = [x for x in f if x.kind == "frozen_measurements"]
        self._invalid = [x for x in f if x.kind in ("nav_invalid_all", "posvel_invalid", "attitude_invalid")]
        self._silence = [x for x in f if x.kind == "arva_silence"]
        self._outlier = [x for x in f if x.kind == "arva_outlier"]
        self.reset()

    def reset(self) -> None:
        self._last_meas = None
        self._last_t = 0.0
        self._held_field = float("nan")

    def reset_words(self, t: float) -> tuple[int, tuple[float, float], int, float]:
        """The reset words delivered at time ``t`` (after :meth:`measurement` of that tick: a
        frozen tick delivers those of the last tick before the freeze)."""
        return self.scenario.reset_words(self._last_t)

    def measurement(self, t: float, meas: np.ndarray) -> np.ndarray:
        """The 12 values delivered at time ``t`` from the noisy measurement ``meas`` (a new array)."""
        m = np.array(meas, dtype=float)
        for f in self._offsets:
            if f.active(t):
                m[POSITION] += f.offset_ned
        if self._last_meas is not None and any(f.active(t) for f in self._frozen):
            m = self._last_meas.copy()
        else:
            self._last_meas = m.copy()
            self._last_t = t
        for f in self._invalid:
            if f.active(t):
                if f.kind == "nav_invalid_all":
                    m[:] = np.nan
                elif f.kind == "posvel_invalid":
                    m[POSITION] = np.nan
                    m[VELOCITY] = np.nan
                else:
                    m[ANGLE] = np.nan
                    m[RATE] = np.nan
        return m

    def arva(self, t: float, field_strength: float, new: int) -> tuple[float, int]:
        """The ARVA word pair delivered at time ``t`` from the receiver's ``(|h_m|, new)``."""
        if any(f.active(t) for f in self._silence):
            return self._held_field, 0
        if new:
            for f in self._outlier:
                if f.active(t):
                    field_strength = {"scale": f.magnitude * field_strength,
                                      "min_field": self.min_field, "max_field": self.max_field,
                                      "nan": float("nan")}[f.variant]
            self._held_field = field_strength
        return self._held_field, new


__all__ = ["Fault", "FaultError", "FaultInjector", "FaultScenario", "KINDS", "OUTLIER_VARIANTS", "RECEIVER_KINDS",
           "POSITION_KINDS", "STAYING",
           "RECOVERY_DELAY_S", "RECOVERY_RADIUS_M", "MAX_TILT_RAD"]
