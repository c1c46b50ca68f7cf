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
    the vehicle was otherwise lost (:func:`~arva_es.host_sim.judging.metrics.vehicle_lost`: state or
    command not finite, or after a fault it did not come back within 2 m of its reference),
    or the loiter centre ended farther from p* than the search started.
``converges_off_p_star``
    the loiter centre settled (moved less than ``SETTLED_M`` over the last ``SETTLED_S``) but
    not inside the 1x1 m box around p*.
``never_converges``
    the loiter centre is still wandering at the end, outside the 1x1 m box.
``success``
    inside the 1x1 m box around p* at the end, and stays there from ``t_box1``.

These ES classes qualify the extremum seeking against p*, on the ES part of the mission: up
to the first DIG tick when the localisation (flown in the loop unless the spec says
``campaign.localisation = false``) takes the vehicle to the dig point, the whole run if it
never does.  A mission that enters DIG before its ES part reached the 1x1 m box cannot
qualify the ES: such a run is flown a second time with the localisation off and judged on
that flight (``es_flight = "es_only"``; see :func:`fly_and_judge`).

The mission outcome (``mission_outcome``) is judged separately, from the dig points the
firmware held in DIG, in true coordinates (host_sim/judging/outcome.py: a position step
moves the estimator's frame, and the vehicle holds over ``published - offset``), in this order:

``not_flown``
    design refused, or the spec turned the localisation off.
``confidently_wrong``
    the firmware held, in DIG, a dig point farther than
    :data:`~arva_es.host_sim.judging.outcome.WRONG_M` from the transmitter's projection at
    some tick (whatever the end).
``lost``
    the vehicle was lost (ES class ``flip``, or ``divergence`` by loss).
``found``
    the vehicle holds in DIG over a dig point within
    :data:`~arva_es.host_sim.judging.outcome.FOUND_M` of the projection to the end of the run,
    and was over it by ``campaign.find_deadline_s`` after the first signal.
``late``
    the same, but over it only after the deadline (or not yet at the end).
``off``
    the run ends in DIG over a dig point farther than FOUND_M (but never held one beyond WRONG_M).
``withheld``
    the run does not end in DIG (no confident dig point, or it was withdrawn).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math

import numpy as np

from arva_es.design import compute_design, parse_config
from arva_es.design.geometry import search_geometry

from .spec import CampaignSpec, RunScenario, parse_spec, sample_run
from arva_es.host_sim.loops.locate_run import describe_radius
from arva_es.host_sim.judging.outcome import FIND_DEADLINE_S
from arva_es.host_sim.judging.metrics import (CAMPAIGN_METRICS, es_loiter_centre, es_metrics, loiter_centre,
                                              max_tilt_rad, mission_metrics, time_inside_box, vehicle_lost)

OUTCOMES = ("success", "flip", "divergence", "never_converges", "converges_off_p_star", "design_refused")
FAILURES = OUTCOMES[1:]
MISSION_OUTCOMES = ("found", "late", "off", "withheld", "lost", "confidently_wrong", "not_flown")
#: "Settled": the loiter centre moved less than SETTLED_M over the last SETTLED_S of the run.
SETTLED_M, SETTLED_S = 1.0, 60.0

_DESIGNS: dict[str, object] = {}
_SPECS: dict[str, CampaignSpec] = {}


def design_of(config_text: str):
    """The design of a configuration text, computed once per process (it takes seconds)."""
    key = hashlib.sha256(config_text.encode()).hexdigest()
    if key not in _DESIGNS:
        _DESIGNS[key] = compute_design(parse_config(config_text, source="campaign configuration"))
    return _DESIGNS[key]


def spec_of(spec_text: str) -> CampaignSpec:
    """The parsed campaign spec of a text, once per process (parsing it costs 1 % of a run)."""
    if spec_text not in _SPECS:
        _SPECS[spec_text] = parse_spec(spec_text, source="campaign spec")
    return _SPECS[spec_text]


def run_design(design, scenario: RunScenario):
    """The design with the run's transmitter: the geometry (p*) moves, the controller does not."""
    scen = dataclasses.replace(design.config.scenario, victim_ned_m=scenario.victim_ned_m,
                               transmitter_rpy_rad=scenario.transmitter_rpy_rad)
    return dataclasses.replace(design, geometry=search_geometry(scen))


def fly(design, spec: CampaignSpec, scenario: RunScenario, localisation: bool | None = None):
    """Fly one run in the compiled loop; returns ``(SimResult, per-run design)``.

    ``localisation`` overrides ``spec.localisation`` (the ES-only flight of :func:`fly_and_judge`).
    """
    d = run_design(design, scenario)
    return _fly(d, spec, scenario, spec.localisation if localisation is None else localisation), d


def _fly(run_design_, spec: CampaignSpec, scenario: RunScenario, locate: bool, with_es_only: bool = False,
         reuse_buffers: bool = False):
    from arva_es.host_sim.loops.compiled_loop import simulate_compiled
    geo = run_design_.geometry
    return simulate_compiled(run_design_, spec.duration_s, seed=scenario.sim_seed, faults=scenario.faults,
                             stop_when_flipped=True, victim_ned=geo.victim_ned, moment_dir_ned=geo.moment_dir_ned,
                             noise_sigma=scenario.noise_sigma, locate=locate, with_es_only=with_es_only,
                             reuse_buffers=reuse_buffers)


def _num(x):
    return None if x is None or not math.isfinite(x) else float(x)


def judge(result, design, loss: tuple[bool, str] | None = None) -> dict:
    """Metrics and outcome class of a flown run (see the module docstring); ``loss``:
    :func:`~arva_es.host_sim.judging.metrics.vehicle_lost` of the run, if already known."""
    lost, reason = vehicle_lost(result) if loss is None else loss
    m = es_metrics(result) if result.steps > 1 else {}
    max_tilt = max_tilt_rad(result.true_state)
    geo = design.geometry
    start_err = float(np.linalg.norm(np.asarray(geo.start_plane[:2]) - geo.p_star_plane))
    final = m.get("final_centre_error_m")
    es_end = result.steps if m.get("t_dig_entry_s") is None else int(round(m["t_dig_entry_s"] / result.dt))
    tail = max(2, int(round((SETTLED_S + design.es.period_s) / result.dt)) + 1)   # what "moved" needs
    first = max(0, es_end - tail)
    tc, centre = loiter_centre(result.time_s[first:es_end], geo.ned_to_plane(result.pos_ned[first:es_end])[:, :2],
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
    # "lost" is for judge_mission; fly_and_judge takes it out of the record
    return {"outcome": outcome, "reason": reason, "lost": bool(lost),
            "metrics": {**{c.key: _num(m.get(c.key)) for c in CAMPAIGN_METRICS},
                        "start_error_m": start_err,
                        "p_star_plane_m": [float(x) for x in geo.p_star_plane],
                        "p_star_offset_m": geo.p_star_offset_m,
                        "max_tilt_deg": _num(math.degrees(max_tilt)),
                        "flown_s": result.steps * result.dt}}


def judge_mission(result, design, es_outcome: str | None, lost: bool,
                  deadline_s: float = FIND_DEADLINE_S) -> dict:
    """Mission outcome and dig-point metrics of a flown run (see the module docstring), in
    true coordinates (host_sim/judging/outcome.py).

    ``es_outcome``: the run's ES class, or None if it was not judged on this flight (only a
    ``flip`` counts here, and a flip is always ``lost``).  ``deadline_s``: the spec's
    ``campaign.find_deadline_s``.

    ``found``, ``time_to_find_s``, ``max_held_error_m``, ``held_dig_error_m`` (the held dig
    point at the end, if the run ends in DIG), their ``*_estimator_frame_m`` twins and
    ``frame_offset_m`` as :func:`~arva_es.host_sim.judging.outcome.dig_outcome`;
    ``confident_fits``, ``confident_outside`` (calibration) as
    :func:`~arva_es.host_sim.judging.outcome.confident_fit`; ``dig_point_error_m``,
    ``t_dig_s``, ``depth_error_m`` as :func:`~arva_es.host_sim.loops.locate_run.locate_metrics`
    (from the published estimates, true coordinates); ``t_signal_s``, ``t_dig_entry_s``,
    ``dig_hover_error_m``, ``phase_final`` as
    :func:`~arva_es.host_sim.judging.metrics.mission_metrics`.
    """
    from arva_es.host_sim.judging.outcome import (FOUND_M, WRONG_M, confident_fit, dig_outcome, frame_offset_plane,
                                                  run_shift_ned)
    from arva_es.host_sim.loops.locate_run import locate_metrics
    track = result.extra.get("locate")
    if track is None:
        return {"mission_outcome": "not_flown", "mission_reason": "localisation off in the campaign spec",
                "mission": {}}
    geo = design.geometry
    truth = np.asarray(geo.victim_projection_plane, dtype=float)
    est_offset = frame_offset_plane(result.faults, geo, track.time_s, run_shift_ned(result, track.time_s))
    loc = locate_metrics(design, track, est_offset)
    mm = mission_metrics(result, truth)
    held = dig_outcome(result, truth, deadline_s)
    wrong = held["dig_outcome"] == "confidently_wrong"
    mission = {key: loc[key] for key in ("dig_point_error_m", "t_dig_s", "t_dig_after_first_sample_s",
                                        "depth_error_m", "final_radius_m", "dig_point_plane_m", "dig_estimates")}
    mission.update({key: _num(mm[key]) for key in ("t_signal_s", "t_dig_entry_s", "dig_hover_error_m")})
    if mission["dig_point_plane_m"] is not None:          # records are strict JSON: no NaN
        mission["dig_point_plane_m"] = [_num(v) for v in mission["dig_point_plane_m"]]
    mission.update(phase_final=mm["phase_final"], confidently_wrong=wrong, found=held["found"],
                   **{key: _num(held[key]) for key in (
                       "time_to_find_s", "max_held_error_m", "max_held_error_estimator_frame_m",
                       "held_dig_error_m", "held_dig_error_estimator_frame_m", "frame_offset_m")},
                   **confident_fit(track, truth, design.config.mission.dig_radius_m, est_offset))
    mission["confident_max_error_m"] = _num(mission["confident_max_error_m"])
    err = mission["dig_point_error_m"]
    frame = mission["frame_offset_m"]

    def in_frame(key):
        """The frame error beside a true-coordinate figure, when the estimator's frame moved."""
        raw = held[key]
        return "" if not frame or raw is None else (f" (estimator frame {frame:.2f} m off the true one: "
                                                    f"{raw:.2f} m in published coordinates)")

    if wrong:
        outcome, reason = "confidently_wrong", (f"held a dig point {held['max_held_error_m']:.2f} m from the "
                                                f"transmitter's projection in DIG (limit {WRONG_M:g} m)"
                                                + in_frame("max_held_error_estimator_frame_m"))
    elif lost or es_outcome == "flip":
        outcome, reason = "lost", f"vehicle lost ({es_outcome})"
    elif held["dig_outcome"] in ("found", "late", "off"):
        outcome = held["dig_outcome"]
        hover, ttf, end = mission["dig_hover_error_m"], held["time_to_find_s"], held["held_dig_error_m"]
        when = ("" if outcome == "off" else
                f"; not yet over it at the end" if ttf is None else
                f"; {ttf:.1f} s after the first signal" + (f" (deadline {deadline_s:g} s)" if outcome == "late" else ""))
        reason = (f"ends in DIG over a dig point {end:.2f} m from the projection"
                  + (f" (limit {FOUND_M:g} m)" if outcome == "off" else "") + when + ", hover "
                  + ("undefined" if hover is None else f"{hover:.2f} m from it")
                  + in_frame("held_dig_error_estimator_frame_m"))
    else:
        outcome = "withheld"
        radius = mission["final_radius_m"]
        reason = ("no dig point published" if err is None else
                  f"does not end in DIG; last dig point {err:.2f} m off, 95 % radius "
                  + describe_radius(radius))
    return {"mission_outcome": outcome, "mission_reason": reason, "mission": mission}


def record_digest(result, es_only=None) -> str:
    """BLAKE2b of every controller output word, the last plant state and every published
    localisation estimate (of the ES-only flight too, if there was one): the run's bits."""
    h = hashlib.blake2b(digest_size=16)
    for res in (result, es_only):
        if res is None:
            continue
        h.update(np.ascontiguousarray(res.outputs))      # the array's bytes, without a copy
        h.update(res.true_state[-1:].tobytes())
        track = res.extra.get("locate")
        if track is not None:
            h.update(track.estimates.tobytes())
            h.update(np.asarray(track.time_s, dtype=float).tobytes())
    return h.hexdigest()


def _judged_on_es_only(result, lost: bool) -> bool:
    """The mission is not lost, enters DIG, and its ES part did not end in the 1x1 m box."""
    if lost or result.steps <= 1:
        return False
    mission = mission_metrics(result)
    if mission["t_dig_entry_s"] is None:
        return False
    tc, centre = es_loiter_centre(result, mission)
    return time_inside_box(tc, centre, np.asarray(result.design.geometry.p_star_plane), 1.0) is None


def fly_and_judge(design, spec: CampaignSpec, scenario: RunScenario, reuse_buffers: bool = False):
    """Fly a run and judge it: ``(verdict, mission SimResult, ES-only SimResult or None)``.

    ``reuse_buffers``: the flights' arrays are the thread's buffers, valid until its next
    flight (:func:`~arva_es.host_sim.loops.compiled_loop.simulate_compiled`).

    The verdict holds the ES outcome and metrics, the mission outcome and metrics and the
    digest.  When the mission entered DIG before its ES part reached the 1x1 m box around p*
    (and the vehicle was not lost), that part cannot qualify the ES: the run is flown again
    with the localisation off and the ES class comes from that flight (``es_flight``:
    ``"es_only"``, else ``"mission"``), so a quick dig point never reads as an ES failure.

    The ES-only flight is the mission's run without the localisation; the two vehicles are one
    up to the first tick where the dig estimate changes the plant command (DIG entry), and
    the mission's C call flies both (:func:`~arva_es.host_sim.loops.compiled_loop.es_only_flight`),
    the same bits as ``fly(design, spec, scenario, localisation=False)``
    (tests/host_sim/campaigns/test_campaign.py pins the records to that straightforward path).
    """
    from arva_es.host_sim.loops.compiled_loop import es_only_flight
    d = run_design(design, scenario)                    # p* is found numerically: once per run
    result = _fly(d, spec, scenario, spec.localisation, with_es_only=spec.localisation, reuse_buffers=reuse_buffers)
    try:
        loss = vehicle_lost(result)
        if _judged_on_es_only(result, loss[0]):         # the mission's other ES figures are not needed
            es_only, es_flight = es_only_flight(result), "es_only"
            es = judge(es_only, d)
            es.pop("lost")
            mission = judge_mission(result, d, None, False, spec.find_deadline_s)
        else:
            es_only, es_flight = None, "mission"
            es = judge(result, d, loss)
            mission = judge_mission(result, d, es["outcome"], es.pop("lost"), spec.find_deadline_s)
    finally:
        result.extra.pop("es_only", None)               # its arrays go with it unless judged on
    return {**es, "es_flight": es_flight, **mission, "digest": record_digest(result, es_only)}, result, es_only


def run_record(run: int, config_text: str, spec_text: str) -> dict:
    """The record of run ``run`` of the campaign (config, spec) - what every worker executes."""
    design = design_of(config_text)
    spec = spec_of(spec_text)
    scenario = sample_run(spec, design, run)
    record = {"run": run, "scenario": scenario.to_json()}
    if not design.ok:
        names = ", ".join(c.name for c in design.failed)
        return {**record, "outcome": "design_refused", "reason": f"design checks fail: {names}",
                "metrics": {}, "es_flight": None, "mission_outcome": "not_flown", "mission_reason": "design refused",
                "mission": {}, "digest": None}
    return {**record, **fly_and_judge(design, spec, scenario, reuse_buffers=True)[0]}


__all__ = ["OUTCOMES", "FAILURES", "MISSION_OUTCOMES", "design_of", "fly", "judge", "judge_mission", "fly_and_judge",
           "record_digest", "run_record", "run_design"]
