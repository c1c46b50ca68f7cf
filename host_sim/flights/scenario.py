"""The paper scenario flown with one controller implementation: metrics, figure, report.

:func:`run_scenario` writes ``metrics.json`` (and the nine-panel figure) into a folder; the
``arva-es sim`` command (arva_es/cli.py) refuses a design whose checks fail before it.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from arva_es.files import write_text_atomic

from arva_es.host_sim.loops.closed_loop import SimResult, simulate
from arva_es.host_sim.loops.locate_run import LocateFeed, describe_radius, locate_metrics
from arva_es.host_sim.judging.metrics import compute_metrics, paper_comparison
from arva_es.host_sim.judging.outcome import (FIND_DEADLINE_S, FOUND_M, WRONG_M, confident_fit, dig_outcome,
                                              frame_offset_plane, run_shift_ned)


def make_controller(design, mode: str):
    """The controller implementation for ``mode`` (mil, sil or pil), imported lazily."""
    if mode == "mil":
        from arva_es.host_sim.controllers.mil import MILController
        return MILController(design)
    if mode == "sil":
        from arva_es.host_sim.controllers.sil import SILController
        return SILController(design)
    if mode == "pil":
        from arva_es.firmware.pil import PILController
        return PILController(design)
    raise ValueError(f"unknown controller mode {mode!r} (mil, sil or pil)")


def start_from_victim(design, distance_m: float):
    """A start point ``distance_m`` from the victim's projection on the search plane, along
    -x_p, on the plane (NED): beyond the receiver range the mission begins with the strip
    search."""
    geo = design.geometry
    proj = np.asarray(geo.victim_projection_plane, dtype=float)
    return geo.plane_to_ned(np.array([proj[0] - float(distance_m), proj[1]]))


#: Ticks between two calls of a ``progress`` callback.
PROGRESS_EVERY = 250


def run_scenario(design, mode: str, duration_s: float, seed: int, out_dir: Path | None,
                 figures: bool = True, start_ned=None, progress=None) -> tuple[SimResult, dict]:
    """Simulate, compute the metrics and write them (and the figure) into ``out_dir``.

    ``progress(n)``, if given, is told every :data:`PROGRESS_EVERY` ticks how many were flown
    (a PIL flight of the paper scenario takes many minutes).
    """
    def tell(k, inp, out):
        if (k + 1) % PROGRESS_EVERY == 0:
            progress(PROGRESS_EVERY)

    # the whole mission: the host build of the localisation unit runs in the loop
    result = simulate(design, make_controller(design, mode), duration_s, seed=seed,
                      locate=LocateFeed(design), start_ned=start_ned,
                      on_tick=None if progress is None else tell)
    metrics = compute_metrics(result)
    metrics["mode"] = mode
    metrics.update(mission_verdict(design, result))
    if out_dir is not None:
        out_dir = Path(out_dir)
        if figures:
            from arva_es.host_sim.judging.figures import save_paper_figure
            metrics["figure"] = str(save_paper_figure(result, out_dir / "paper_figure.png",
                                                      title=f"ARVA extremum seeking, {mode.upper()}, "
                                                            f"seed {seed}, config {design.config_hash}"))
        write_text_atomic(out_dir / "metrics.json", json.dumps(metrics, indent=2, sort_keys=True) + "\n")
    return result, metrics


def mission_verdict(design, result, deadline_s: float = FIND_DEADLINE_S) -> dict:
    """The mission figures of a flown run, in true coordinates (host_sim/judging/outcome.py):
    the dig-point outcome (found, time to find, held-point errors in true coordinates and in
    the estimator's frame), the calibration of the confident estimates, and the figures of
    the published estimates (:func:`~arva_es.host_sim.loops.locate_run.locate_metrics`)."""
    track = result.extra["locate"]
    proj = np.asarray(design.geometry.victim_projection_plane, dtype=float)
    offset = frame_offset_plane(result.faults, design.geometry, track.time_s, run_shift_ned(result, track.time_s))
    return {**locate_metrics(design, track, offset), **dig_outcome(result, proj, deadline_s),
            **confident_fit(track, proj, design.config.mission.dig_radius_m, offset),
            "find_deadline_s": deadline_s}


def format_report(metrics: dict) -> str:
    """Human summary of a run: the mission first, then the ES next to the paper's results."""
    def num(key, unit):
        v = metrics.get(key)
        return "n/a" if v is None else f"{v:.3f} {unit}"
    lines = [f"mode {metrics['mode']}, seed {metrics['seed']}, {metrics['duration_s']:.0f} s simulated, "
             f"{metrics['steps']} ticks in {metrics['wall_s']:.2f} s wall "
             f"(real-time factor {metrics['realtime_factor']:.0f}), config {metrics['config_hash']}"]
    if "dig_outcome" in metrics:
        conf = metrics["confident_fits"]
        lines += [f"mission: {metrics['dig_outcome']} (found = holding in DIG over a dig point within "
                  f"{FOUND_M:g} m of the transmitter's projection, true coordinates, by "
                  f"{metrics['find_deadline_s']:g} s after the first signal)",
                  f"time to find (first signal to the held point that stays found): {num('time_to_find_s', 's')}",
                  f"dig error (held point at the end): {num('held_dig_error_m', 'm')}; in the estimator's frame "
                  f"{num('held_dig_error_estimator_frame_m', 'm')} (frame offset {num('frame_offset_m', 'm')}); "
                  f"largest held {num('max_held_error_m', 'm')} (confidently wrong beyond {WRONG_M:g} m)",
                  f"calibration: {metrics['confident_outside']} of {conf} confident estimates outside their own "
                  "95 % radius"]
    lines += ["ES (secondary):"] + paper_comparison(metrics)
    lines += [f"ES loiter centre (before DIG) to p*:  {num('final_centre_error_m', 'm')}",
              f"final loiter centre to victim projection: {num('victim_projection_error_m', 'm')}"
              f" (p* is {metrics['p_star_offset_m']:.2f} m from it)",
              f"dig point (localisation) to victim projection: {num('dig_point_error_m', 'm')}, "
              f"found within 0.5 m at {num('t_dig_s', 's')}, depth error {num('depth_error_m', 'm')}, "
              f"95 % radius {describe_radius(metrics.get('final_radius_m'))}",
              "phases: " + ", ".join(f"{p['phase']} {p['start_s']:.1f}-{p['end_s']:.1f} s"
                                      for p in metrics.get("phases", [])),
              f"first valid signal at {num('t_signal_s', 's')}, DIG entered at {num('t_dig_entry_s', 's')}, "
              f"hover over the dig point {num('dig_hover_error_m', 'm')} from the victim projection",
              f"max speed {num('max_speed_mps', 'm/s')}, max acceleration {num('max_accel_mps2', 'm/s^2')}, "
              f"max tracking error {num('max_tracking_error_m', 'm')}"]
    return "\n".join(lines)
