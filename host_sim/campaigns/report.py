"""The report of a campaign: success rate with its Wilson interval, distributions, failure classes, plots.

Written into the campaign folder as ``report.json`` (everything), ``report.txt`` (the short
summary the command prints), ``histograms.png`` (the reported ES figures of
:data:`~arva_es.host_sim.judging.metrics.CAMPAIGN_METRICS`: t_box5, t_box1, final error),
``victim_map.png`` (victims on the search plane coloured by outcome), ``dig_errors.png``
(the dig-point errors: histogram, and against burial depth by mission outcome) and
``worst_run.png`` / ``worst_mission_run.png`` (the nine-panel figures of the worst run by
ES class and by mission outcome, flown again).

The headline is the mission (host_sim/judging/outcome.py, in true coordinates): found with
its Wilson interval, time to find, dig error, confidently wrong, withheld, vehicle lost and
the calibration of the 95 % radius; the ES figures (convergence of the loiter centre to p*,
"success" is that ES class only) follow as the secondary figure.

Time to find over all runs: a run not found by the deadline counts as longer than any found
one, so its median and p90 are nearest-rank quantiles (the ``ceil(q n)``-th shortest of the
``n`` runs, no interpolation); where that rank falls on a run not found, the figure is
``> deadline`` (``None`` in report.json, with ``beyond_deadline`` true).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from arva_es.files import atomic_file, write_text_atomic

from arva_es.host_sim.judging.metrics import reported_metrics
from arva_es.host_sim.judging.outcome import FIND_DEADLINE_S, FOUND_M, WRONG_M

from .run import FAILURES, MISSION_OUTCOMES, OUTCOMES

#: Two-sided 95 % normal quantile.
Z95 = 1.959963984540054
#: Mission figures: record key, label, unit, and whether the distribution is of |value|.
MISSION_METRICS = (("dig_point_error_m", "dig point error", "m", False), ("t_dig_s", "t_dig", "s", False),
                   ("depth_error_m", "|depth error|", "m", True), ("t_dig_entry_s", "DIG entry", "s", False),
                   ("dig_hover_error_m", "hover error", "m", False))
#: Mission outcomes that are reported with their worst example.
MISSION_PROBLEMS = ("confidently_wrong", "lost", "off", "late", "withheld")
MISSION_COLOURS = {"found": "tab:green", "late": "tab:olive", "off": "tab:orange", "withheld": "tab:gray", "lost": "tab:purple",
                   "confidently_wrong": "tab:red", "not_flown": "black"}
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


def worst_by_class(recs: list[dict], classes, outcome_key: str, reason_key: str, severity, out: Path) -> dict:
    """Per class present: count, fraction of ``recs``, the worst run (``severity`` sorts worst
    first) with its reason and reproduce command."""
    found = {}
    for cls in classes:
        members = sorted((r for r in recs if r[outcome_key] == cls), key=severity)
        if members:
            w = members[0]
            found[cls] = {"count": len(members), "fraction": len(members) / len(recs), "worst_run": w["run"],
                          "worst_reason": w[reason_key],
                          "reproduce": f"arva-es sim --campaign {out} --run {w['run']}"}
    return found


def _mission_severity(rec: dict):
    """Sort key, worst first: largest held dig-point error, then final dig-point error (none = worst)."""
    m = rec.get("mission") or {}
    held, err = m.get("max_held_error_m"), m.get("dig_point_error_m")
    return (-(held or 0.0), -(math.inf if err is None else err), rec["run"])


def _mission_value(rec: dict, key: str, absolute: bool):
    v = (rec.get("mission") or {}).get(key)
    return None if v is None else abs(v) if absolute else v


def rank_quantile(times, q: float, n: int) -> float | None:
    """Nearest-rank ``q`` quantile of ``n`` runs of which ``times`` (found runs) are known and
    the others count as longer: the ``ceil(q n)``-th shortest, None if that is a run not found."""
    if n == 0:
        return None
    rank = max(1, math.ceil(q * n - 1e-9))
    t = sorted(times)
    return float(t[rank - 1]) if rank <= len(t) else None


def _time_to_find(flown: list[dict], deadline_s: float) -> dict:
    """Median and p90 of the time to find over every flown run (see the module docstring)."""
    found = [r["mission"]["time_to_find_s"] for r in flown if r["mission_outcome"] == "found"]
    n = len(flown)
    med, p90 = rank_quantile(found, 0.5, n), rank_quantile(found, 0.9, n)
    return {"runs": n, "found": len(found), "deadline_s": deadline_s, "median": med, "p90": p90,
            "median_beyond_deadline": n > 0 and med is None, "p90_beyond_deadline": n > 0 and p90 is None,
            "found_only": distribution(found)}


def summarize_mission(recs: list[dict], out: Path, deadline_s: float = FIND_DEADLINE_S) -> dict:
    """The mission part of the report: the headline (found, time to find, dig error, wrong,
    withheld, lost, calibration), outcome counts, dig-point distributions, worst examples."""
    flown = [r for r in recs if r.get("mission_outcome", "not_flown") != "not_flown"]
    n = len(flown)
    classes = worst_by_class(flown, MISSION_PROBLEMS, "mission_outcome", "mission_reason", _mission_severity, out)
    with_point = sum((r["mission"].get("dig_estimates") or 0) > 0 for r in flown)
    in_dig = sum(r["mission"].get("phase_final") == "dig" for r in flown)
    wrong = sum(bool(r["mission"].get("confidently_wrong")) for r in flown)
    found = sum(r["mission_outcome"] == "found" for r in flown)
    conf = sum(r["mission"].get("confident_fits") or 0 for r in flown)
    outside = sum(r["mission"].get("confident_outside") or 0 for r in flown)
    return {"runs_with_localisation": n,
            "find_deadline_s": deadline_s,
            "mission_outcomes": {c: sum(r.get("mission_outcome", "not_flown") == c for r in recs)
                                 for c in MISSION_OUTCOMES},
            "found_count": found,
            "found_fraction": found / n if n else None,
            "found_wilson95": list(wilson_interval(found, n)),
            "time_to_find_s": _time_to_find(flown, deadline_s),
            "dig_error_m": distribution(_mission_value(r, "held_dig_error_m", False) for r in flown),
            "dig_error_estimator_frame_m": distribution(_mission_value(r, "held_dig_error_estimator_frame_m", False)
                                                        for r in flown),
            "frame_errors": sum((r["mission"].get("frame_offset_m") or 0.0) > 0.0 for r in flown),
            "confidently_wrong_estimator_frame": sum(
                (r["mission"].get("max_held_error_estimator_frame_m") or 0.0) > WRONG_M for r in flown),
            "calibration": {"confident_estimates": conf, "outside_radius": outside,
                            "outside_fraction": outside / conf if conf else None},
            "dig_point_fraction": with_point / n if n else None,
            "ends_in_dig_fraction": in_dig / n if n else None,
            "confidently_wrong_count": wrong,
            "mission_distributions": {key: distribution(_mission_value(r, key, ab) for r in flown)
                                      for key, _, _, ab in MISSION_METRICS},
            "mission_classes": classes,
            "es_only_reflights": sum(r.get("es_flight") == "es_only" for r in recs)}


def summarize(records: dict[int, dict], out: Path, deadline_s: float = FIND_DEADLINE_S) -> dict:
    """The report dictionary of ``records`` (run id -> record) of the campaign in ``out``;
    ``deadline_s``: the spec's ``campaign.find_deadline_s``."""
    recs = [records[i] for i in sorted(records)]
    n = len(recs)
    ok = sum(r["outcome"] == "success" for r in recs)
    lo, hi = wilson_interval(ok, n)
    classes = worst_by_class(recs, FAILURES, "outcome", "reason", _severity, out)
    return {"runs": n, "successes": ok, "success_rate": ok / n if n else None,
            "success_wilson95": [lo, hi],
            "outcomes": {c: sum(r["outcome"] == c for r in recs) for c in OUTCOMES},
            "distributions": {c.key: distribution((r.get("metrics") or {}).get(c.key) for r in recs)
                              for c in reported_metrics()},
            "distributions_successful": {c.key: distribution((r.get("metrics") or {}).get(c.key)
                                                             for r in recs if r["outcome"] == "success")
                                         for c in reported_metrics()},
            "failure_classes": classes,
            **summarize_mission(recs, out, deadline_s),
            "worst_run": (sorted((r for r in recs if r["outcome"] in FAILURES), key=_severity)
                          or sorted(recs, key=_severity) or [{"run": None}])[0]["run"]}


