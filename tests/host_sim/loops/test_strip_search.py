"""The strip search in closed loop (firmware/CONTROLLER.md, "Mission"): it is not ended by the
receiver's EMI alone, it finds a victim out of range at the start, and it resumes where it was
left when the signal is lost for good.  Flown in the compiled SIL loop with configs/tuned.toml
(whose first signal must stand out of the EMI floor); paper.toml's rule is flown beside it
where the contrast shows what the test catches."""

from __future__ import annotations

import numpy as np
import pytest

from arva_es.codegen.layout import (MODE_HOLD, MODE_SEEK, MODE_STRIP, STATUS_ARVA_ACCEPTED,
                                    STATUS_ARVA_FAINT, STATUS_ARVA_PENDING, status_mode)
from arva_es.design.config import strip_lines
from arva_es.host_sim.judging.outcome import dig_outcome
from arva_es.host_sim.plant.faults import Fault, FaultScenario

RUN_S = 600.0


def _fly(design, faults=None, start_from_m=None, victim_ned=None, seed=3):
    from arva_es.host_sim.loops.compiled_loop import simulate_compiled
    from arva_es.host_sim.flights.scenario import start_from_victim
    start = None if start_from_m is None else start_from_victim(design, start_from_m)
    return simulate_compiled(design, RUN_S, seed=seed, faults=faults, start_ned=start, locate=True,
                             victim_ned=victim_ned)


def _qualified_emi(design) -> FaultScenario:
    """The receiver's EMI (ball and bias) scaled to the level it is qualified for."""
    cfg = design.config
    return FaultScenario(emi_scale=cfg.arva.qualified_noise_max / cfg.sim.arva_noise_max)


def _changes(mode):
    return [int(mode[0])] + [int(m) for k, m in enumerate(mode[1:], 1) if m != mode[k - 1]]


def test_emi_alone_never_ends_the_strip_search(tuned_design, paper_design):
    """Victim 1 km away (no field), EMI at the qualified level for 600 s: the receiver hands
    over readings of EMI alone, the tuned mission strips the whole run; paper.toml's rule
    (any valid sample) leaves the strips on one of them."""
    far = tuned_design.geometry.plane_to_ned(np.array([1000.0, 0.0]))
    r = _fly(tuned_design, _qualified_emi(tuned_design), victim_ned=far)
    status = r.outputs["status"]
    assert np.all(status_mode(status) == MODE_STRIP)
    assert np.count_nonzero(status & STATUS_ARVA_FAINT) >= 60        # EMI readings above the receiver's cut
    assert not np.any(status & (STATUS_ARVA_ACCEPTED | STATUS_ARVA_PENDING))
    p = _fly(paper_design, _qualified_emi(paper_design), victim_ned=far)
    assert np.any(status_mode(p.outputs["status"]) != MODE_STRIP)


def test_a_victim_beyond_range_is_found_after_the_strip_search(tuned_design):
    """Start 100 m from the victim's projection (beyond the receiver's range in every
    orientation): no sample is used until the strips bring the victim into range, then the
    mission finds it (held within 0.5 m, host_sim/judging/outcome.py)."""
    r = _fly(tuned_design, start_from_m=100.0)
    d0 = np.linalg.norm(r.pos_ned[0] - tuned_design.geometry.victim_ned)
    assert d0 > tuned_design.config.sim.arva_range_m * 2 ** (1 / 3)
    proj = np.asarray(tuned_design.geometry.victim_projection_plane)
    out = dig_outcome(r, proj)
    assert out["t_signal_s"] > 60.0 and out["found"], out
    k = int(round(out["t_signal_s"] / r.dt))
    assert not np.any(r.outputs["status"][:k] & STATUS_ARVA_ACCEPTED)


def _waypoints(design):
    mis = design.config.mission
    n, dy = strip_lines(mis)
    x0, x1, y0 = mis.area_min_m[0], mis.area_max_m[0], mis.area_min_m[1]
    wps = []
    for line in range(n):
        y = y0 + line * dy
        wps += [(x0, y), (x1, y)] if line % 2 == 0 else [(x1, y), (x0, y)]
    return np.array(wps + wps[-2:0:-1])


def _reached(ref_plane, wps, within=0.5):
    """Indices of the strip waypoints the shaped reference passes within ``within`` m, in order."""
    d = np.linalg.norm(ref_plane[:, None, :] - wps[None, :, :], axis=2)
    near = np.flatnonzero(d.min(axis=1) <= within)
    out = []
    for k in near:
        j = int(np.argmin(d[k]))
        if not out or out[-1] != j:
            out.append(j)
    return out


