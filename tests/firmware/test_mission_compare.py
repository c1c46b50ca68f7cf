"""MIL = SIL = PIL, every output and state word at every tick, over a 600 s mission that
flies every phase: strip search from 100 m out of receiver range, extremum seeking (with
signal losses at the range edge: HOLD), DIG over the localisation's dig point; and over a
flight that flies the aperture pattern into DIG."""

import numpy as np
import pytest
from arva_es.codegen.layout import status_mode

from tests.conftest import require_module, require_tool

pytestmark = [pytest.mark.arm, pytest.mark.slow]


def test_600s_mission_every_phase_bit_exact(paper_design):
    require_tool("gcc")
    require_tool("arm-none-eabi-gcc", "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi")
    require_module("unicorn")
    from arva_es.firmware.pil import PILController
    from arva_es.host_sim.flights.compare import compare_closed_loop
    from arva_es.host_sim.controllers.protocol import MODE_DIG
    from arva_es.host_sim.controllers.mil import MILController
    from arva_es.host_sim.flights.scenario import start_from_victim
    from arva_es.host_sim.controllers.sil import SILController
    sil = SILController(paper_design)
    result = compare_closed_loop(paper_design, [sil, MILController(paper_design), PILController(paper_design)],
                                 600.0, seed=2, start_ned=start_from_victim(paper_design, 100.0))
    assert result.ticks == 600 * paper_design.rates.llc_hz
    for pair in result.pairs:
        assert pair.mismatched_words == 0, pair.as_dict()
    assert int(sil.state()["mode"]) == MODE_DIG    # the phases: test_mission_phases_of_the_compared_flight


def test_mission_phases_of_the_compared_flight(paper_design):
    """The same flight as above (SIL only): it does go through STRIP, SEEK, HOLD and DIG."""
    require_tool("gcc")
    from arva_es.host_sim.loops.closed_loop import simulate
    from arva_es.host_sim.controllers.protocol import MODE_DIG, MODE_HOLD, MODE_SEEK, MODE_STRIP, STATUS_MODE_SHIFT
    from arva_es.host_sim.loops.locate_run import LocateFeed
    from arva_es.host_sim.flights.scenario import start_from_victim
    from arva_es.host_sim.controllers.sil import SILController
    run = simulate(paper_design, SILController(paper_design), 600.0, seed=2,
                   start_ned=start_from_victim(paper_design, 100.0), locate=LocateFeed(paper_design))
    modes = set(status_mode(run.outputs["status"]).tolist())
    assert modes == {MODE_STRIP, MODE_SEEK, MODE_HOLD, MODE_DIG}


def test_aperture_pattern_flight_bit_exact(aperture_design):
    """MIL = SIL = PIL over the flight of a victim 15.1 m deep that flies the aperture pattern
    from 57 s and enters DIG from it at 95.7 s (tests/host_sim/loops/test_aperture.py)."""
    require_tool("gcc")
    require_tool("arm-none-eabi-gcc", "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi")
    require_module("unicorn")
    from arva_es.firmware.pil import PILController
    from arva_es.host_sim.campaigns.run import run_design
    from arva_es.host_sim.campaigns.spec import RunScenario
    from arva_es.host_sim.controllers.mil import MILController
    from arva_es.host_sim.controllers.protocol import MODE_DIG
    from arva_es.host_sim.controllers.sil import SILController
    from arva_es.host_sim.flights.compare import compare_closed_loop
    from tests.host_sim.loops.test_aperture import DEEP_RUNS
    design = run_design(aperture_design, RunScenario.from_json(DEEP_RUNS["15.1 m"]))
    sil = SILController(design)
    result = compare_closed_loop(design, [sil, MILController(design), PILController(design)], 100.0, seed=3)
    for pair in result.pairs:
        assert pair.mismatched_words == 0, pair.as_dict()
    assert int(sil.state()["mode"]) == MODE_DIG and int(sil.state()["aperture"]) == 0


def _reset_and_freeze_flight(aperture_design):
    """The 15.1 m victim's flight (the aperture pattern from 57 s, DIG from it) for 600 s with a
    signalled 3 m estimator reset at 40 s, a 0.6 s freeze in the pattern and a 1 s freeze in
    the DIG hover."""
    from arva_es.host_sim.campaigns.run import run_design
    from arva_es.host_sim.campaigns.spec import RunScenario
    from arva_es.host_sim.plant.faults import Fault, FaultScenario
    from tests.host_sim.loops.test_aperture import DEEP_RUNS
    design = run_design(aperture_design, RunScenario.from_json(DEEP_RUNS["15.1 m"]))
    faults = FaultScenario(faults=(Fault("position_reset", 40.0, magnitude=3.0, vector=(1.0, -1.0, 0.0)),
                                   Fault("frozen_measurements", 70.0, 0.6),
                                   Fault("frozen_measurements", 180.0, 1.0)))
    return design, faults


def test_aperture_reset_and_freezes_600s_bit_exact(aperture_design):
    """MIL = SIL = PIL, every output and state word at every tick, over 600 s that fly the
    aperture pattern, a signalled estimator reset and two freezes (blind ticks)."""
    require_tool("gcc")
    require_tool("arm-none-eabi-gcc", "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi")
    require_module("unicorn")
    from arva_es.firmware.pil import PILController
    from arva_es.host_sim.controllers.mil import MILController
    from arva_es.host_sim.controllers.sil import SILController
    from arva_es.host_sim.flights.compare import compare_closed_loop
    design, faults = _reset_and_freeze_flight(aperture_design)
    result = compare_closed_loop(design, [SILController(design), MILController(design), PILController(design)],
                                 600.0, seed=3, faults=faults)
    assert result.ticks == 600 * design.rates.llc_hz
    for pair in result.pairs:
        assert pair.mismatched_words == 0, pair.as_dict()


def test_the_compared_flight_flies_the_pattern_the_reset_and_the_freezes(aperture_design):
    """The same flight as above (SIL only): the pattern, the reset taken into the mission
    frame, blind ticks in the pattern and in DIG, and DIG at the end."""
    require_tool("gcc")
    from arva_es.codegen.layout import (MODE_DIG, STATUS_APERTURE, STATUS_BLIND, STATUS_NAV_RESET)
    from arva_es.host_sim.controllers.sil import SILController
    from arva_es.host_sim.loops.closed_loop import simulate
    from arva_es.host_sim.loops.locate_run import LocateFeed
    design, faults = _reset_and_freeze_flight(aperture_design)
    run = simulate(design, SILController(design), 600.0, seed=3, locate=LocateFeed(design), faults=faults)
    status, mode = run.outputs["status"], status_mode(run.outputs["status"])
    assert np.any(status & STATUS_APERTURE) and np.count_nonzero(status & STATUS_NAV_RESET) == 1
    blind = (status & STATUS_BLIND) != 0
    in_pattern = blind & ((status & STATUS_APERTURE) != 0)
    in_dig = blind & (mode == MODE_DIG)
    assert np.count_nonzero(in_pattern) == 150 and np.count_nonzero(in_dig) == 250
    assert mode[-1] == MODE_DIG
