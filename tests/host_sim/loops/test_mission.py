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
                                         STATUS_DIG_OVER, STATUS_DIG_REFUSED, STATUS_MODE_SHIFT)
from arva_es.host_sim.controllers.mil import MILController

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
    """Out of receiver range at the start: strips until the first valid sample, then ES and DIG."""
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