def summary_text(rep: dict) -> str:
    def f(x, unit):
        return "-" if x is None else f"{x:.1f} {unit}" if unit == "s" else f"{x:.2f} {unit}"
    lo, hi = rep["success_wilson95"]
    where = (f"the Dask cluster at {rep['scheduler']}" if "://" in rep["scheduler"]
             else f"{rep['jobs']} job(s) ({rep['scheduler']})")
    lines = [f"campaign {rep['out']}: {rep['runs']} runs in {rep['wall_s']:.1f} s wall on {where}, "
             f"config {rep['config_hash']}"]
    lines += _mission_headline(rep, f)
    lines += [f"ES (secondary: the loiter centre to p*, up to DIG): success {rep['successes']}/{rep['runs']} = "
              f"{100 * (rep['success_rate'] or 0):.1f} % (Wilson 95 %: {100 * lo:.1f}-{100 * hi:.1f} %)",
              *_table(rep["distributions"], _rows(reported_metrics()), rep["failure_classes"], f)]
    lines += _mission_text(rep, f)
    for name in ("report_json", "histograms", "victim_map", "dig_errors", "worst_run_figure",
                 "worst_mission_run_figure"):
        if rep.get(name):
            lines.append(f"{name.replace('_', ' ')}: {rep[name]}")
    return "\n".join(lines) + "\n"


