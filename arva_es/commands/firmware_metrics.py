"""``arva-es firmware-metrics``: the controller's and the localisation's cost on the Cortex-M4F.

The host build flies the paper scenario for ``--duration`` seconds; its inputs are replayed
through the ARM builds under emulation (a few thousand ticks per second), four times for the
controller (-O2, -Os, double) and twice for the localisation.  The default flight is short
enough to answer within about a minute and long enough to hold every tick class (low-level,
ES, ARVA sample) and the first dig-point fits, with the same worst ticks and the same worst
localisation step as a 60 s flight (docs/results/2026-12-22-firmware-metrics-default.md);
``--duration 600`` measures the whole paper scenario (some 25 minutes).
"""

from __future__ import annotations

import json

from arva_es.errors import require_passing

from .common import add_config, add_json, design_of

HELP = "Cortex-M4F cost and footprint"
#: Default flight, s (see the module docstring).
DEFAULT_DURATION_S = 40.0


def add_arguments(parser) -> None:
    add_config(parser)
    add_json(parser)
    parser.add_argument("--duration", type=float, default=DEFAULT_DURATION_S, metavar="S",
                        help="length of the flight whose ticks are measured, s (600: the whole paper scenario)")


def run(args) -> int:
    """0, or 1 if the ARM outputs differ from the host's or a budget
    (``firmware.metrics.TARGETS``) is exceeded at -O2 or -Os."""
    from arva_es import progress
    from arva_es.firmware import locate_metrics
    from arva_es.firmware import metrics as fm
    from arva_es.firmware.build import OPT_LEVELS
    from arva_es.host_sim.loops.closed_loop import simulate
    from arva_es.host_sim.controllers.sil import SILController
    design = design_of(args.config)
    require_passing(design, "nothing measured")
    run = simulate(design, SILController(design), args.duration, seed=1)   # the host build flies
    n = len(run.inputs)
    with progress.bar((fm.REPLAYS + len(OPT_LEVELS)) * n, "firmware-metrics", "tick",
                      quiet=args.json) as bar:
        m = fm.measure(design, run.inputs, reference_outputs=run.outputs, progress=bar.update)
        m["locate"] = locate_metrics.measure_locate(design, run.inputs, progress=bar.update)
    print(json.dumps(m, indent=2) if args.json
          else fm.format_report(m) + "\n" + locate_metrics.format_locate(m["locate"]))
    same = all(m[o].get("mismatched_words", 0) == 0 for o in OPT_LEVELS)
    return 0 if same and fm.within_budget(m) else 1
