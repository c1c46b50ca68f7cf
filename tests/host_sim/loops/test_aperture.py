"""The aperture pattern (firmware/CONTROLLER.md, "Aperture pattern"): the mission transitions in
the numpy reference, and flights of deep victims in the compiled loop and MIL = SIL."""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest

from arva_es.codegen.layout import STATUS_APERTURE, status_mode
from arva_es.design.aperture import pattern_radius, pattern_steps
from arva_es.host_sim.campaigns.run import fly_and_judge, run_design
from arva_es.host_sim.campaigns.spec import RunScenario, parse_spec
from arva_es.host_sim.controllers.mil import MILController
from arva_es.host_sim.controllers.protocol import INPUT_DTYPE, MODE_DIG, MODE_SEEK, STATUS_DIG_REFUSED
from tests.conftest import require_tool

f32 = np.float32

#: Two runs of the default campaign spec without faults, victims buried 15.1 and 15.7 m below
#: the search plane: with paper.toml their fits stay above the DIG radius to the end.
DEEP_RUNS = {
    "15.1 m": {"emi_scale": 0.5285467042586198, "faults": [], "noise_scale": 0.09841599048590854,
               "noise_sigma": [0.02, 0.05, 0.005, 0.01], "run": 40, "sim_seed": 2068335886,
               "start_offset_ned_m": [0.059518258570448124, 0.36683865340615185, -0.37418160699875647],
               "start_velocity_ned_mps": [-0.90806365749729, -0.7414552366564264, -0.049772273118697474],
               "transmitter_rpy_rad": [0.0, -1.3734081324354335, -2.2994478314208022],
               "victim_ned_m": [-14.137568898832738, -16.3120315431454, 27.628080887946656],
               "victim_plane_m": [-37.07936509260987, -1.537537737119708, 15.103041853519342],
               "wind_ned_mps": [3.044865151735385, 1.8016217793487186, -0.12253307005798952]},
    "15.7 m": {"emi_scale": 2.3973645459372257, "faults": [], "noise_scale": 1.2794643396369363,
               "noise_sigma": [0.02, 0.05, 0.005, 0.01], "run": 25, "sim_seed": 1632997039,
               "start_offset_ned_m": [0.028071643872139562, 0.5672186123851655, -0.12832206095943932],
               "start_velocity_ned_mps": [0.5137208272428313, -0.42571697474539527, -0.10939328700326559],
               "transmitter_rpy_rad": [0.0, 0.6802917083361687, -2.482850989140191],
               "victim_ned_m": [19.558925621398323, 21.77121971500003, -7.639934466442804],
               "victim_plane_m": [24.724311506110926, 1.5642744811720088, 15.655306485408705],
               "wind_ned_mps": [2.5206176923388015, -4.45858422424299, 0.23425477146255075]},
}

#: The flown orbit radius agrees with pattern_radius at the victim's true depth within this
#: fraction (firmware/CONTROLLER.md, "Aperture pattern"): the fit's depth error when the
#: pattern starts (up to 6 % in the 20 deepest runs of the default campaign) plus the shaper's
#: lag on the orbit (about 0.1 m).
RADIUS_MARGIN = 0.07


@pytest.fixture(scope="module")
def spec():
    return parse_spec((resources.files("arva_es.configs") / "campaign-default.toml").read_text(encoding="utf-8"))


@pytest.fixture
def mil(aperture_design):
    return MILController(aperture_design)


def _set(mil, **words):
    st = mil.state()
    for name, value in words.items():
        st[name] = value
    mil.set_state(st)


def _offer(xy=(10.0, 0.0), radius=1.0, depth=12.0):
    inp = np.zeros((), INPUT_DTYPE)
    inp["dig_valid"] = 1
    inp["dig_plane_m"] = xy
    inp["dig_radius_m"] = radius
    inp["dig_depth_m"] = depth
    return inp.reshape(1).view(np.float32)


@pytest.mark.parametrize("depth, expected", [(12.0, 12.0), (1.0, 4.0), (1e3, 20.0), (float("nan"), 4.0),
                                             (float("-inf"), 4.0)])
