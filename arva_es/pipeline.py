"""``arva-es run``: the whole pipeline on one configuration - design, generate, fly (SIL), report."""

from __future__ import annotations

import sys
from pathlib import Path

from arva_es.design import compute_design, load_config

from arva_es.host_sim.scenario import format_report, refuse_failed_design, run_scenario


def main(args) -> int:
    """Handler of ``arva-es run``: exit 1 if a design check fails or the search does not settle
    in the 5x5 m box (the rescuers' requirement), else 0."""
    if not (args.duration > 0):
        print(f"arva-es run: --duration must be positive, got {args.duration}", file=sys.stderr)
        return 2
    design = compute_design(load_config(args.config))
    print(f"design {design.config_hash}: {sum(c.ok for c in design.checks)}/{len(design.checks)} checks pass")
    for c in design.checks:
        print(f"  [{'ok' if c.ok else 'FAIL'}] {c.name}: {c.detail}")
    if refuse_failed_design(design, "arva-es run"):
        return 1
    from arva_es.codegen.generator import write_sources
    out = Path(args.out)
    written = write_sources(design, out / "generated")
    print(f"generated {len(written)} files in {out / 'generated'}")
    _, metrics = run_scenario(design, "sil", args.duration, 1, out, figures=True)
    print(format_report(metrics))
    print(f"metrics: {out / 'metrics.json'}\nfigure:  {metrics['figure']}")
    if metrics["t_box5_s"] is None:
        print(f"arva-es run: the loiter centre did not settle inside the 5x5 m box around p* "
              f"within {args.duration:g} s", file=sys.stderr)
        return 1
    return 0
