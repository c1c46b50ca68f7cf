"""The freeze sweep study: its flights fly the phase they name, and a cell holds its maxima."""

import pytest

from arva_es.host_sim.studies.freeze_sweep import FREEZES_S, PHASES, flight, over_a_bound, sweep
from tests.conftest import require_tool


def test_a_one_second_freeze_in_the_dig_hover_keeps_the_bounds(paper_design):
    require_tool("gcc", "the compiled closed loop")
    from arva_es.host_sim.studies.freeze_sweep import dig_entry_s
    t_dig = dig_entry_s(paper_design)
    tilt, speed, flipped = flight(paper_design, "dig", 1.0, 2.0, seed=1, t_dig=t_dig)
    assert not flipped and 0.0 < tilt <= 45.0 and 0.0 < speed <= 1.25


def test_a_cell_is_the_worst_of_its_flights_and_unknown_phases_are_refused(paper_design):
    require_tool("gcc", "the compiled closed loop")
    cells = sweep(paper_design, seeds=2, phases=("start",), freezes=(0.5,), noises=(1.0,))
    (key, cell), = cells.items()
    assert key == ("start", 0.5, 1.0) and cell["flips"] == 0 and not over_a_bound(cell)
    one = flight(paper_design, "start", 0.5, 1.0, seed=1, t_dig=100.0)
    two = flight(paper_design, "start", 0.5, 1.0, seed=2, t_dig=100.0)
    assert cell["tilt_deg"] == max(one[0], two[0]) and cell["speed_vmax"] == max(one[1], two[1])
    assert over_a_bound({"flips": 0, "tilt_deg": 45.1, "speed_vmax": 1.0})
    assert over_a_bound({"flips": 1, "tilt_deg": 1.0, "speed_vmax": 0.1})
    with pytest.raises(ValueError, match="unknown phase"):
        flight(paper_design, "orbit", 0.5, 1.0, seed=1, t_dig=100.0)
    assert PHASES[-1] == "dig" and FREEZES_S[-1] == 1.0
