"""Cost of the localisation unit on the Cortex-M4F over a synthetic search (firmware/locate_metrics.py)."""

import numpy as np
import pytest

from arva_es.codegen.layout import INPUT_DTYPE
from arva_es.codegen import toolchain
from tests.conftest import require_tool
from tests.host_sim.locate_helpers import samples, search_path


@pytest.mark.arm
@pytest.mark.slow
def test_measure_locate_over_a_search(paper_design):
    require_tool(toolchain.ARM_CC)
    from arva_es.firmware.locate_metrics import format_locate, measure_locate
    geo = paper_design.geometry
    pos, field = samples(paper_design, geo.victim_plane, geo.moment_dir_ned,
                         search_path(geo.victim_plane[:2], geo.start_plane[:2], 25, 15))
    every = paper_design.rates.ticks_per_arva
    inputs = np.zeros(len(pos) * every, INPUT_DTYPE)
    inputs["pos_ned_m"] = np.repeat(pos, every, axis=0)
    inputs["field_strength"] = np.repeat(field, every)
    inputs["arva_new"][::every] = 1
    m = measure_locate(paper_design, inputs)
    for opt in ("O2", "Os"):
        e = m[opt]
        assert e["push"]["calls"] == len(pos) and e["estimates_published"] >= 1
        kinds = e["step_by_kind"]
        assert {"waiting", "cycle_start", "rows", "iteration", "cycle_end"} <= set(kinds)
        # a slice of rows costs more than a push; the worst call is a full slice or a decision
        assert kinds["rows"]["max"] > e["push"]["max"] > 0
        assert e["step"]["max"] == max(k["max"] for k in kinds.values())
        assert e["flash_bytes"] > 1000 and e["stack_bounded"]
        assert all(v > 0 for v in e["stack_bytes"].values())
        assert 0 < e["cpu_share_pct"] < 100
    assert "instructions per second of flight" in format_locate(m)
    n = paper_design.config.locate.max_transmitters
    assert m["tracks_state_bytes"] == n * (m["state_bytes"] + m["estimate_bytes"] + 20) + 16
    assert f"{m['tracks_state_bytes']} B caller-owned RAM" in format_locate(m)