def test_an_unconfident_fit_starts_the_pattern_around_its_dig_point(mil, aperture_design, depth, expected):
    mis = aperture_design.config.mission
    _set(mil, mode=MODE_SEEK, ref_plane=(f32(0.0), f32(0.0)))
    assert mil.mission_update(_offer(depth=depth)) == STATUS_DIG_REFUSED
    st = mil.state()
    assert st["mode"] == MODE_SEEK and st["aperture"] == pattern_steps(mis, aperture_design.es.ts) > 0
    assert tuple(st["ap_centre"]) == (f32(10.0), f32(0.0)) and st["ap_radius"] == f32(expected)
    assert tuple(st["ap_dir"]) == (f32(-1.0), f32(0.0))         # entered from the reference's side
    assert st["ap_radius"] == f32(pattern_radius(mis, depth))


@pytest.mark.parametrize("offer", [dict(radius=3.01), dict(radius=float("nan")), dict(radius=1e30),
                                   dict(xy=(31.0, 0.0))], ids=str)
def test_a_fit_too_vague_or_too_far_starts_no_pattern(mil, offer):
    _set(mil, mode=MODE_SEEK)
    before = mil.state()
    assert mil.mission_update(_offer(**offer)) == STATUS_DIG_REFUSED
    assert mil.state().tobytes() == before.tobytes()


def test_the_pattern_is_off_in_the_paper_configuration(paper_design):
    mil = MILController(paper_design)
    _set(mil, mode=MODE_SEEK)
    before = mil.state()
    assert mil.mission_update(_offer()) == STATUS_DIG_REFUSED
    assert mil.state().tobytes() == before.tobytes()


def test_the_pattern_orbits_then_seeks_again_and_waits_before_the_next(mil, aperture_design):
    mis = aperture_design.config.mission
    n = pattern_steps(mis, aperture_design.es.ts)
    _set(mil, mode=MODE_SEEK, ref_plane=(f32(0.0), f32(0.0)), settled=2, alpha_u_prev=f32(20.0))
    mil.mission_update(_offer(xy=(12.0, 0.0), depth=12.0))
    points = []
    for _ in range(n):
        mil.es_step()
        st = mil.state()
        points.append(st["ref_plane"] + st["delta"])
    st = mil.state()
    assert st["aperture"] == -n and st["settled"] == 0 and st["alpha_u_prev"] == 0.0 and st["speed"] == 0.0
    r = np.linalg.norm(np.asarray(points, dtype=float) - [12.0, 0.0], axis=1)
    assert np.all(r[5:] == pytest.approx(12.0, abs=1e-3))        # on the orbit once it caught up
    steps = np.linalg.norm(np.diff(np.asarray(points, dtype=float), axis=0), axis=1)
    assert steps.max() <= aperture_design.shaper.v_max * aperture_design.es.ts * (1 + 1e-6)
    assert steps[10:].max() == pytest.approx(mis.aperture_speed_mps * aperture_design.es.ts, rel=1e-3)
    # the hold-off: no new pattern until it has counted back to zero
    mil.mission_update(_offer(xy=(12.0, 0.0)))
    assert mil.state()["aperture"] == -n
    for _ in range(n):
        mil.es_step()
    assert mil.state()["aperture"] == 0
    _set(mil, mode=MODE_SEEK, since_y=0, ref_plane=(f32(0.0), f32(0.0)))   # seeking, the signal there
    mil.mission_update(_offer(xy=(12.0, 0.0)))
    assert mil.state()["aperture"] == n


def test_a_confident_fit_ends_the_pattern_in_dig(mil, aperture_design):
    _set(mil, mode=MODE_SEEK)
    mil.mission_update(_offer())
    assert mil.state()["aperture"] > 0
    assert mil.mission_update(_offer(radius=aperture_design.config.mission.dig_radius_m)) == 0
    st = mil.state()
    assert st["mode"] == MODE_DIG and st["aperture"] == 0


