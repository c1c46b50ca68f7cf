"""The simulated ARVA receiver: the paper's dipole field plus bounded EMI, sampled and held.

Measurement (paper eq. ARVAmeas) ``h_m = h(p) + w`` with ``w = bias + n_k``: a quasi-constant
bias (``config.sim.arva_bias``) and per-sample noise drawn uniformly in the ball of radius
``config.sim.arva_noise_max``.  The receiver has a range: a reading ``|h_m|`` below the
field of the transmitter ``config.sim.arva_range_m`` away broadside is "no signal" and
delivered as 0 (the controller and the localisation reject it as below their minimum).  The receiver reports ``|h_m|`` once every
``rates.ticks_per_arva`` controller ticks (tick 0 included) and the value is held in between.
Dropouts (no sample at all) and corrupt samples (NaN) can be scheduled for tests of the
controller's signal-loss handling.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arva_es.design.arva_field import dipole_field


def uniform_in_ball(rng: np.random.Generator, radius: float, n: int | None = None) -> np.ndarray:
    """Vectors uniformly distributed in the 3-D ball of ``radius`` (``n`` x 3, or 3 if None)."""
    m = 1 if n is None else n
    out = uniform_in_ball_from(rng.standard_normal((m, 3)), rng.random(m), radius)
    return out[0] if n is None else out


def uniform_in_ball_from(normals: np.ndarray, uniforms: np.ndarray, radius: float) -> np.ndarray:
    """The ball vectors of :func:`uniform_in_ball` from its draws (``m`` x 3 normals, ``m`` uniforms).

    Row by row the same operations, so a caller that must interleave the draws with others
    (host_sim/loops/compiled_loop.py) draws them one at a time and converts them all at once.
    """
    d = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    return d * (radius * uniforms ** (1.0 / 3.0))[:, None]


def detection_field(range_m: float) -> float:
    """The receiver's threshold: ``|h|`` of the unit dipole ``range_m`` away broadside."""
    return 1.0 / (4.0 * np.pi * float(range_m) ** 3)


@dataclass(frozen=True)
class Window:
    """A time interval ``[start_s, end_s)`` of the simulation."""

    start_s: float
    end_s: float

    def __contains__(self, t: float) -> bool:
        return self.start_s <= t < self.end_s


class ArvaSensor:
    """ARVA receiver on the drone.

    Parameters
    ----------
    design : design.Design
        Transmitter position and direction, the ARVA rate and the EMI levels.
    rng : numpy.random.Generator
        Source of the per-sample noise (seed it for reproducible runs).
    dropouts : sequence of (start_s, end_s)
        Windows in which the receiver delivers no sample (``arva_new`` stays 0).
    nan_windows : sequence of (start_s, end_s)
        Windows in which samples are delivered but are NaN (a corrupt reading).
    noise_max, bias : float, sequence of 3 floats, optional
        Override ``config.sim.arva_noise_max`` / ``arva_bias`` (NED, same units as ``|h|``).
    """

    def __init__(self, design, rng: np.random.Generator, dropouts=(), nan_windows=(),
                 noise_max: float | None = None, bias=None):
        s = design.config.sim
        self.victim_ned = np.asarray(design.geometry.victim_ned, dtype=float)
        self.moment_dir = np.asarray(design.geometry.moment_dir_ned, dtype=float)
        self.ticks_per_sample = design.rates.ticks_per_arva
        self.noise_max = float(s.arva_noise_max if noise_max is None else noise_max)
        self.bias = np.asarray(s.arva_bias if bias is None else bias, dtype=float)
        if self.noise_max < 0 or self.bias.shape != (3,):
            raise ValueError("ARVA noise radius must be >= 0 and the bias a 3-vector")
        self.detect_field = detection_field(s.arva_range_m)
        self.rng = rng
        self.dropouts = tuple(Window(*w) for w in dropouts)
        self.nan_windows = tuple(Window(*w) for w in nan_windows)
        self.held = float("nan")

    def field(self, pos_ned) -> np.ndarray:
        """Noise-free field vector ``h`` at the receiver position(s) (NED)."""
        return dipole_field(np.asarray(pos_ned, dtype=float) - self.victim_ned, self.moment_dir)

    def measure(self, pos_ned) -> float:
        """One fresh reading ``|h + bias + n|`` at ``pos_ned`` (draws one noise vector); 0 when
        it is below the receiver's detection threshold (out of range)."""
        w = self.bias + uniform_in_ball(self.rng, self.noise_max)
        value = float(np.linalg.norm(self.field(pos_ned) + w))
        return value if value >= self.detect_field else 0.0

    def tick(self, k: int, t: float, pos_ned) -> tuple[float, int]:
        """What the receiver hands the controller on tick ``k`` at time ``t``.

        Returns
        -------
        field_strength : float
            The held ``|h_m|`` (NaN before the first sample).
        new : int
            1 when a sample was taken on this tick.
        """
        if k % self.ticks_per_sample != 0 or any(t in w for w in self.dropouts):
            return self.held, 0
        value = self.measure(pos_ned)
        if any(t in w for w in self.nan_windows):
            value = float("nan")
        self.held = value
        return value, 1
