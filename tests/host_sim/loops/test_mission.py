"""The mission state machine (firmware/CONTROLLER.md, "Mission"): strip search, ES, DIG.

Unit tests drive the numpy reference step by step (it is bit-exact with the C, see
test_sil.py and test_compare.py); the closed-loop tests fly the whole mission in SIL.
"""

from __future__ import annotations

import numpy as np
import pytest
from arva_es.codegen.layout import status_mode

from arva_es.design.config import strip_lines
from arva_es.host_sim.controllers.protocol import (INPUT_DTYPE, MODE_DIG, MODE_HOLD, MODE_SEEK, MODE_STRIP,
                                         STATUS_ARVA_ACCEPTED, STATUS_ARVA_FAINT, STATUS_ARVA_GATED,
                                         STATUS_ARVA_PENDING, STATUS_ARVA_REJECTED, STATUS_DIG_OVER,
                                         STATUS_DIG_REFUSED, STATUS_MODE_SHIFT)
from arva_es.host_sim.controllers.mil import MILController, cbrtf

f32 = np.float32


@pytest.fixture
def mil(paper_design):
    return MILController(paper_design)


def _set(mil, **words):
    st = mil.state()
    for name, value in words.items():
        st[name] = value
    mil.set_state(st)


def _offer(valid=1, xy=(1.0, 2.0), radius=0.1):
    inp = np.zeros((), INPUT_DTYPE)
    inp["dig_valid"] = valid
    inp["dig_plane_m"] = xy
    inp["dig_radius_m"] = radius
    return inp.reshape(1).view(np.float32)


def _expected_waypoints(mis):
    n, dy = strip_lines(mis)
    x0, x1, y0 = f32(mis.area_min_m[0]), f32(mis.area_max_m[0]), f32(mis.area_min_m[1])
    out = []
    for line in range(n):
        y = y0 + f32(line) * f32(dy)
        out += [(x0, y), (x1, y)] if line % 2 == 0 else [(x1, y), (x0, y)]
    return out


def test_strip_search_flies_every_line_there_and_back(mil, paper_design):
    mis = paper_design.config.mission
    wps = _expected_waypoints(mis)
    assert len(wps) == 2 * strip_lines(mis)[0] and wps[1][1] - wps[0][1] == 0
    expected = wps + wps[-2:0:-1] + wps[:3]          # there, back (no repeat at the ends), again
    _set(mil, ref_plane=wps[0], since_y=paper_design.es.timeout_steps)
    reached, last = [], None
    step = f32(mis.strip_speed_mps * paper_design.es.ts)
    for _ in range(40000):
        before = mil.state()["strip_wp"]
        mil.es_step()
        st = mil.state()
        d = np.hypot(float(st["delta"][0]), float(st["delta"][1]))
        assert d <= float(step) * (1 + 1e-6) and st["mode"] == MODE_STRIP
        if st["strip_wp"] != before:
            last = (st["ref_plane"][0] + st["delta"][0], st["ref_plane"][1] + st["delta"][1])
            reached.append(last)
            if len(reached) == len(expected):
                break
    assert reached == expected


def test_first_valid_sample_ends_the_strip_where_the_reference_is(mil, paper_design):
    for _ in range(paper_design.es.timeout_steps + 30):
        mil.es_step()
    st = mil.state()
    assert st["mode"] == MODE_STRIP and st["ref_plane"][0] < 0.0
    mil.arva_sample(f32(1e-5))
    assert mil.state()["mode"] == MODE_SEEK
    mil.es_step()
    after = mil.state()
    assert after["ref_plane"][0] == st["ref_plane"][0] + st["delta"][0]    # continues from there
    assert after["speed"] > 0.0


@pytest.mark.parametrize("mode", [MODE_SEEK, MODE_HOLD])
def test_a_confident_dig_point_starts_dig_from_seek_and_hold(mil, paper_design, mode):
    _set(mil, mode=mode, ref_plane=(f32(0.0), f32(0.0)))
    assert mil.mission_update(_offer(radius=paper_design.config.mission.dig_radius_m)) == 0
    st = mil.state()
    assert st["mode"] == MODE_DIG and tuple(st["dig_target"]) == (f32(1.0), f32(2.0))


