"""`arva-es firmware-metrics` on a short scenario: shape of the JSON and plausibility."""

import pytest

import json

from arva_es import cli
from arva_es.firmware import metrics as fm

from tests.conftest import require_module, require_tool


@pytest.mark.arm
def test_firmware_metrics_json(capsys):
    require_tool("arm-none-eabi-gcc", "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi")
    require_tool("gcc")
    require_module("unicorn")
    require_module("elftools")
    # the paper's mission: its first valid sample starts the ES on tick 0, so 2 s hold every tick class
    rc = cli.main(["firmware-metrics", "--config", "paper", "--json", "--duration", "2"])
    m = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert m["ticks"] == 500
    for opt in ("Os", "O2"):
        e = m[opt]
        assert e["mismatched_words"] == 0
        for name in ("llc_tick", "es_tick", "arva_sample"):
            s = e["instructions"][name]
            assert s["ticks"] > 0 and 0 < s["mean"] <= s["max"]
        assert e["flash_bytes"] > 1000 and e["ram_bytes"] >= 0
        assert e["stack_bytes"] > 0 and e["stack_path"][0] == "arva_es_tick"
        assert e["stack_bounded"]
        assert 0 < e["budget_share_pct"] < 100
        # the flight budgets hold at both levels (-Os is what PX4's NuttX builds fly)
        assert set(e["budget"]) == set(fm.TARGETS)
        assert all(c["ok"] for c in e["budget"].values()), (opt, e["budget"])
        assert e["budget"]["llc_tick"]["value"] == e["instructions"]["llc_tick"]["max"]
    # software double on a single-precision FPU costs several times the float build
    assert m["double_over_float"]["llc_tick"] > 2
    assert m["double_over_float"]["es_tick"] > 2
    # -Os is about -O2's size: -O2 compiles the tick path for size too (arva_es.c.j2, arva_es_blind:
    # the tick calls that out-of-line check first, so GCC takes the tick for rarely run)
    assert m["Os"]["flash_bytes"] < 1.01 * m["O2"]["flash_bytes"]
    # the localisation unit, on the same (2) samples: too few for a fit, every step waits
    loc = m["locate"]
    assert loc["work_hz"] == 50 and loc["state_bytes"] > 0
    for opt in ("Os", "O2"):
        assert loc[opt]["push"]["calls"] == 2 and loc[opt]["step"]["calls"] == 100
        assert set(loc[opt]["step_by_kind"]) == {"waiting"}


def test_bad_duration_is_rejected(capsys):
    assert cli.main(["firmware-metrics", "--duration", "-1"]) == 2
    assert "duration" in capsys.readouterr().err


@pytest.mark.slow
def test_failing_design_is_refused_before_any_build(tmp_path, capsys):
    """A design that fails its checks is not measured: exit 1, the failed check named."""
    from tests.codegen.helpers import paper_copy
    cfg = paper_copy(tmp_path, v_max_mps="3.0")
    assert cli.main(["firmware-metrics", "--config", str(cfg), "--duration", "1"]) == 1
    err = capsys.readouterr().err
    assert "DesignRefused" in err and "speed" in err


def _entry(llc_max=900, stack=200, bounded=True):
    """A ``measure`` entry with the figures the budget reads."""
    ins = {n: {"mean": 1.0, "max": 1000, "ticks": 1} for n in fm.TICK_CLASSES}
    ins["llc_tick"]["max"] = llc_max
    ins["es_tick"] = {"mean": None, "max": None, "ticks": 0}
    return {"instructions": ins, "flash_bytes": 6000, "ram_bytes": 0, "stack_bytes": stack,
            "stack_bounded": bounded}


def test_budget_check_judges_the_worst_tick_at_each_level():
    ok = fm.budget_check(_entry())
    assert ok["llc_tick"] == {"value": 900, "target": 1000, "ok": True}
    assert ok["es_tick"]["ok"] is None          # never occurred: not judged
    over = fm.budget_check(_entry(llc_max=1001))
    assert over["llc_tick"]["ok"] is False
    assert fm.budget_check(_entry(stack=257))["stack_bytes"]["ok"] is False
    assert fm.budget_check(_entry(bounded=False))["stack_bytes"]["ok"] is False
    m = {"O2": {"budget": ok}, "Os": {"budget": over}}
    assert not fm.within_budget(m)              # one level over is over
    m["Os"]["budget"] = ok
    assert fm.within_budget(m)