def test_a_signal_lost_for_good_resumes_the_strip_where_it_was_left(tuned_design):
    """Out of range at the start, the strips find the signal; the receiver then falls silent
    for good 20 s later: SEEK -> HOLD -> STRIP after mission.strip_resume_s, and the strips go
    on to the waypoint they were flying to when the signal came (the cycle is not restarted)."""
    first = _fly(tuned_design, start_from_m=100.0)
    t_signal = dig_outcome(first, np.asarray(tuned_design.geometry.victim_projection_plane))["t_signal_s"]
    assert t_signal is not None and t_signal < RUN_S - 200.0
    silent = FaultScenario(faults=(Fault("arva_silence", t_signal + 20.0, float("inf")),))
    r = _fly(tuned_design, silent, start_from_m=100.0)
    mode = status_mode(r.outputs["status"])
    assert _changes(mode) == [MODE_STRIP, MODE_SEEK, MODE_HOLD, MODE_STRIP]
    k_seek = int(np.argmax(mode == MODE_SEEK))
    k_back = k_seek + int(np.argmax(mode[k_seek:] == MODE_STRIP))
    strong = ((r.outputs["status"][:k_back] & STATUS_ARVA_ACCEPTED) != 0) & (
        r.inputs["field_strength"][:k_back] >= np.float32(tuned_design.arva.detect_field))
    k_last = int(np.flatnonzero(strong)[-1])           # the last sample above the threshold
    assert k_last * r.dt <= t_signal + 20.0
    assert (k_back - k_last) * r.dt == pytest.approx(tuned_design.config.mission.strip_resume_s,
                                                     abs=1.5 * tuned_design.es.ts)
    wps = _waypoints(tuned_design)
    ref = r.outputs["ref_plane_m"].astype(float)
    before, after = _reached(ref[:k_seek], wps), _reached(ref[k_back:], wps)
    assert len(before) >= 1 and len(after) >= 2
    assert after[0] == before[-1] + 1, (before, after)


def quick_resume_flight(design):
    """The compiled flight of :func:`test_mil_and_sil_agree_through_detection_loss_and_resume`
    (tests/firmware/test_pil.py replays its inputs on the Cortex-M4F)."""
    from arva_es.host_sim.loops.compiled_loop import simulate_compiled
    silent = FaultScenario(faults=(Fault("arva_silence", 10.0, 9.0),))
    return simulate_compiled(design, 30.0, seed=2, faults=silent, locate=True)


def test_mil_and_sil_agree_through_detection_loss_and_resume(quick_resume_design):
    """MIL = SIL, every output and state word at every tick, over a flight from the paper's start
    (its field near the threshold: readings below it, counted ones and the strips waiting) with
    the receiver silent from 10 s to 19 s: first signal, HOLD, the strips resumed, readings
    below the threshold again."""
    from tests.conftest import require_module, require_tool
    require_tool("gcc", "the host C compiler builds the SIL library")
    require_module("cffi")
    from arva_es.host_sim.controllers.mil import MILController
    from arva_es.host_sim.controllers.sil import SILController
    from arva_es.host_sim.flights.compare import compare_sequences
    d = quick_resume_design
    r = quick_resume_flight(d)
    status = r.outputs["status"]
    assert _changes(status_mode(status)) == [MODE_STRIP, MODE_SEEK, MODE_HOLD, MODE_STRIP]
    for bit in (STATUS_ARVA_FAINT, STATUS_ARVA_PENDING, STATUS_ARVA_ACCEPTED):
        assert np.any(status & bit), bit
    res = compare_sequences(r.inputs, [MILController(d), SILController(d)])
    assert res.ticks == len(r.inputs) and res.pairs[0].mismatched_words == 0, res.pairs[0].as_dict()


@pytest.mark.slow
def test_mil_and_sil_agree_over_the_lost_for_good_flight(tuned_design):
    """MIL = SIL, every output and state word at every tick, over the 600 s flight of
    :func:`test_a_signal_lost_for_good_resumes_the_strip_where_it_was_left` (the strips from
    out of range, the first signal, the receiver silent for good, HOLD, the strips resumed)."""
    from tests.conftest import require_module, require_tool
    require_tool("gcc", "the host C compiler builds the SIL library")
    require_module("cffi")
    from arva_es.host_sim.controllers.mil import MILController
    from arva_es.host_sim.controllers.sil import SILController
    from arva_es.host_sim.flights.compare import compare_sequences
    first = _fly(tuned_design, start_from_m=100.0)
    t_signal = dig_outcome(first, np.asarray(tuned_design.geometry.victim_projection_plane))["t_signal_s"]
    silent = FaultScenario(faults=(Fault("arva_silence", t_signal + 20.0, float("inf")),))
    r = _fly(tuned_design, silent, start_from_m=100.0)
    assert _changes(status_mode(r.outputs["status"])) == [MODE_STRIP, MODE_SEEK, MODE_HOLD, MODE_STRIP]
    res = compare_sequences(r.inputs, [MILController(tuned_design), SILController(tuned_design)])
    assert res.ticks == len(r.inputs) and res.pairs[0].mismatched_words == 0, res.pairs[0].as_dict()