def _mission_headline(rep: dict, f) -> list[str]:
    """The headline lines: the mission as a rescuer judges it (true coordinates)."""
    n = rep["runs_with_localisation"]
    if not n:
        return []
    lo, hi = rep["found_wilson95"]
    deadline = rep["find_deadline_s"]
    ttf = rep["time_to_find_s"]
    beyond = f"> {deadline:g} s"
    med = beyond if ttf["median_beyond_deadline"] else f(ttf["median"], "s")
    p90 = beyond if ttf["p90_beyond_deadline"] else f(ttf["p90"], "s")
    dig, raw = rep["dig_error_m"], rep["dig_error_estimator_frame_m"]
    cal = rep["calibration"]
    outcomes = rep["mission_outcomes"]
    share = "-" if cal["outside_fraction"] is None else f"{100 * cal['outside_fraction']:.1f} %"
    return [f"found {rep['found_count']}/{n} = {100 * rep['found_fraction']:.1f} % (Wilson 95 %: "
            f"{100 * lo:.1f}-{100 * hi:.1f} %): holding in DIG over a dig point within {FOUND_M:g} m of the "
            f"transmitter's projection (true coordinates) by {deadline:g} s after the first signal, to the end",
            f"time to find (first signal to the held point that stays found), all {n} runs, a run not found "
            f"counting as {beyond} (nearest rank): median {med}, p90 {p90}",
            f"dig error (held point at the end, {dig['n']} runs ending in DIG): median {f(dig['median'], 'm')}, "
            f"p90 {f(dig['p90'], 'm')}, max {f(dig['max'], 'm')}; in the estimator's frame: median "
            f"{f(raw['median'], 'm')}, p90 {f(raw['p90'], 'm')}, max {f(raw['max'], 'm')} "
            f"({rep['frame_errors']} runs with an estimator frame off the true one)",
            f"confidently wrong (held a dig point > {WRONG_M:g} m off): {outcomes['confidently_wrong']} "
            f"(in the estimator's frame: {rep['confidently_wrong_estimator_frame']}); "
            f"withheld: {outcomes['withheld']}; vehicle lost: {outcomes['lost']}; "
            f"late: {outcomes['late']}; off: {outcomes['off']}",
            f"calibration: {cal['outside_radius']} of {cal['confident_estimates']} confident estimates "
            f"({share}) outside their own 95 % radius (expected about 5 %)"]


def _mission_text(rep: dict, f) -> list[str]:
    n = rep["runs_with_localisation"]
    if not n:
        return ["mission: localisation off (campaign.localisation = false): no dig point, no DIG"]
    pct = lambda x: f"{100 * x:.1f} %"   # noqa: E731
    counts = ", ".join(f"{c} {k}" for c, k in rep["mission_outcomes"].items() if k)
    lines = [f"mission details (localisation in the loop, {n} runs): {counts}",
             f"dig point published in {pct(rep['dig_point_fraction'])}, ends in DIG in "
             f"{pct(rep['ends_in_dig_fraction'])}; ES judged on an ES-only re-flight: {rep['es_only_reflights']}",
             *_table(rep["mission_distributions"], MISSION_METRICS, rep["mission_classes"], f)]
    return lines


