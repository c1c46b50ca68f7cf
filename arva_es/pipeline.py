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
        0 if the loiter centre settles inside the 5x5 m box around p* (the rescuers'
        requirement), 1 if it does not.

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
    if metrics["t_box5_s"] is None:
        print(f"arva-es run: the loiter centre did not settle inside the 5x5 m box around p* "
              f"within {duration_s:g} s", file=sys.stderr)
        return 1
    return 0
