"""A buried avalanche transmitter: where it lies, how its dipole points, and when it pulses.

EN 300 718 fixes the signal: carrier 457 kHz +- 80 Hz, pulses at least 70 ms on and at least
400 ms off, period 1000 +- 300 ms.  Within those bounds every transmitter keeps its own period,
pulse length and phase, and its clock drifts slightly; a digital receiver separates several
transmitters by exactly that timing (host_sim/plant/pulse_receiver.py).  The field is the
paper's unit dipole (design/arva_field.py), the same for every transmitter: the receiver's
threshold and the localisation assume one transmitter model.

Pulse ``n`` (``n >= 0``) starts at ``phase_s + n period_s + drift_s n (n - 1) / 2`` and lasts
``pulse_s``: the period grows by ``drift_s`` from one pulse to the next.  A drift that takes a
period or a pause out of EN 300 718 is an error at the pulse where it happens, not a silent
out-of-standard transmitter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from arva_es.design.arva_field import dipole_field

#: EN 300 718 timing and carrier bounds (s, Hz).
PULSE_MIN_S = 0.070
PAUSE_MIN_S = 0.400
PERIOD_MIN_S = 0.700
PERIOD_MAX_S = 1.300
CARRIER_HZ = 457_000.0
CARRIER_TOL_HZ = 80.0
#: The largest change of period from one pulse to the next accepted as a "slight" drift, s.
DRIFT_MAX_S = 1e-4


@dataclass(frozen=True)
class Transmitter:
    """One transmitter: a unit dipole at ``position_ned`` along ``moment_dir`` with its pulse timing.

    Parameters
    ----------
    position_ned : 3 floats
        Where it lies, NED, m.
    moment_dir : 3 floats
        Dipole axis (normalised here).
    period_s, pulse_s : float
        Period and pulse length of pulse 0 (EN 300 718 bounds, see the module docstring).
    phase_s : float
        Onset of pulse 0, s (>= 0; before it the transmitter is silent).
    drift_s : float
        Change of period per pulse, s (``|drift_s| <= DRIFT_MAX_S``).
    carrier_hz : float
        Carrier frequency (457 kHz +- 80 Hz).  Carried for completeness: the receiver
        separates transmitters by timing, not by carrier.
    """

    position_ned: tuple[float, float, float]
    moment_dir: tuple[float, float, float]
    period_s: float = 1.0
    pulse_s: float = 0.1
    phase_s: float = 0.0
    drift_s: float = 0.0
    carrier_hz: float = CARRIER_HZ

    def __post_init__(self):
        p = np.asarray(self.position_ned, dtype=float)
        m = np.asarray(self.moment_dir, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"transmitter position must be a finite 3-vector, got {self.position_ned}")
        if m.shape != (3,) or not np.all(np.isfinite(m)) or not np.linalg.norm(m) > 0:
            raise ValueError(f"transmitter axis must be a finite nonzero 3-vector, got {self.moment_dir}")
        object.__setattr__(self, "position_ned", tuple(float(x) for x in p))
        object.__setattr__(self, "moment_dir", tuple(float(x) for x in m / np.linalg.norm(m)))
        for name in ("period_s", "pulse_s", "phase_s", "drift_s", "carrier_hz"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"transmitter {name} must be finite, got {getattr(self, name)}")
        self._check_period(self.period_s, 0)
        if self.phase_s < 0:
            raise ValueError(f"transmitter phase_s must be >= 0, got {self.phase_s}")
        if abs(self.drift_s) > DRIFT_MAX_S:
            raise ValueError(f"transmitter drift_s must be within +-{DRIFT_MAX_S} s per pulse, got {self.drift_s}")
        if abs(self.carrier_hz - CARRIER_HZ) > CARRIER_TOL_HZ:
            raise ValueError(f"carrier must be {CARRIER_HZ:.0f} +- {CARRIER_TOL_HZ:.0f} Hz (EN 300 718), "
                             f"got {self.carrier_hz}")

    def _check_period(self, period: float, n: int) -> None:
        if not (PULSE_MIN_S <= self.pulse_s and PERIOD_MIN_S <= period <= PERIOD_MAX_S
                and period - self.pulse_s >= PAUSE_MIN_S):
            raise ValueError(f"transmitter timing out of EN 300 718 at pulse {n}: period {period:.4f} s, "
                             f"pulse {self.pulse_s:.4f} s (need pulse >= {PULSE_MIN_S}, pause >= {PAUSE_MIN_S}, "
                             f"period {PERIOD_MIN_S}-{PERIOD_MAX_S})")

    def onset(self, n: int) -> float:
        """Start of pulse ``n``, s."""
        return self.phase_s + n * self.period_s + self.drift_s * n * (n - 1) / 2.0

    def pulse_at(self, t: float) -> int | None:
        """The index of the pulse on at time ``t`` (``onset <= t < onset + pulse_s``), or None.

        Raises ValueError when the drift has taken that pulse's period out of EN 300 718.
        """
        if t < self.phase_s:
            return None
        n = max(0, int(math.floor((t - self.phase_s) / self.period_s)))
        while n > 0 and self.onset(n) > t:
            n -= 1
        while self.onset(n + 1) <= t:
            n += 1
        self._check_period(self.onset(n + 1) - self.onset(n), n)
        return n if t < self.onset(n) + self.pulse_s else None

    def field(self, pos_ned) -> np.ndarray:
        """Noise-free field vector of this transmitter at the receiver position(s) (NED)."""
        return dipole_field(np.asarray(pos_ned, dtype=float) - np.asarray(self.position_ned),
                            np.asarray(self.moment_dir))


def field_of(transmitters, pos_ned) -> np.ndarray:
    """The field vector of several transmitters at ``pos_ned``: the sum of their dipole fields.

    Every transmitter counted whether or not it is pulsing: what a receiver would see if all
    were on at once (it never is: :mod:`pulse_receiver` sums only those on).
    """
    pos = np.asarray(pos_ned, dtype=float)
    out = np.zeros(pos.shape)
    for tx in transmitters:
        out = out + tx.field(pos)
    return out


__all__ = ["Transmitter", "field_of", "PULSE_MIN_S", "PAUSE_MIN_S", "PERIOD_MIN_S", "PERIOD_MAX_S",
           "CARRIER_HZ", "CARRIER_TOL_HZ", "DRIFT_MAX_S"]