@pytest.mark.parametrize("name", list(DEEP_RUNS))
def test_a_deep_victim_withheld_without_the_pattern_is_found_with_it(paper_design, aperture_design, spec, name):
    require_tool("gcc")
    scenario = RunScenario.from_json(DEEP_RUNS[name])
    without, _, _ = fly_and_judge(paper_design, spec, scenario)
    assert without["mission_outcome"] == "withheld", without["mission_reason"]
    judged, result, _ = fly_and_judge(aperture_design, spec, scenario)
    assert judged["mission_outcome"] == "found", judged["mission_reason"]
    status = result.outputs["status"]
    on = np.nonzero(status & STATUS_APERTURE)[0]
    assert len(on) and status_mode(status[-1]) == MODE_DIG
    # the orbit flown: the reference's distance from the fit's dig point at the start, after
    # the first quarter of the pattern (catching up), against the radius at the true depth
    centre = result.inputs["dig_plane_m"][on[0]]
    flown = np.linalg.norm(result.outputs["ref_plane_m"][on[len(on) // 4:]] - centre, axis=1)
    mis = aperture_design.config.mission
    predicted = pattern_radius(mis, scenario.victim_plane_m[2])
    assert np.all(np.abs(flown - predicted) <= RADIUS_MARGIN * predicted), (flown.min(), flown.max(), predicted)
    assert predicted <= pattern_radius(mis, mis.aperture_design_depth_m)   # the design check's bound


def test_mil_equals_sil_over_a_flight_with_the_pattern(aperture_design):
    require_tool("gcc")
    from arva_es.host_sim.controllers.sil import SILController
    from arva_es.host_sim.flights.compare import compare_closed_loop

    class Recorder:
        """The SIL, remembering the status words it returned."""

        def __init__(self, design):
            self.inner, self.name, self.status = SILController(design), "sil", []

        def reset(self):
            self.inner.reset()

        def state(self):
            return self.inner.state()

        def tick(self, inp):
            out = self.inner.tick(inp)
            self.status.append(int(out["status"]))
            return out

    design = run_design(aperture_design, RunScenario.from_json(DEEP_RUNS["15.1 m"]))
    sil = Recorder(design)
    result = compare_closed_loop(design, [sil, MILController(design)], 100.0, seed=3)
    for pair in result.pairs:
        assert pair.mismatched_words == 0, pair.as_dict()
    status = np.asarray(sil.status, dtype=np.uint32)
    on = np.nonzero(status & STATUS_APERTURE)[0]
    # the compared flight flies the pattern (from 57 s) and enters DIG from it (at 95.7 s)
    assert len(on) > 2500 and status_mode(status[on[-1] + 1]) == MODE_DIG


@pytest.mark.parametrize("depth", [12.0, float("nan"), float("inf"), float("-inf"), 1e-30, 3e38])
@pytest.mark.parametrize("where", ["beside", "on the centre", "1e-20 off"])
@pytest.mark.parametrize("aperture", [0, 2**31 - 1, -2**31, 601, -601])
def test_mil_equals_sil_on_the_pattern_start_and_hostile_words(aperture_design, depth, where, aperture):
    """One tick (mission update, ES step) from SEEK with an unconfident offer: the start's
    branches (a NaN, infinite or tiny depth; the reference on the centre) and the sanitiser
    of a corrupted counter give the same bits in C and in the reference."""
    require_tool("gcc")
    from arva_es.host_sim.controllers.sil import SILController
    from tests.host_sim.controllers.test_mil import hover_input
    sil, mil = SILController(aperture_design), MILController(aperture_design)
    inp = hover_input(aperture_design)
    mil.tick(inp)                                        # started, the ES reference at the vehicle
    st = mil.state()
    st["mode"], st["tick"], st["since_y"], st["aperture"] = MODE_SEEK, 0, 0, aperture
    ref = st["ref_plane"].astype(float) + st["delta"].astype(float)
    centre = {"beside": ref + [7.0, -3.0], "on the centre": ref, "1e-20 off": ref + [1e-20, 0.0]}[where]
    inp["dig_valid"], inp["dig_radius_m"], inp["dig_depth_m"] = 1, 1.0, depth
    inp["dig_plane_m"] = centre
    for impl in (sil, mil):
        impl.set_state(st)
    for _ in range(3):
        assert sil.tick(inp).tobytes() == mil.tick(inp).tobytes()
        assert sil.state().tobytes() == mil.state().tobytes()
    after = mil.state()
    assert -600 <= after["aperture"] <= 600 and np.all(np.isfinite(after["ref_plane"]))