@pytest.mark.parametrize("offer", [
    dict(radius=0.36), dict(radius=float("nan")), dict(radius=float("inf")), dict(radius=-0.1),
    dict(xy=(float("nan"), 0.0)), dict(xy=(float("inf"), 0.0)), dict(xy=(31.0, 0.0)),
    dict(xy=(1e30, 0.0))], ids=str)
def test_an_unconfident_or_implausible_dig_point_is_refused(mil, offer):
    _set(mil, mode=MODE_SEEK)
    before = mil.state()
    assert mil.mission_update(_offer(**offer)) == STATUS_DIG_REFUSED
    assert mil.state().tobytes() == before.tobytes()


def test_no_offer_changes_nothing_and_strip_refuses_offers(mil):
    _set(mil, mode=MODE_SEEK)
    before = mil.state()
    assert mil.mission_update(_offer(valid=0)) == 0 and mil.state().tobytes() == before.tobytes()
    _set(mil, mode=MODE_STRIP)
    assert mil.mission_update(_offer()) == STATUS_DIG_REFUSED and mil.state()["mode"] == MODE_STRIP


def test_dig_follows_a_confident_point_and_withdraws_to_seek_from_zero(mil, paper_design):
    mis = paper_design.config.mission
    _set(mil, mode=MODE_DIG, dig_target=(f32(1.0), f32(2.0)), speed=f32(3.6), alpha_e=f32(-1.0),
         alpha_u_prev=f32(20.0))
    assert mil.mission_update(_offer(xy=(1.5, 2.5), radius=mis.dig_radius_m)) == 0       # refined
    st = mil.state()
    assert st["mode"] == MODE_DIG and tuple(st["dig_target"]) == (f32(1.5), f32(2.5))
    assert mil.mission_update(_offer(xy=(1.2, 2.2), radius=mis.dig_release_radius_m)) == 0   # held
    st = mil.state()
    assert st["mode"] == MODE_DIG and tuple(st["dig_target"]) == (f32(1.5), f32(2.5))
    for offer in (dict(radius=1.01 * mis.dig_release_radius_m), dict(valid=0), dict(radius=float("nan")),
                  dict(xy=(40.0, 0.0)), dict(xy=(1.5 + 1.01 * mis.dig_release_radius_m, 2.5), radius=0.01)):
        _set(mil, mode=MODE_DIG, speed=f32(3.6), dig_target=(f32(1.5), f32(2.5)))
        assert mil.mission_update(_offer(**offer)) == STATUS_DIG_REFUSED
        st = mil.state()
        assert st["mode"] == MODE_SEEK and st["speed"] == 0.0 and st["alpha_e"] == 0.0
        assert st["alpha_u_prev"] == 0.0


def test_dig_flies_to_the_point_and_holds_through_a_signal_loss(mil, paper_design):
    _set(mil, mode=MODE_DIG, dig_target=(f32(3.0), f32(-4.0)), since_y=paper_design.es.timeout_steps)
    hold_step = f32(paper_design.es.hold_step_m)
    for _ in range(40):
        mil.es_step()
        st = mil.state()
        assert st["mode"] == MODE_DIG
        assert np.hypot(float(st["delta"][0]), float(st["delta"][1])) <= float(hold_step) * (1 + 1e-6)
    assert tuple(st["ref_plane"] + st["delta"]) == (f32(3.0), f32(-4.0))


def _start_ned(design, plane_xy):
    geo = design.geometry
    return geo.plane_rotation @ np.array([plane_xy[0], plane_xy[1], 0.0]) + geo.plane_origin


def _modes(result):
    return status_mode(result.outputs["status"])


@pytest.mark.slow
def test_paper_mission_reaches_the_dig_point(paper_design):
    """The paper scenario: the first sample is valid (no strip), ES, then DIG within 120 s."""
    from arva_es.host_sim.flights.scenario import run_scenario
    result, m = run_scenario(paper_design, "sil", 160.0, 1, None, figures=False)
    assert m["t_signal_s"] == 0.0 and m["phases"][0]["phase"] == "seek"
    assert m["t_dig_entry_s"] is not None and m["t_dig_entry_s"] <= 120.0, m["phases"]
    assert m["phase_final"] == "dig" and m["dig_hover_error_m"] < 0.5, m
    assert m["dig_point_error_m"] < 0.5 and m["final_radius_m"] <= paper_design.config.mission.dig_release_radius_m
    assert np.any(result.outputs["status"] & STATUS_DIG_OVER)
    # the ES figures are those of the ES phase: it had settled around p* before DIG
    assert m["t_box5_s"] is not None and m["t_box5_s"] < m["t_dig_entry_s"]


