"""``arva-es sim``: fly the paper scenario with one controller implementation and report it.

Writes ``metrics.json`` (and the nine-panel figure unless ``--no-figures``) into ``--out``;
refuses a design whose checks fail (exit 1, naming them).
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path

from arva_es.design import compute_design, load_config

from .closed_loop import SimResult, simulate
from .metrics import compute_metrics, paper_comparison


def make_controller(design, mode: str):
    """The controller implementation for ``mode`` (mil, sil or pil), imported lazily."""
    if mode == "mil":
        from .mil import MILController
        return MILController(design)
    if mode == "sil":
        from .sil import SILController
        return SILController(design)
    if mode == "pil":
        from .pil import PILController
        return PILController(design)
    raise ValueError(f"unknown controller mode {mode!r} (mil, sil or pil)")


def write_json_atomic(path: Path, data: dict) -> None:
    """Write ``data`` as JSON to ``path`` through a temporary file in the same folder."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(data, f, indent=2, sort_keys=True)
            f.write("\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def refuse_failed_design(design, prog: str) -> bool:
    """Print the failed checks to stderr; True if there were any."""
    if design.ok:
        return False
    names = ", ".join(c.name for c in design.failed)
    print(f"{prog}: the design fails its checks ({names}); not flying it:", file=sys.stderr)
    for c in design.failed:
        print(f"  {c.name}: {c.detail}", file=sys.stderr)
    return True


def run_scenario(design, mode: str, duration_s: float, seed: int, out_dir: Path | None,
                 figures: bool = True) -> tuple[SimResult, dict]:
    """Simulate, compute the metrics and write them (and the figure) into ``out_dir``."""
    result = simulate(design, make_controller(design, mode), duration_s, seed=seed)
    metrics = compute_metrics(result)
    metrics["mode"] = mode
    if out_dir is not None:
        out_dir = Path(out_dir)
        if figures:
            from .figures import save_paper_figure
            metrics["figure"] = str(save_paper_figure(result, out_dir / "paper_figure.png",
                                                      title=f"ARVA extremum seeking, {mode.upper()}, "
                                                            f"seed {seed}, config {design.config_hash}"))
        write_json_atomic(out_dir / "metrics.json", metrics)
    return result, metrics


def format_report(metrics: dict) -> str:
    """Human summary of a run next to the paper's reported results."""
    def num(key, unit):
        v = metrics.get(key)
        return "n/a" if v is None else f"{v:.3f} {unit}"
    lines = [f"mode {metrics['mode']}, seed {metrics['seed']}, {metrics['duration_s']:.0f} s simulated, "
             f"{metrics['steps']} ticks in {metrics['wall_s']:.2f} s wall "
             f"(real-time factor {metrics['realtime_factor']:.0f}), config {metrics['config_hash']}"]
    lines += paper_comparison(metrics)
    lines += [f"final loiter centre to p*:            {num('final_centre_error_m', 'm')}",
              f"final loiter centre to victim projection: {num('victim_projection_error_m', 'm')}"
              f" (p* is {metrics['p_star_offset_m']:.2f} m from it)",
              f"max speed {num('max_speed_mps', 'm/s')}, max acceleration {num('max_accel_mps2', 'm/s^2')}, "
              f"max tracking error {num('max_tracking_error_m', 'm')}"]
    return "\n".join(lines)


def main(args) -> int:
    """Handler of ``arva-es sim`` (arguments parsed in arva_es/cli.py)."""
    if not (args.duration > 0):
        print(f"arva-es sim: --duration must be positive, got {args.duration}", file=sys.stderr)
        return 2
    design = compute_design(load_config(args.config))
    if refuse_failed_design(design, "arva-es sim"):
        return 1
    out = Path(args.out)
    _, metrics = run_scenario(design, args.mode, args.duration, args.seed, out,
                              figures=not args.no_figures)
    if args.json:
        print(json.dumps(metrics, sort_keys=True))
    else:
        print(format_report(metrics))
        print(f"metrics: {out / 'metrics.json'}" + (f"\nfigure:  {metrics['figure']}" if "figure" in metrics else ""))
    return 0