def _rows(metrics) -> tuple[tuple[str, str, str], ...]:
    """``(key, label, unit)`` of campaign metrics, the rows :func:`_table` takes."""
    return tuple((c.key, c.label, c.unit) for c in metrics)


def _table(distributions: dict, metrics, classes: dict, f) -> list[str]:
    """The distribution rows of ``metrics`` (key, label, unit, ...) and the class rows with their worst run."""
    lines = [f"{'':22s}{'n':>6s}{'median':>11s}{'p90':>11s}{'max':>11s}"]
    for key, label, unit, *_ in metrics:
        d = distributions[key]
        lines.append(f"{label:22s}{d['n']:6d}{f(d['median'], unit):>11s}{f(d['p90'], unit):>11s}{f(d['max'], unit):>11s}")
    for cls, c in classes.items():
        lines.append(f"{cls:22s}{c['count']:6d} ({100 * c['fraction']:.1f} %)  worst: run {c['worst_run']}, "
                     f"{c['worst_reason']}")
        lines.append(f"{'':22s}reproduce: {c['reproduce']}")
    return lines


def _save(fig, path: Path) -> str:
    with atomic_file(path) as tmp:
        fig.savefig(tmp, dpi=110)
    return str(path)


def plot_histograms(records, path: Path) -> str:
    import matplotlib.pyplot as plt
    return _save_close(plt, histograms_figure(records), path)


def histograms_figure(records):
    """A histogram per reported ES figure of ``records`` (a Figure; the caller closes it)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    shown = _rows(reported_metrics())
    fig, axes = plt.subplots(1, len(shown), figsize=(5 * len(shown), 4.2), constrained_layout=True, squeeze=False)
    for ax, (key, label, unit) in zip(axes[0], shown):
        v = [r["metrics"].get(key) for r in records.values() if r.get("metrics")]
        defined = [x for x in v if x is not None]
        if defined:
            ax.hist(defined, bins=40, color="tab:blue")
        ax.set_xlabel(f"{label} ({unit})")
        ax.set_ylabel("runs")
        _whole_runs(ax)
        ax.set_title(f"{label}: {len(defined)} of {len(records)} runs defined")
    return fig


def _whole_runs(ax) -> None:
    """A count axis shows whole runs: integer ticks only."""
    from matplotlib.ticker import MaxNLocator
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))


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


def plot_dig_errors(records, path: Path) -> str:
    """Histogram of the final dig-point errors (log scale) and the errors against burial depth."""
    import matplotlib.pyplot as plt
    return _save_close(plt, dig_errors_figure(records), path)


def dig_errors_figure(records):
    """The figure of :func:`plot_dig_errors` (a Figure; the caller closes it)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    flown = [r for r in records.values() if r.get("mission_outcome", "not_flown") != "not_flown"]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(13, 4.5), constrained_layout=True)
    err = np.array([r["mission"]["dig_point_error_m"] for r in flown
                    if r["mission"].get("dig_point_error_m") is not None], dtype=float)
    if len(err):
        lo = max(1e-3, float(err.min()))
        ax.hist(err, bins=np.geomspace(lo, max(lo * 10, float(err.max())), 40), color="tab:blue")
        ax.set_xscale("log")
    for x, style in ((0.25, "--"), (0.5, ":")):
        ax.axvline(x, color="k", ls=style, lw=1, label=f"{x} m")
    ax.set_xlabel("final dig point to the transmitter's projection (m)")
    ax.set_ylabel("runs")
    _whole_runs(ax)
    ax.set_title(f"dig point error: {len(err)} of {len(flown)} runs with a dig point")
    ax.legend(fontsize=8)
    for cls in MISSION_OUTCOMES:
        pts = np.array([(r["scenario"]["victim_plane_m"][2], r["mission"]["dig_point_error_m"]) for r in flown
                        if r["mission_outcome"] == cls and r["mission"].get("dig_point_error_m") is not None])
        if len(pts):
            bx.scatter(pts[:, 0], pts[:, 1], s=12, c=MISSION_COLOURS[cls], label=f"{cls} ({len(pts)})")
    bx.set_yscale("log")
    bx.set_xlabel("victim depth below the search plane (m)")
    bx.set_ylabel("dig point error (m)")
    bx.set_title("dig point error by depth and mission outcome")
    bx.legend(fontsize=8)
    return fig