def test_flight_entry_points_are_what_the_px4_module_calls(paper_design):
    """The linked footprint counts what is reachable from FLIGHT_ENTRY_POINTS: that list must be
    exactly the controller functions the generated PX4 module calls (a new call in the glue
    would otherwise be flown but not counted)."""
    import re
    from pathlib import PurePath
    from arva_es.codegen.generator import generate_sources
    from arva_es.codegen.px4 import render_module
    from arva_es.firmware import metrics as fm
    library = set(generate_sources(paper_design))
    glue = {p: t for p, t in render_module(paper_design).items() if PurePath(p).name not in library}
    assert any(p.endswith(".cpp") for p in glue)
    sources = "\n".join(glue.values())
    called = set(re.findall(r"\b(arva_es_\w+)\s*\(", sources))
    controller = {f for f in called if not f.startswith("arva_es_locate")}
    assert controller == set(fm.FLIGHT_ENTRY_POINTS)


def test_linked_footprint_drops_what_the_flight_build_does_not_call(paper_design):
    """Linked from the flight entry points, the controller is smaller than its objects (the
    host-side entry points such as the plane transforms are not kept) but keeps the tick."""
    require_tool("arm-none-eabi-gcc", "the footprint needs the ARM build")
    from arva_es.firmware import metrics as fm
    from arva_es.firmware.build import build_design_image
    image = build_design_image(paper_design, opt="O2")
    fp = fm.footprint(image)
    assert 1000 < fp["flash_bytes"] < fp["object_flash_bytes"]


@pytest.mark.arm
def test_blind_ticks_stay_within_the_instruction_budgets(paper_design):
    """Freezes of 1 s and of 1.4 s (beyond the horizon) at twice the estimator noise, replayed
    through both ARM builds: every blind tick, of every class (the ones past the horizon,
    flagged INPUT_INVALID, classed as if they were not) and the ticks that end and follow a
    stretch, within its budget; the outputs are the host's."""
    require_tool("arm-none-eabi-gcc", "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi")
    require_tool("gcc")
    require_module("unicorn")
    import numpy as np
    from arva_es.codegen.generator import generate_sources
    from arva_es.codegen.layout import STATUS_BLIND, STATUS_INPUT_INVALID
    from arva_es.host_sim.controllers.sil import SILController
    from arva_es.host_sim.loops.closed_loop import simulate
    from arva_es.host_sim.plant.faults import Fault, FaultScenario
    fs = FaultScenario(faults=(Fault("frozen_measurements", 12.0, 1.0), Fault("frozen_measurements", 16.0, 1.4)),
                       noise_scale=2.0)
    run = simulate(paper_design, SILController(paper_design), 19.0, seed=1, faults=fs)
    blind = (run.outputs["status"] & STATUS_BLIND) != 0
    assert np.count_nonzero(blind) == 250 + 350
    sources = generate_sources(paper_design)
    for opt in ("O2", "Os"):
        counts = fm.replay_counts(paper_design, run.inputs, opt, sources=sources)
        assert np.array_equal(counts.outputs.view(np.uint32), np.ascontiguousarray(run.outputs).view(np.uint32))
        near = blind.copy()
        near[1:] |= blind[:-1]
        near[2:] |= blind[:-2]            # the tick that ends a stretch and the next (the rejoin)
        beyond = blind & ((counts.status & STATUS_INPUT_INVALID) != 0)
        assert np.count_nonzero(beyond) > 0
        status = counts.status.copy()
        status[blind] &= ~np.uint32(STATUS_INPUT_INVALID)
        for name, mask in fm.classify_ticks(status).items():
            sel = counts.instructions[mask & near]
            assert sel.size, (opt, name)
            assert sel.max() <= fm.TARGETS[name], (opt, name, int(sel.max()))
