"""The LQR law of the roll, pitch and vertical loops regrouped as a saturated cascade.

The LQR gain is designed in error coordinates ``z = [e, v - v_ref, ang, rate, xi]``
(design/loops.py).  Regrouped, the same sum is a position loop asking for a velocity, a
velocity loop asking for a tilt (plus the internal model's tilt: the acceleration the orbit
and the wind need), an attitude loop asking for a tilt rate and a rate loop giving the
torque.  Each command has a physical unit, so each can be limited where it is formed:
the 3-D velocity command to ``v_max``, the tilt vector (roll, pitch) to ``max_tilt``, each
tilt rate to ``max_tilt_rate`` (firmware/CONTROLLER.md, "Low-level step").  Inside all
limits the cascade is exactly ``u = -K z``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The loops of the cascade (yaw is a plain state feedback).
CASCADE_LOOPS = ("roll", "pitch", "vertical")


@dataclass(frozen=True)
class AxisCascade:
    """The ratios of one loop's gains ``KN = -K`` that turn each partial sum into a command.

    ``kpv = KN0/KN1`` (1/s, position error to velocity command), ``ki`` the internal-model
    gains in the unit of the next command (rad of tilt for roll/pitch: ``-KN[4..6]/KN2``;
    newtons for the vertical loop: ``KN[2..4]``), ``gt = KN1/KN2`` (rad per m/s, velocity
    error to tilt; roll/pitch) and ``gr = KN2/KN3`` (1/s, tilt error to tilt rate;
    roll/pitch); ``aff`` is the tilt that gives a unit of the reference's acceleration in the
    linear model (rad per m/s^2, ``1/A_c[v, ang]``: the feed-forward).  The velocity error to thrust (vertical) and the rate error to torque
    (roll/pitch) are the gains themselves, ``KN1`` and ``KN3``."""

    kpv: float
    ki: tuple[float, float, float]
    gt: float = 0.0
    gr: float = 0.0
    aff: float = 0.0


@dataclass(frozen=True)
class CascadeDesign:
    """Command limits and the per-loop ratios of the cascade."""

    v_max: float
    max_tilt: float
    max_tilt_rate: float
    axes: dict[str, AxisCascade]

    def values(self) -> dict[str, float]:
        """Every computed value of the cascade by name (the binary32 rounding check)."""
        out = {"cascade.v_max": self.v_max, "cascade.max_tilt": self.max_tilt,
               "cascade.max_tilt_rate": self.max_tilt_rate}
        for name, ax in self.axes.items():
            out[f"cascade.{name}.kpv"] = ax.kpv
            for j, k in enumerate(ax.ki):
                out[f"cascade.{name}.ki[{j}]"] = k
            for field in ("gt", "gr", "aff"):
                if name != "vertical":
                    out[f"cascade.{name}.{field}"] = getattr(ax, field)
        return out


def cascade_design(loops, v_max: float, max_tilt: float, max_tilt_rate: float) -> CascadeDesign:
    """The cascade of the LQR gains of ``loops`` (roll, pitch, vertical) with its limits."""
    axes = {}
    for name in CASCADE_LOOPS:
        kn = -np.asarray(loops[name].gain, dtype=float)[0]
        if name == "vertical":
            axes[name] = AxisCascade(kpv=kn[0] / kn[1], ki=tuple(float(k) for k in kn[2:5]))
        else:
            axes[name] = AxisCascade(kpv=kn[0] / kn[1], ki=tuple(float(-k / kn[2]) for k in kn[4:7]),
                                     gt=kn[1] / kn[2], gr=kn[2] / kn[3],
                                     aff=1.0 / float(np.asarray(loops[name].a_c)[1, 2]))
    return CascadeDesign(v_max=float(v_max), max_tilt=float(max_tilt),
                         max_tilt_rate=float(max_tilt_rate), axes=axes)
