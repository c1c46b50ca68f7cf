"""The outcome of a flown mission, as a rescuer judges it: where the drone held, and how far
that is from the transmitter.

One place for the thresholds and the rules: a dig point within :data:`FOUND_M` of the
transmitter's projection is found; a dig point held in DIG beyond :data:`WRONG_M` is a
confident miss, whatever the run does afterwards.
"""

from __future__ import annotations

import numpy as np

from arva_es.codegen.layout import MODE_DIG, status_mode

#: A held dig point within this distance of the transmitter's projection is found, m
#: (about two probe spacings of a rescuer's spiral).
FOUND_M = 0.5

#: A dig point held in DIG farther than this from the truth is a confident miss, m.
WRONG_M = 1.0


def dig_outcome(run, victim_xy) -> dict:
    """The dig-point outcome of a flown mission.

    ``found``: the run ends in DIG over a dig point within :data:`FOUND_M` of the transmitter's
    projection; ``off``: it ends in DIG over one farther away; ``withheld``: it does not end in
    DIG (no confident dig point).  ``max_held_error_m``: the largest distance from the truth
    of any dig point the firmware held in DIG (output ``dig_plane_m``); above :data:`WRONG_M`
    the run is ``confidently_wrong`` whatever its end.
    """
    dig = status_mode(run.outputs["status"]) == MODE_DIG
    if not dig.any():
        return {"dig_outcome": "withheld", "max_held_error_m": None}
    held = np.linalg.norm(run.outputs["dig_plane_m"][dig].astype(float) - victim_xy, axis=1)
    worst = float(held.max())
    if worst > WRONG_M:
        outcome = "confidently_wrong"
    elif not dig[-1]:
        outcome = "withheld"
    else:
        outcome = "found" if held[-1] <= FOUND_M else "off"
    return {"dig_outcome": outcome, "max_held_error_m": worst}


def confident_fit(track, victim_xy, dig_threshold_m: float) -> dict:
    """The published fits confident enough for DIG (95 % radius at most ``dig_threshold_m``,
    the configuration's ``mission.dig_radius_m``): how many, how many of them miss the
    projection by more than their own radius (``confident_outside``, expected ~5 % of them
    if the radius is honest), and the largest miss among them (``confident_max_error_m``;
    above :data:`WRONG_M` the fit itself was confidently wrong, whether or not the
    controller acted on it)."""
    est = track.estimates
    if not len(est):
        return {"confident_fits": 0, "confident_outside": 0, "confident_max_error_m": None}
    err = np.linalg.norm(est["dig_plane_m"].astype(float) - victim_xy, axis=1)
    rad = est["radius_m"].astype(float)
    conf = rad <= dig_threshold_m
    return {"confident_fits": int(conf.sum()), "confident_outside": int(np.sum(err[conf] > rad[conf])),
            "confident_max_error_m": float(err[conf].max()) if conf.any() else None}
