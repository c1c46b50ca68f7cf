"""The report of a campaign: success rate with its Wilson interval, distributions, failure classes, plots.

Written into the campaign folder as ``report.json`` (everything), ``report.txt`` (the short
summary the command prints), ``histograms.png`` (t_box5, t_box1, final error),
``victim_map.png`` (victims on the search plane coloured by outcome) and ``worst_run.png``
(the nine-panel figure of the worst run, flown again).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from arva_es.files import atomic_file, write_text_atomic

from .campaign_run import FAILURES, OUTCOMES

#: Two-sided 95 % normal quantile.
Z95 = 1.959963984540054
METRICS = (("t_box5_s", "t_box5", "s"), ("t_box1_s", "t_box1", "s"), ("final_centre_error_m", "final error", "m"))
COLOURS = {"success": "tab:green", "flip": "tab:red", "divergence": "tab:purple",
           "never_converges": "tab:orange", "converges_off_p_star": "tab:blue", "design_refused": "black"}


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (``(0, 1)`` for ``n = 0``)."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z / den * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def distribution(values) -> dict:
    """n, median, p90 and max of the defined values (None where there are none)."""
    v = np.array([x for x in values if x is not None], dtype=float)
    if len(v) == 0:
        return {"n": 0, "median": None, "p90": None, "max": None}
    return {"n": int(len(v)), "median": float(np.median(v)), "p90": float(np.percentile(v, 90)),
            "max": float(v.max())}


def _severity(rec: dict):
    """Sort key, worst first: largest final error (undefined = worst), then shortest flight."""
    m = rec.get("metrics") or {}
    err = m.get("final_centre_error_m")
    return (-(math.inf if err is None else err), m.get("flown_s") or 0.0, rec["run"])


def summarize(records: dict[int, dict], out: Path) -> dict:
    """The report dictionary of ``records`` (run id -> record) of the campaign in ``out``."""
    recs = [records[i] for i in sorted(records)]
    n = len(recs)
    ok = sum(r["outcome"] == "success" for r in recs)
    lo, hi = wilson_interval(ok, n)
    classes = {}
    for cls in FAILURES:
        members = sorted((r for r in recs if r["outcome"] == cls), key=_severity)
        if members:
            w = members[0]
            classes[cls] = {"count": len(members), "fraction": len(members) / n, "worst_run": w["run"],
                            "worst_reason": w["reason"],
                            "reproduce": f"arva-es sim --campaign {out} --run {w['run']}"}
    return {"runs": n, "successes": ok, "success_rate": ok / n if n else None,
            "success_wilson95": [lo, hi],
            "outcomes": {c: sum(r["outcome"] == c for r in recs) for c in OUTCOMES},
            "distributions": {key: distribution((r.get("metrics") or {}).get(key) for r in recs)
                              for key, _, _ in METRICS},
            "distributions_successful": {key: distribution((r.get("metrics") or {}).get(key)
                                                           for r in recs if r["outcome"] == "success")
                                         for key, _, _ in METRICS},
            "failure_classes": classes,
            "worst_run": (sorted((r for r in recs if r["outcome"] in FAILURES), key=_severity)
                          or sorted(recs, key=_severity) or [{"run": None}])[0]["run"]}


def summary_text(rep: dict) -> str:
    def f(x, unit):
        return "-" if x is None else f"{x:.1f} {unit}" if unit == "s" else f"{x:.2f} {unit}"
    lo, hi = rep["success_wilson95"]
    where = (f"the Dask cluster at {rep['scheduler']}" if "://" in rep["scheduler"]
             else f"{rep['jobs']} job(s) ({rep['scheduler']})")
    lines = [f"campaign {rep['out']}: {rep['runs']} runs in {rep['wall_s']:.1f} s wall on {where}, "
             f"config {rep['config_hash']}",
             f"success {rep['successes']}/{rep['runs']} = {100 * (rep['success_rate'] or 0):.1f} % "
             f"(Wilson 95 %: {100 * lo:.1f}-{100 * hi:.1f} %)",
             f"{'':22s}{'n':>6s}{'median':>11s}{'p90':>11s}{'max':>11s}"]
    for key, label, unit in METRICS:
        d = rep["distributions"][key]
        lines.append(f"{label:22s}{d['n']:6d}{f(d['median'], unit):>11s}{f(d['p90'], unit):>11s}{f(d['max'], unit):>11s}")
    for cls in FAILURES:
        c = rep["failure_classes"].get(cls)
        if c:
            lines.append(f"{cls:22s}{c['count']:6d} ({100 * c['fraction']:.1f} %)  worst: run {c['worst_run']}, "
                         f"{c['worst_reason']}")
            lines.append(f"{'':22s}reproduce: {c['reproduce']}")
    for name in ("report_json", "histograms", "victim_map", "worst_run_figure"):
        if rep.get(name):
            lines.append(f"{name.replace('_', ' ')}: {rep[name]}")
    return "\n".join(lines) + "\n"


def _save(fig, path: Path) -> str:
    with atomic_file(path) as tmp:
        fig.savefig(tmp, dpi=110)
    return str(path)


def plot_histograms(records, path: Path) -> str:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), constrained_layout=True)
    for ax, (key, label, unit) in zip(axes, METRICS):
        v = [r["metrics"].get(key) for r in records.values() if r.get("metrics")]
        defined = [x for x in v if x is not None]
        if defined:
            ax.hist(defined, bins=40, color="tab:blue")
        ax.set_xlabel(f"{label} ({unit})")
        ax.set_ylabel("runs")
        ax.set_title(f"{label}: {len(defined)} of {len(records)} runs defined")
    return _save_close(plt, fig, path)


def _save_close(plt, fig, path):
    try:
        return _save(fig, path)
    finally:
        plt.close(fig)


def plot_victim_map(records, path: Path, start_plane) -> str:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7.5, 7), constrained_layout=True)
    for cls in OUTCOMES:
        pts = np.array([r["scenario"]["victim_plane_m"][:2] for r in records.values() if r["outcome"] == cls])
        if len(pts):
            ax.scatter(pts[:, 0], pts[:, 1], s=12, c=COLOURS[cls], label=f"{cls} ({len(pts)})")
    ax.plot([start_plane[0]], [start_plane[1]], "k*", ms=14, label="start point")
    ax.set_aspect("equal")
    ax.set_xlabel("x_p (m)")
    ax.set_ylabel("y_p (m)")
    ax.set_title("victim positions on the search plane by outcome")
    ax.legend(loc="upper right", fontsize=8)
    return _save_close(plt, fig, path)


def write_report(out: Path, records: dict[int, dict], design, config_text: str, spec_text: str,
                 wall_s: float, jobs: int, scheduler: str, figures: bool = True) -> dict:
    """Compute the report, draw the plots, write ``report.json`` and ``report.txt``; returns the dict."""
    out = Path(out)
    rep = summarize(records, out)
    rep.update({"out": str(out), "wall_s": wall_s, "jobs": jobs, "scheduler": scheduler,
                "config_hash": design.config_hash, "report_json": str(out / "report.json")})
    if figures and records:
        rep["histograms"] = plot_histograms(records, out / "histograms.png")
        rep["victim_map"] = plot_victim_map(records, out / "victim_map.png", design.geometry.start_plane)
        worst = records.get(rep["worst_run"])
        if worst is not None and worst["outcome"] != "design_refused":
            from .campaign_run import fly
            from .campaign_spec import RunScenario, parse_spec
            from .figures import save_paper_figure
            result, _ = fly(design, parse_spec(spec_text), RunScenario.from_json(worst["scenario"]))
            rep["worst_run_figure"] = str(save_paper_figure(
                result, out / "worst_run.png",
                title=f"worst run {worst['run']}: {worst['outcome']} ({worst['reason']})"))
    write_text_atomic(out / "report.json", json.dumps(rep, indent=2, sort_keys=True, allow_nan=False) + "\n")
    write_text_atomic(out / "report.txt", summary_text(rep))
    return rep