@pytest.mark.slow
def test_strip_search_finds_the_signal_100_m_from_the_victim(paper_design):
    """Out of receiver range at the start: strips until the first valid sample (paper.toml's
    rule), then ES and DIG."""
    from arva_es.host_sim.flights.scenario import run_scenario
    proj = np.asarray(paper_design.geometry.victim_projection_plane)
    start = _start_ned(paper_design, (proj[0] - 100.0, proj[1]))
    result, m = run_scenario(paper_design, "sil", 480.0, 2, None, figures=False, start_ned=start)
    modes = _modes(result)
    assert modes[0] == MODE_STRIP and m["t_signal_s"] is not None and m["t_signal_s"] > 10.0
    k = int(round(m["t_signal_s"] / result.dt))
    dist = np.linalg.norm(result.pos_ned[k] - paper_design.geometry.victim_ned)
    assert dist <= paper_design.config.sim.arva_range_m * 2 ** (1 / 3)     # heard within range
    assert not np.any(result.inputs["field_strength"][:k][result.inputs["arva_new"][:k] != 0] > 0)
    assert m["t_dig_entry_s"] is not None and m["phase_final"] == "dig", m["phases"]
    assert m["dig_point_error_m"] < 0.5 and m["dig_hover_error_m"] < 0.5, m


@pytest.mark.parametrize("value", ["-1", "nan", "inf", "1001"])
def test_cli_rejects_a_bad_start_distance(value, capsys):
    from arva_es import cli
    assert cli.main(["sim", "--start-distance", value, "--duration", "1"]) == 2
    assert "--start-distance" in capsys.readouterr().err


# ----------------------------------------------------------------- first signal and resume

@pytest.fixture
def tuned_mil(tuned_design):
    return MILController(tuned_design)


def test_the_tuned_first_signal_stands_above_the_qualified_emi_floor(tuned_design):
    """The threshold the shipped tuning flies is above any reading of EMI alone at the
    qualified level (ball plus bias), and more than one reading is needed."""
    a, mis = tuned_design.arva, tuned_design.config.mission
    assert a.detect_field > a.emi_floor > tuned_design.config.arva.qualified_noise_max
    assert mis.detect_samples >= 2
    assert tuned_design.es.resume_steps > tuned_design.es.timeout_steps


def test_readings_within_the_emi_floor_never_end_the_strip(tuned_mil, tuned_design):
    below = f32(tuned_design.arva.detect_field) * f32(0.999)
    for _ in range(100):
        assert tuned_mil.arva_sample(below) == STATUS_ARVA_FAINT
    st = tuned_mil.state()
    assert st["mode"] == MODE_STRIP and st["detect"] == 0 and st["have_y"] == 0 and st["since_y"] == 0


def test_the_first_signal_needs_readings_within_the_window(tuned_mil, tuned_design):
    """DETECT_SAMPLES readings above the threshold, each within DWELL_STEPS ES steps of the one
    before: readings within the floor or of no signal between them do not count either way, the
    strips wait for the next one, and a window that runs out starts the count again; the last
    reading starts the filter at steady state."""
    n, es = tuned_design.config.mission.detect_samples, tuned_design.es
    strong = f32(4.0 * tuned_design.arva.detect_field)
    faint = f32(0.5 * tuned_design.arva.detect_field)
    _set(tuned_mil, since_y=es.timeout_steps, ref_plane=(f32(-10.0), f32(0.0)))
    for _ in range(n - 1):
        assert tuned_mil.arva_sample(strong) == STATUS_ARVA_PENDING
        for breaker in (faint, f32(0.0), f32("nan")):
            assert tuned_mil.arva_sample(breaker) in (STATUS_ARVA_FAINT, STATUS_ARVA_REJECTED)
        for _ in range(es.dwell_steps - 1):                       # the strips wait
            tuned_mil.es_step()
            st = tuned_mil.state()
            assert st["mode"] == MODE_STRIP and st["dwell"] > 0 and not np.any(st["delta"] != 0.0)
    tuned_mil.es_step()                                            # the window runs out
    st = tuned_mil.state()
    assert st["dwell"] == 0 and np.any(st["delta"] != 0.0)         # the strips go on
    assert tuned_mil.arva_sample(strong) == STATUS_ARVA_PENDING     # counted anew
    assert tuned_mil.state()["detect"] == 1
    for _ in range(n - 2):
        assert tuned_mil.arva_sample(strong) == STATUS_ARVA_PENDING
        tuned_mil.es_step()
    assert tuned_mil.arva_sample(strong) == STATUS_ARVA_ACCEPTED
    st = tuned_mil.state()
    y = f32(1.0) / cbrtf(strong)
    assert st["mode"] == MODE_SEEK and st["have_y"] == 1 and st["faint"] == 0
    assert st["y_f"] == y and st["lp_u_prev"] == y and st["lp_e"] == 0.0


