"""One campaign run: draw its scenario, fly it in the compiled loop, judge it, return its record.

The record (a JSON-ready dict) holds everything needed to understand and re-fly the run:
the scenario (victim, transmitter, start, wind, noise, faults, simulation seed), the metrics
and the outcome class.  It holds no wall-clock time, so the same run gives the same record
in any process, on any scheduler.

Outcome classes, judged in this order:

``design_refused``
    the configuration's design fails its checks: nothing is flown.
``flip``
    the true tilt exceeded 90 deg (the run is stopped there).
``divergence``
    the vehicle was otherwise lost (:func:`~arva_es.host_sim.metrics.vehicle_lost`: state or
    command not finite, or after a fault it did not come back within 2 m of its reference),
    or the loiter centre ended farther from p* than the search started.
``converges_off_p_star``
    the loiter centre settled (moved less than ``SETTLED_M`` over the last ``SETTLED_S``) but
    not inside the 1x1 m box around p*.
``never_converges``
    the loiter centre is still wandering at the end, outside the 1x1 m box.
``success``
    inside the 1x1 m box around p* at the end, and stays there from ``t_box1``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math

import numpy as np

from arva_es.design import compute_design, parse_config
from arva_es.design.geometry import search_geometry

from .campaign_spec import CampaignSpec, RunScenario, parse_spec, sample_run
from .metrics import compute_metrics, loiter_centre, max_tilt_rad, vehicle_lost

OUTCOMES = ("success", "flip", "divergence", "never_converges", "converges_off_p_star", "design_refused")
FAILURES = OUTCOMES[1:]
#: "Settled": the loiter centre moved less than SETTLED_M over the last SETTLED_S of the run.
SETTLED_M, SETTLED_S = 1.0, 60.0

_DESIGNS: dict[str, object] = {}


def design_of(config_text: str):
    """The design of a configuration text, computed once per process (it takes seconds)."""
    key = hashlib.sha256(config_text.encode()).hexdigest()
    if key not in _DESIGNS:
        _DESIGNS[key] = compute_design(parse_config(config_text, source="campaign configuration"))
    return _DESIGNS[key]


def run_design(design, scenario: RunScenario):
    """The design with the run's transmitter: the geometry (p*) moves, the controller does not."""
    scen = dataclasses.replace(design.config.scenario, victim_ned_m=scenario.victim_ned_m,
                               transmitter_rpy_rad=scenario.transmitter_rpy_rad)
    return dataclasses.replace(design, geometry=search_geometry(scen))


def fly(design, spec: CampaignSpec, scenario: RunScenario):
    """Fly one run in the compiled loop; returns ``(SimResult, per-run design)``."""
    from .compiled_loop import simulate_compiled
    d = run_design(design, scenario)
    res = simulate_compiled(d, spec.duration_s, seed=scenario.sim_seed, faults=scenario.faults,
                            stop_when_flipped=True, victim_ned=d.geometry.victim_ned,
                            moment_dir_ned=d.geometry.moment_dir_ned, noise_sigma=scenario.noise_sigma)
    return res, d


def _num(x):
    return None if x is None or not math.isfinite(x) else float(x)


def judge(result, design) -> dict:
    """Metrics and outcome class of a flown run (see the module docstring)."""
    lost, reason = vehicle_lost(result)
    m = compute_metrics(result) if result.steps > 1 else {}
    max_tilt = max_tilt_rad(result.true_state)
    geo = design.geometry
    start_err = float(np.linalg.norm(np.asarray(geo.start_plane[:2]) - geo.p_star_plane))
    final = m.get("final_centre_error_m")
    tail = max(2, int(round((SETTLED_S + design.es.period_s) / result.dt)) + 1)   # what "moved" needs
    tc, centre = loiter_centre(result.time_s[-tail:], geo.ned_to_plane(result.pos_ned[-tail:])[:, :2],
                               design.es.period_s)
    recent = centre[tc >= tc[-1] - SETTLED_S] if len(tc) else np.empty((0, 2))
    moved = float(np.max(np.linalg.norm(recent - recent[-1], axis=1))) if len(recent) else math.inf
    if result.aborted == "flipped" or (lost and reason.startswith("tilt")):
        outcome = "flip"
    elif lost or final is None or final > start_err:
        outcome = "divergence"
        if not lost:
            reason = f"loiter centre ended {final} m from p*, started {start_err:.1f} m away"
    elif m["t_box1_s"] is not None:
        outcome = "success"
    elif moved < SETTLED_M:
        outcome = "converges_off_p_star"
        reason = f"settled {final:.2f} m from p* (moved {moved:.2f} m in the last {SETTLED_S:g} s)"
    else:
        outcome = "never_converges"
        reason = f"still moving ({moved:.2f} m in the last {SETTLED_S:g} s), {final:.2f} m from p*"
    return {"outcome": outcome, "reason": reason,
            "metrics": {"t_box5_s": m.get("t_box5_s"), "t_box1_s": m.get("t_box1_s"),
                        "final_centre_error_m": final, "start_error_m": start_err,
                        "p_star_plane_m": [float(x) for x in geo.p_star_plane],
                        "p_star_offset_m": geo.p_star_offset_m,
                        "max_tilt_deg": _num(math.degrees(max_tilt)),
                        "max_speed_mps": _num(m.get("max_speed_mps")),
                        "max_tracking_error_m": _num(m.get("max_tracking_error_m")),
                        "flown_s": result.steps * result.dt}}


def record_digest(result) -> str:
    """BLAKE2b of every controller output word and the last plant state: the run's bits."""
    h = hashlib.blake2b(digest_size=16)
    h.update(result.outputs.tobytes())
    h.update(result.true_state[-1:].tobytes())
    return h.hexdigest()


def run_record(run: int, config_text: str, spec_text: str) -> dict:
    """The record of run ``run`` of the campaign (config, spec) - what every worker executes."""
    design = design_of(config_text)
    spec = parse_spec(spec_text, source="campaign spec")
    scenario = sample_run(spec, design, run)
    record = {"run": run, "scenario": scenario.to_json()}
    if not design.ok:
        names = ", ".join(c.name for c in design.failed)
        return {**record, "outcome": "design_refused", "reason": f"design checks fail: {names}",
                "metrics": {}, "digest": None}
    result, d = fly(design, spec, scenario)
    return {**record, **judge(result, d), "digest": record_digest(result)}


__all__ = ["OUTCOMES", "FAILURES", "design_of", "fly", "judge", "record_digest", "run_record", "run_design"]