def _worst_figure_jobs(records, rep: dict, out: Path) -> list[tuple]:
    """``(report key, record, localisation override, png, title)`` of the nine-panel figures:
    the worst ES run (flown as it was judged: the ES-only flight if it had one) and the worst
    mission run (the first class of MISSION_PROBLEMS present)."""
    jobs = []
    worst = records.get(rep["worst_run"])
    if worst is not None and worst["outcome"] != "design_refused":
        es_only = False if worst.get("es_flight") == "es_only" else None
        flight = ", ES-only flight" if es_only is False else ""
        jobs.append(("worst_run_figure", worst, es_only, out / "worst_run.png",
                     f"worst run {worst['run']}{flight}: {worst['outcome']} ({worst['reason']})"))
    cls = next((c for c in MISSION_PROBLEMS if c in rep["mission_classes"]), None)
    if cls is not None:
        worst = records[rep["mission_classes"][cls]["worst_run"]]
        jobs.append(("worst_mission_run_figure", worst, None, out / "worst_mission_run.png",
                     f"worst mission run {worst['run']}: {cls} ({worst['mission_reason']})"))
    return jobs


def _draw_run_figure(design, spec_text: str, job: tuple) -> str:
    from .run import fly
    from .spec import RunScenario, parse_spec
    from arva_es.host_sim.judging.figures import save_paper_figure
    _, record, localisation, png, title = job
    result, _ = fly(design, parse_spec(spec_text), RunScenario.from_json(record["scenario"]), localisation=localisation)
    return str(save_paper_figure(result, png, title=title))


def _forked(fn, *args):
    """Start ``fn(*args)`` in a forked child (nothing pickled); ``None`` where fork is unavailable."""
    import multiprocessing
    if "fork" not in multiprocessing.get_all_start_methods():
        return None
    child = multiprocessing.get_context("fork").Process(target=fn, args=args, daemon=True)
    child.start()
    return child


def write_report(out: Path, records: dict[int, dict], design, config_text: str, spec_text: str,
                 wall_s: float, jobs: int, scheduler: str, figures: bool = True) -> dict:
    """Compute the report, draw the plots, write ``report.json`` and ``report.txt``; returns the dict.

    With ``jobs`` > 1 local processes the nine-panel figures (each flies its run again) are
    drawn in forked processes while this one draws the other plots: the report is the
    campaign's serial tail.
    """
    out = Path(out)
    from .run import spec_of
    rep = summarize(records, out, spec_of(spec_text).find_deadline_s)
    rep.update({"out": str(out), "wall_s": wall_s, "jobs": jobs, "scheduler": scheduler,
                "config_hash": design.config_hash, "report_json": str(out / "report.json")})
    if figures and records:
        runs = _worst_figure_jobs(records, rep, out)
        # forked only beside local worker processes (a Dask client leaves threads a fork copies)
        parallel = jobs > 1 and scheduler == "local processes"
        children = [(job, _forked(_draw_run_figure, design, spec_text, job)) for job in runs] if parallel else []
        rep["histograms"] = plot_histograms(records, out / "histograms.png")
        rep["victim_map"] = plot_victim_map(records, out / "victim_map.png", design.geometry.start_plane)
        if rep["runs_with_localisation"]:
            rep["dig_errors"] = plot_dig_errors(records, out / "dig_errors.png")
        done = {job[0]: child for job, child in children if child is not None}
        for job in runs:
            child = done.get(job[0])
            if child is None:
                rep[job[0]] = _draw_run_figure(design, spec_text, job)
                continue
            child.join()
            if child.exitcode != 0:
                raise RuntimeError(f"drawing {job[3]} failed in its process (exit code {child.exitcode})")
            rep[job[0]] = str(job[3])
    write_text_atomic(out / "report.json", json.dumps(rep, indent=2, sort_keys=True, allow_nan=False) + "\n")
    write_text_atomic(out / "report.txt", summary_text(rep))
    return rep
