"""``arva-es run``: the whole pipeline on one configuration - design, generate, fly (SIL), report."""

from __future__ import annotations

import sys
from pathlib import Path

from arva_es.design import compute_design, load_config
from arva_es.errors import require_passing


def run_pipeline(config: str | Path | None, out: Path, duration_s: float) -> int:
    """Design, generate into ``out/generated``, fly the SIL paper scenario, write the metrics
    and the figure into ``out``.

    Returns
    -------
    int
        0 if the mission finds the victim (it holds in DIG over a dig point within 0.5 m of
        the victim's projection: the rescuer's measure, whatever the configuration's mission;
        the recommended one digs before its loiter centre reaches p*), 1 if it does not.

    Raises
    ------
    DesignRefused
        If a design check fails (after printing every check; nothing is written).
    """
    from arva_es.codegen.generator import write_sources
    from arva_es.host_sim.flights.scenario import format_report, run_scenario

    design = compute_design(load_config(config))
    print(f"design {design.config_hash}: {sum(c.ok for c in design.checks)}/{len(design.checks)} checks pass")
    for c in design.checks:
        print(f"  [{'ok' if c.ok else 'FAIL'}] {c.name}: {c.detail}")
    require_passing(design, "not generating or flying it")
    written = write_sources(design, out / "generated")
    print(f"generated {len(written)} files in {out / 'generated'}")
    _, metrics = run_scenario(design, "sil", duration_s, 1, out, figures=True)
    print(format_report(metrics))
    print(f"metrics: {out / 'metrics.json'}\nfigure:  {metrics['figure']}")
    if not metrics.get("found"):
        print(f"arva-es run: the mission did not find the victim within {duration_s:g} s "
              f"({metrics.get('dig_outcome', 'no dig point')})", file=sys.stderr)
        return 1
    return 0