def test_the_paper_rule_is_one_valid_sample(mil):
    """configs/paper.toml keeps the paper's rule: its first valid sample, however weak, ends STRIP."""
    assert mil.arva_sample(f32(2e-9)) == STATUS_ARVA_ACCEPTED and mil.state()["mode"] == MODE_SEEK


def _seeking(mil, design, strip_wp=7):
    """A SEEK state in mid-search: the strip was left at strip_wp, the signal just seen."""
    mil.reset()
    _set(mil, mode=MODE_SEEK, have_y=1, since_y=0, faint=0, strip_wp=strip_wp, started=1,
         alpha_u_prev=f32(design.es.alpha_max), speed=f32(1.0), settled=1)


@pytest.mark.parametrize("feed", ["silent", "faint"])
def test_a_signal_lost_for_good_resumes_the_strip_where_it_was_left(tuned_mil, tuned_design, feed):
    """No reading above the threshold for RESUME_STEPS ES steps: silent (SEEK -> HOLD -> STRIP)
    or EMI-dominated readings that keep the ES seeking (SEEK -> STRIP); strip_wp carries on."""
    es = tuned_design.es
    _seeking(tuned_mil, tuned_design)
    faint = f32(0.5 * tuned_design.arva.detect_field)
    modes = []
    for k in range(es.resume_steps):
        if feed == "faint" and k % 10 == 0:
            assert tuned_mil.arva_sample(faint) in (STATUS_ARVA_ACCEPTED, STATUS_ARVA_GATED)
        tuned_mil.es_step()
        modes.append(int(tuned_mil.state()["mode"]))
    st = tuned_mil.state()
    assert modes[-1] == MODE_STRIP and modes[-2] != MODE_STRIP
    assert (MODE_HOLD in modes) == (feed == "silent")
    assert st["strip_wp"] == 7 and st["dwell"] == 0 and st["settled"] == 0
    assert st["alpha_e"] == 0.0 and st["alpha_u_prev"] == 0.0 and st["speed"] == 0.0
    step = f32(tuned_design.config.mission.strip_speed_mps * es.ts)
    assert np.hypot(float(st["delta"][0]), float(st["delta"][1])) == pytest.approx(float(step), rel=1e-6)
    # the strips go on from there without waiting, and the next first signal seeks again
    tuned_mil.es_step()
    assert tuned_mil.state()["mode"] == MODE_STRIP and np.any(tuned_mil.state()["delta"] != 0.0)
    strong = f32(4.0 * tuned_design.arva.detect_field)
    for _ in range(tuned_design.config.mission.detect_samples):
        status = tuned_mil.arva_sample(strong)
    assert status == STATUS_ARVA_ACCEPTED and tuned_mil.state()["mode"] == MODE_SEEK


def test_a_signal_above_the_threshold_keeps_the_search_and_dig_ignores_the_count(tuned_mil, tuned_design):
    es = tuned_design.es
    _seeking(tuned_mil, tuned_design)
    strong = f32(4.0 * tuned_design.arva.detect_field)
    for k in range(3 * es.resume_steps):
        if k % 10 == 0:
            tuned_mil.arva_sample(strong)
        tuned_mil.es_step()
        assert tuned_mil.state()["mode"] == MODE_SEEK
    _set(tuned_mil, mode=MODE_DIG, faint=es.resume_steps - 1, since_y=es.timeout_steps)
    for _ in range(2 * es.resume_steps):
        tuned_mil.es_step()
    assert tuned_mil.state()["mode"] == MODE_DIG
    assert tuned_mil.mission_update(_offer(valid=0)) == STATUS_DIG_REFUSED     # withdrawn
    assert tuned_mil.state()["mode"] == MODE_SEEK and tuned_mil.state()["faint"] == 0
