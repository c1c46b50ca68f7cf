"""The localisation flown under the fault kinds of host_sim/plant/faults.py, in the mission: the dig
point is produced or honestly withheld, never confidently wrong (no dig point held in DIG
farther than host_sim/judging/outcome.py's WRONG_M from the transmitter's projection)."""

import math

import numpy as np
import pytest

from arva_es.host_sim.plant.faults import Fault, FaultScenario
from tests.conftest import require_tool

S = FaultScenario
#: (scenario, must the run end over the dig point?) - onsets during the ES (40 s) or in DIG
#: (130 s; the paper mission enters DIG at about 100 s).
CASES = {
    "position_step_5m_in_dig": (S(faults=(Fault("position_step", 130.0, magnitude=5.0, vector=(1.0, 1.0, 0.0)),)), True),
    "position_reset_5m_in_dig": (S(faults=(Fault("position_reset", 130.0, magnitude=5.0, vector=(1.0, 1.0, 0.0)),)), True),
    "position_glitch_5m_3s": (S(faults=(Fault("position_glitch", 60.0, 3.0, magnitude=5.0, vector=(0.0, 1.0, 0.0)),)), True),
    "nav_invalid_all_0.5s": (S(faults=(Fault("nav_invalid_all", 40.3, 0.5),)), True),
    "posvel_invalid_20s": (S(faults=(Fault("posvel_invalid", 40.0, 20.0),)), True),
    "frozen_2s": (S(faults=(Fault("frozen_measurements", 40.0, 2.0),)), True),
    "arva_silence_forever_in_dig": (S(faults=(Fault("arva_silence", 130.0, math.inf),)), True),
    "arva_outlier_x10_10s": (S(faults=(Fault("arva_outlier", 40.0, 10.0, magnitude=10.0),)), False),
    "arva_outlier_x1.3_60s": (S(faults=(Fault("arva_outlier", 30.0, 60.0, magnitude=1.3),)), False),
    "arva_outlier_max_field_10s": (S(faults=(Fault("arva_outlier", 40.0, 10.0, variant="max_field"),)), False),
    "arva_outlier_nan_10s": (S(faults=(Fault("arva_outlier", 40.0, 10.0, variant="nan"),)), True),
    "emi_3x": (S(emi_scale=3.0), False),
}
#: Cases confidently wrong in true coordinates, with what happens: each an open failure
#: (strict: the test fails once the case passes, so that the mark goes).
KNOWN_WRONG: dict[str, str] = {}


@pytest.fixture(scope="module")
def sil(paper_design):
    require_tool("gcc", "SIL compiles the generated C")
    from arva_es.host_sim.controllers.sil import SILController
    return SILController(paper_design)


@pytest.mark.slow
@pytest.mark.parametrize("case", [pytest.param(c, marks=[pytest.mark.xfail(strict=True, reason=KNOWN_WRONG[c])]
                                               if c in KNOWN_WRONG else []) for c in sorted(CASES)])
def test_dig_point_under_faults_is_right_or_withheld(paper_design, sil, case):
    from arva_es.host_sim.loops.closed_loop import simulate
    from arva_es.host_sim.judging.outcome import WRONG_M, dig_outcome
    from arva_es.host_sim.loops.locate_run import LocateFeed
    scenario, must_find = CASES[case]
    run = simulate(paper_design, sil, 200.0, seed=1, faults=scenario, locate=LocateFeed(paper_design))
    proj = np.asarray(paper_design.geometry.victim_projection_plane)
    out = dig_outcome(run, proj)
    assert out["dig_outcome"] != "confidently_wrong", out
    assert out["max_held_error_m"] is None or out["max_held_error_m"] <= WRONG_M
    if must_find:
        assert out["dig_outcome"] == "found", out
