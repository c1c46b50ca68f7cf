"""`arva-es firmware-metrics` on a short scenario: shape of the JSON and plausibility."""

import argparse
import json

from tests.conftest import require_module, require_tool


def test_firmware_metrics_json(capsys):
    require_tool("arm-none-eabi-gcc", "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi")
    require_tool("gcc")
    require_module("unicorn")
    require_module("elftools")
    from arva_es.host_sim.firmware_metrics import main
    rc = main(argparse.Namespace(config=None, json=True, duration=2.0))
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
    # software double on a single-precision FPU costs several times the float build
    assert m["double_over_float"]["llc_tick"] > 2
    assert m["double_over_float"]["es_tick"] > 2
    # -Os is smaller than -O2
    assert m["Os"]["flash_bytes"] < m["O2"]["flash_bytes"]


def test_bad_duration_is_rejected(capsys):
    from arva_es.host_sim.firmware_metrics import main
    assert main(argparse.Namespace(config=None, json=False, duration=-1.0)) == 2
    assert "duration" in capsys.readouterr().err
