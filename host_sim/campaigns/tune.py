"""``arva-es tune``: search the tuning and the mission for the fastest find that a campaign still flies safely.

Each trial (optuna's multivariate TPE sampler, seeded) writes a configuration with new values
(:data:`SPACE`): the ES (:data:`ES_SPACE`: the orbit alpha_max, the gain kappa*alpha, omega,
the alpha-filter lambda, the ARVA low-pass cutoff, and the orbit schedule's
alpha_near/alpha_max, settle_step_m and settle_orbits), the mission (:data:`MISSION_SPACE`:
the first-signal rule, the strip resume, the aperture pattern and DIG's release radius) and
the localisation's work rate (:data:`LOCATE_SPACE`), computes its design, and
flies a campaign of ``--runs`` runs of the spec in ``--out/trial-NNN`` (records and report as
``arva-es campaign`` writes them).  The objective is the mission's: the median time to find over all runs (a run not
found counts as the campaign duration); a trial whose design fails its checks, that held a
confidently wrong dig point in any run, or whose found rate is below ``--min-success``, is
infeasible and is ranked behind every feasible one (by its found rate).  The best
configuration is written to ``--out/tuned.toml`` as an overlay of the start (``extends``:
only the values the search changed, so the two cannot drift apart), with a header that says
what was tuned, on which spec and how many runs, and the result with its Wilson lower bound;
every trial goes to
``--out/tune.json`` and one line per trial to stderr, with the found rate's Wilson 95 % lower
bound against the target.  Feasibility judged on few runs is flagged: a trial whose found
rate passes ``--min-success`` while the Wilson lower bound does not may be luck.

Poor trials stop early (successive halving over the runs, :data:`RUNG_FRACTIONS`): a trial
flies a quarter of its runs, then half, then all; after each rung it stops when it cannot
become feasible any more (:func:`hopeless`: a confidently wrong run, or too few runs left to
reach the target) or when optuna's ``SuccessiveHalvingPruner`` does not place it in the
better half of the trials at that rung.  A stopped trial is told to optuna as pruned, keeps
the records it flew (``arva-es campaign --out TRIAL --resume`` completes it) and is never the
result: only trials that flew every run are compared.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

from arva_es.design.config import EXTENDS, PACKAGED, find_config, packaged_configs, parse_config, read_config_text
from arva_es.design.config_text import key_path, with_values
from arva_es.errors import InputError
from arva_es.files import write_json_atomic, write_text_atomic
from arva_es.pool import check_scheduler, executor

from .report import wilson_interval
from .run import design_of
from .runner import MANIFEST, check_runs, fly_campaign, read_records, workers
from .spec import CampaignSpecError, parse_spec, read_spec_text

#: Searched ES parameters: (name, low, high, log scale); a float unless low and high are ints.
#: The gain is searched as kappa*alpha_max, the gain of the orbit-averaged gradient descent
#: (docs/design-notes/tuning.md), so that the orbit size and the descent's speed are two
#: independent choices; kappa = kappa_alpha / alpha_max.  The ranges hold the paper's tuning
#: (alpha_max 20, kappa*alpha 1.4, omega 0.65, lambda 20 s, cutoff 0.3 Hz, no orbit schedule:
#: ratio 1) and tuned.toml's, and reach the small orbits the default campaign needs: the ES
#: settles where the orbit-averaged map is least, up to 2 m from p* for the paper's 5.6 m
#: orbit, so alpha_max goes down to 1 (0.7 m/s, 1.2 m orbit at omega 0.65).  omega stops where
#: the low-level loops' time-scale check (>= 10 x omega) still passes with the shipped LQR
#: weights; the cutoff where the 1 Hz Tustin pole stays > 0.  The orbit schedule
#: (firmware/CONTROLLER.md): the small orbit alpha_near = ratio * alpha_max, flown once the
#: loiter centre moved at most settle_step_m (up to 1.5 m, below release_step_m) over each of
#: settle_orbits orbits.
ES_SPACE = (("alpha_max", 1.0, 40.0, True), ("kappa_alpha", 0.2, 5.0, True), ("omega_rad_s", 0.3, 0.68, True),
         ("alpha_filter_lambda_s", 1.0, 60.0, True), ("lowpass_cutoff_hz", 0.05, 0.31, True),
            ("alpha_near_ratio", 0.1, 1.0, True), ("settle_step_m", 0.1, 1.5, True), ("settle_orbits", 1, 4, False))
#: Searched mission parameters, as :data:`ES_SPACE`; low False and high True: a switch.  The
#: first signal: any valid sample (the paper's rule, margin 0) or one above detect_margin x the
#: qualified EMI (above the EMI floor, 1.26 x: check detection; at most 6 x keeps every reading
#: above it within half a strip spacing of a 15 m deep victim), detect_samples readings in a row
#: (a count of valid samples under the paper's rule).  The strip resume: after 30 s without a
#: signal (six receiver silences of es.signal_timeout_s) up to 86400 s (never, the paper's).  The
#: aperture pattern: off (the paper's mission) or at most aperture_time_s (one turn of the orbit
#: at the design depth, 40 s with the shipped pattern values, must fit: check aperture) for fits
#: whose radius is at most aperture_entry_radius_m.  A value a switch makes moot (the margin of
#: the paper's rule, the pattern's values when it is off) is not written.  DIG is left above
#: dig_release_radius_m (from the paper's 1 m to 3 m).
MISSION_SPACE = (("detect_above_floor", False, True, False), ("detect_margin", 1.3, 6.0, True),
                 ("detect_samples", 1, 5, False), ("strip_resume_s", 30.0, 86400.0, True),
                 ("aperture_on", False, True, False), ("aperture_time_s", 45.0, 180.0, True),
                 ("aperture_entry_radius_m", 1.0, 12.0, True), ("dig_release_radius_m", 1.0, 3.0, True))
#: The localisation's work rate: how soon an estimate the samples allow reaches the mission.
#: One of :data:`WORK_HZ`, the rates from the paper's 50 Hz up that divide the 250 Hz tick.
LOCATE_SPACE = (("work_hz", 50, 250, False),)
WORK_HZ = (50, 125, 250)
#: Every searched parameter.
SPACE = ES_SPACE + MISSION_SPACE + LOCATE_SPACE
#: Significant digits of a written value: a configuration a person can read, the same for the
#: starting values (kappa * alpha / alpha gives the paper's 0.07 back, not 0.07000000000000001).
DIGITS = 4
#: Objective of an infeasible trial: behind every feasible one (time to find <= duration), then by found rate.
INFEASIBLE = 1e6
#: Most trials a tuning runs (each is a campaign).
MAX_TRIALS = 10_000


def _number(config_text: str, key: str) -> float:
    """The value of ``key`` in a configuration (its overlay chain applied)."""
    table, name = key_path(key).split(".", 1)
    return float(getattr(getattr(parse_config(config_text), table), name))


def _within(name: str, value: float) -> float:
    """``value`` clamped into ``name``'s range in :data:`SPACE`: the stand-in of a value a
    switch makes moot, so that optuna accepts trial 0."""
    lo, hi = next((lo, hi) for n, lo, hi, _ in SPACE if n == name)
    return min(max(value, lo), hi)


def start_params(config_text: str) -> dict[str, float]:
    """The searched parameters (:data:`SPACE`) of a configuration: its own tuning and mission, trial 0."""
    n = {key: _number(config_text, key) for key in ("kappa", "alpha_max", "alpha_near", "omega_rad_s",
                                                     "alpha_filter_lambda_s", "lowpass_cutoff_hz",
                                                     "settle_step_m", "settle_orbits", "detect_margin",
                                                     "detect_samples", "strip_resume_s", "aperture_time_s",
                                                     "aperture_entry_radius_m", "dig_release_radius_m", "work_hz")}
    return {"alpha_max": n["alpha_max"], "kappa_alpha": _rounded(n["kappa"] * n["alpha_max"]),
            "omega_rad_s": n["omega_rad_s"], "alpha_filter_lambda_s": n["alpha_filter_lambda_s"],
            "lowpass_cutoff_hz": n["lowpass_cutoff_hz"], "alpha_near_ratio": _rounded(n["alpha_near"] / n["alpha_max"]),
            "settle_step_m": n["settle_step_m"], "settle_orbits": int(n["settle_orbits"]),
            "detect_above_floor": n["detect_margin"] > 0.0,
            "detect_margin": _within("detect_margin", n["detect_margin"]),
            "detect_samples": int(n["detect_samples"]), "strip_resume_s": n["strip_resume_s"],
            "aperture_on": n["aperture_time_s"] > 0.0,
            "aperture_time_s": _within("aperture_time_s", n["aperture_time_s"]),
            "aperture_entry_radius_m": n["aperture_entry_radius_m"],
            "dig_release_radius_m": n["dig_release_radius_m"], "work_hz": int(n["work_hz"])}


def _rounded(x: float) -> float:
    return float(f"{x:.{DIGITS}g}")


def config_values(params: dict[str, float]) -> dict[str, float]:
    """The configuration's ``key = value`` lines of the searched parameters ``params``.

    ``alpha_near = alpha_near_ratio * alpha_max`` (at most alpha_max: rounding is monotonic);
    ``detect_margin`` 0 under the paper's rule (``detect_above_floor`` False), and
    ``aperture_time_s`` 0 with the pattern off (``aperture_on`` False), the values these
    switches make moot left out (the configuration keeps its own).
    """
    alpha = _rounded(params["alpha_max"])
    values = {"alpha_max": alpha, "kappa": _rounded(params["kappa_alpha"] / alpha),
              "omega_rad_s": _rounded(params["omega_rad_s"]),
              "alpha_filter_lambda_s": _rounded(params["alpha_filter_lambda_s"]),
              "lowpass_cutoff_hz": _rounded(params["lowpass_cutoff_hz"]),
              "alpha_near": _rounded(min(1.0, params["alpha_near_ratio"]) * alpha),
              "settle_step_m": _rounded(params["settle_step_m"]), "settle_orbits": int(params["settle_orbits"]),
              "detect_margin": _rounded(params["detect_margin"]) if params["detect_above_floor"] else 0.0,
              "detect_samples": int(params["detect_samples"]),
              "strip_resume_s": _rounded(params["strip_resume_s"]),
              "aperture_time_s": _rounded(params["aperture_time_s"]) if params["aperture_on"] else 0.0,
              "dig_release_radius_m": _rounded(params["dig_release_radius_m"]), "work_hz": int(params["work_hz"])}
    if params["aperture_on"]:
        values["aperture_entry_radius_m"] = _rounded(params["aperture_entry_radius_m"])
    return values


def trial_config(config_text: str, params: dict[str, float]) -> str:
    """``config_text`` with the configuration values of a trial's parameters (:func:`config_values`)."""
    return with_values(config_text, config_values(params))


def suggest(trial) -> dict[str, float]:
    """A trial's parameters, drawn by optuna over :data:`SPACE` (a switch as a category)."""
    def one(name, lo, hi, log):
        if name == "work_hz":
            return trial.suggest_categorical(name, list(WORK_HZ))
        if isinstance(lo, bool):
            return trial.suggest_categorical(name, [False, True])
        if isinstance(lo, int) and isinstance(hi, int):
            return trial.suggest_int(name, lo, hi)
        return trial.suggest_float(name, lo, hi, log=log)
    return {name: one(name, lo, hi, log) for name, lo, hi, log in SPACE}


def trial_value(records: dict, duration_s: float, min_found: float) -> tuple[float, dict]:
    """Objective and summary of one trial's campaign records: the mission.

    The objective is the median time to find over all runs (nearest rank, a run not found
    counting as the run duration, so that every trial has a finite value); a trial is
    feasible when its found rate is at least ``min_found``, no run was confidently wrong and
    the design passed its checks.  The summary carries the Wilson 95 % lower bound of the
    found rate, the figure to hold against the target.
    """
    n = len(records)
    found = sum(r.get("mission_outcome") == "found" for r in records.values())
    wrong = sum(r.get("mission_outcome") == "confidently_wrong" for r in records.values())
    refused = any(r["outcome"] == "design_refused" for r in records.values())
    found_times = sorted(t for r in records.values() if r.get("mission_outcome") == "found"
                         and (t := (r.get("mission") or {}).get("time_to_find_s")) is not None)
    rank = max(1, math.ceil(0.5 * n - 1e-9))
    median = (found_times[rank - 1] if rank <= len(found_times) else duration_s) if n else None
    rate = found / n if n else 0.0
    feasible = not refused and wrong == 0 and rate >= min_found
    value = median if feasible else INFEASIBLE * (2.0 - rate) + wrong
    lo, _ = wilson_interval(found, n)
    return value, {"runs": n, "found": found, "found_rate": rate, "found_wilson95_low": lo,
                   "confidently_wrong": wrong, "median_time_to_find_s": median,
                   "median_run_found": n > 0 and rank <= len(found_times), "feasible": feasible,
                   "design_refused": refused, "few_runs": feasible and lo < min_found}


#: Rungs of the successive halving, as fractions of ``--runs``: a trial flies the first
#: quarter of its runs, then half, then all, and may be stopped after each rung.
RUNG_FRACTIONS = (0.25, 0.5, 1.0)


def rungs(runs: int) -> list[int]:
    """The run counts after which a trial of ``runs`` runs is judged (each rung flies more runs)."""
    return sorted({max(1, math.ceil(runs * f)) for f in RUNG_FRACTIONS})


def hopeless(summary: dict, runs: int, min_found: float) -> str | None:
    """Why a trial cannot become feasible whatever its remaining runs do (None if it still can):
    a refused design, a confidently wrong run, or too few runs left to reach ``min_found``."""
    if summary["design_refused"]:
        return "design refused"
    if summary["confidently_wrong"]:
        return f"{summary['confidently_wrong']} confidently wrong"
    if (summary["found"] + runs - summary["runs"]) < min_found * runs:
        return f"found < {min_found:g} even if every run left is found"
    return None


def trial_line(i: int, trials: int, summary: dict, values: dict, min_found: float) -> str:
    """The line printed for a trial: its values, found with the Wilson lower bound against the
    target, confidently wrong, the median time to find, and a caveat when feasibility rests
    on too few runs."""
    s = summary
    median = ("-" if s["median_time_to_find_s"] is None else f"{s['median_time_to_find_s']:.1f} s"
              if s["median_run_found"] else f"not found (counted as {s['median_time_to_find_s']:g} s)")
    verdict = ("design refused" if s["design_refused"] else "feasible" if s["feasible"]
               else f"infeasible ({s['confidently_wrong']} confidently wrong)" if s["confidently_wrong"]
               else f"infeasible (found < {min_found:g})")
    if s.get("stopped"):
        verdict = f"stopped after {s['runs']} runs ({s['stopped']})"
    elif s["few_runs"]:
        verdict += (f" on {s['runs']} runs only: the Wilson 95 % lower bound "
                    f"{100 * s['found_wilson95_low']:.1f} % is below {100 * min_found:g} %; "
                    "confirm with more --runs")
    shown = ", ".join(f"{k} {v:g}" for k, v in values.items())
    return (f"trial {i + 1}/{trials}: {shown} -> found {s['found']}/{s['runs']}, Wilson 95 % lower bound "
            f"{100 * s['found_wilson95_low']:.1f} % (target {100 * min_found:g} %), confidently wrong "
            f"{s['confidently_wrong']}, median time to find {median}; {verdict}")


def tuned_header(best: dict, trials: int, config_source: str, spec, min_success: float) -> str:
    """The comment block heading ``tuned.toml``: what was tuned, on what, and the result."""
    import textwrap
    median = ("-" if best["median_time_to_find_s"] is None else f"{best['median_time_to_find_s']:.1f} s"
              if best["median_run_found"] else "beyond the run (the median run is not found)")
    space = ", ".join(f"{name} on or off" if isinstance(lo, bool) else f"{name} in [{lo:g}, {hi:g}]"
                      for name, lo, hi, _ in SPACE)
    paragraphs = [
        "Written by `arva-es tune`: the ES tuning and mission with the lowest median time to find (first "
        "signal to the held dig point that stays within 0.5 m, over all runs) among those whose campaign "
        f"found the victim in at least {100 * min_success:g} % of the runs and was never confidently wrong.",
        f"Started from {config_source}; each of {trials} trial(s) flew {best['runs']} runs of the "
        f"campaign spec {spec.source or 'the packaged default'} ({spec.duration_s:g} s runs).",
        f"Searched (kappa as kappa_alpha / alpha_max, alpha_near as a ratio of alpha_max, detect_margin "
        f"0 unless detect_above_floor, aperture_time_s 0 unless aperture_on): {space}.",
        f"Result, trial {best['trial'] + 1}: " + ", ".join(f"{k} = {v:g}" for k, v in best["values"].items())
        + f"; found {best['found']}/{best['runs']} (Wilson 95 % lower bound {100 * best['found_wilson95_low']:.1f} %, "
        f"target {100 * min_success:g} %), confidently wrong {best['confidently_wrong']}, median time to find {median}.",
    ]
    if best["few_runs"]:
        paragraphs.append(f"Few runs: the lower bound is below {100 * min_success:g} %; fly a larger campaign "
                          "(arva-es campaign --config tuned.toml --runs 1000) before trusting it.")
    paragraphs.append("An overlay of the start (extends): it sets only the values the search changed, each "
                      "with the start's value beside it; every other value, and the reason for it, is the "
                      "start's.")
    lines = [line for p in paragraphs
             for line in textwrap.wrap(p, 92, break_long_words=False, break_on_hyphens=False)]
    return "".join(f"# {line}\n" for line in lines) + "\n"


def extends_of(config: str | None, out: Path) -> str:
    """What an overlay in ``out`` names as its base to stand on the configuration ``--config``
    names: a packaged configuration by its name (``paper``), a file by its path relative to
    ``out`` (an overlay's ``extends`` is resolved from its own folder)."""
    import os
    path = Path(str(find_config(config))).resolve()
    for name in packaged_configs():
        if Path(str(PACKAGED / f"{name}.toml")).resolve() == path:
            return name
    return Path(os.path.relpath(path, out.resolve())).as_posix()


def tuned_text(config_text: str, extends: str, values: dict, header: str) -> str:
    """The overlay ``extends = extends`` that sets the values of ``values`` that differ from
    ``config_text``'s (the start's), each with the start's value in its comment, under
    ``header``.

    Parameters
    ----------
    config_text : str
        The start configuration (a full file or itself an overlay).
    extends : str
        How the overlay names the start (:func:`extends_of`).
    values : dict
        The tuned configuration values (:func:`config_values`).
    header : str
        The comment block on top (:func:`tuned_header`).

    Returns
    -------
    str
        TOML text whose configuration is ``with_values(config_text, values)``.
    """
    import tomlkit
    start = parse_config(config_text)
    doc = tomlkit.document()
    doc.add(EXTENDS, extends)
    for name, value in values.items():
        table, key = key_path(name).split(".", 1)
        old = getattr(getattr(start, table), key)
        if old == value:
            continue
        if table not in doc:
            doc.add(tomlkit.nl())
            doc.add(table, tomlkit.table())
        item = tomlkit.item(value)
        item.comment(f"tuned; start: {old:g}")
        doc[table].add(key, item)
    return header + tomlkit.dumps(doc)


def tune(out: Path, *, trials: int, config: str | None = None, spec: str | None = None, runs: int = 200,
         min_success: float = 0.99, seed: int = 0, jobs: int | None = None, scheduler: str | None = None,
         max_minutes: float | None = None, as_json: bool = False, figures: bool = True) -> int:
    """``arva-es tune``: the search of the module docstring into ``out``.

    Parameters
    ----------
    out : Path
        The tuning folder (``tune.json``, ``tuned.toml``, a campaign folder per trial).
    trials : int
        Tunings tried, in [1, MAX_TRIALS]; the first is ``config``'s own.
    config, spec : str, optional
        Start configuration (a file or a packaged name; default the recommended one), which
        ``tuned.toml`` is an overlay of, and the campaign spec each trial flies.
    runs : int
        Campaign runs per trial, in [1, MAX_RUNS].
    min_success : float
        A trial is feasible if its success rate is at least this, in [0, 1].
    seed : int
        Seed of the optimiser.
    jobs, scheduler
        As for ``arva-es campaign``.
    max_minutes : float, optional
        No trial starts after this many minutes (the one under way completes): a search that
        must end by a time.
    as_json, figures : bool

    Returns
    -------
    int
        0 if a feasible tuning was found, 1 if none was.
    """
    import optuna
    if not 1 <= trials <= MAX_TRIALS:
        raise InputError(f"--trials must be an integer in [1, {MAX_TRIALS}], got {trials}")
    check_runs(runs)
    if not 0.0 <= min_success <= 1.0:
        raise InputError(f"--min-success must be in [0, 1], got {min_success}")
    if max_minutes is not None and not (math.isfinite(max_minutes) and max_minutes > 0.0):
        raise InputError(f"--max-minutes must be a positive number of minutes, got {max_minutes}")
    scheduler = check_scheduler(scheduler)
    jobs = workers(jobs, scheduler, runs, "tune")
    config_text, config_source = read_config_text(config)
    extends = extends_of(config, out)
    spec_text, spec_source = read_spec_text(spec)
    parsed = parse_spec(spec_text, source=spec_source)
    if (out / "tune.json").exists():
        raise CampaignSpecError(f"{out}: holds a tuning already; choose another --out")
    quiet = as_json
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    import warnings
    with warnings.catch_warnings():              # multivariate TPE is flagged experimental
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        sampler = optuna.samplers.TPESampler(seed=seed, multivariate=True)
    # successive halving over the runs: at each rung a trial goes on only while it ranks in the
    # better half of the trials that reached that rung, and while it can still be feasible
    pruner = optuna.pruners.SuccessiveHalvingPruner(min_resource=rungs(runs)[0], reduction_factor=2)
    study = optuna.create_study(direction="minimize", sampler=sampler, pruner=pruner)
    study.enqueue_trial(start_params(config_text))   # the starting tuning is trial 0
    done = []
    started = time.perf_counter()
    for i in range(trials):
        if done and max_minutes is not None and time.perf_counter() - started >= 60.0 * max_minutes:
            print(f"arva-es tune: --max-minutes {max_minutes:g} reached after {len(done)} of {trials} trials",
                  file=sys.stderr, flush=True)
            break
        trial = study.ask()
        params = suggest(trial)
        values = config_values(params)
        text = with_values(config_text, values)
        folder = out / f"trial-{i:03d}"
        design = design_of(text)
        if design.ok:
            from arva_es.host_sim.loops.compiled_loop import load_module
            load_module(design)
        t0 = time.perf_counter()
        stopped = None
        with executor(jobs, scheduler) as map_unordered:     # contacted before anything is written
            write_json_atomic(folder / MANIFEST, {"config_source": f"tune trial {i}", "spec_source": parsed.source,
                                                  "config_text": text, "spec_text": spec_text, "runs": runs})
            for n in rungs(runs):
                records = fly_campaign(folder, text, spec_text, n, map_unordered, quiet,
                                       label=f"trial {i + 1}/{trials}")
                value, summary = trial_value(records, parsed.duration_s, min_success)
                if n == runs:
                    break
                trial.report(value, n)
                stopped = hopeless(summary, runs, min_success) or (
                    "successive halving: not in the better half at this rung" if trial.should_prune() else None)
                if stopped:
                    break
        if stopped:
            study.tell(trial, state=optuna.trial.TrialState.PRUNED)
        else:
            study.tell(trial, value)
        summary["stopped"] = stopped
        done.append({"trial": i, "params": params, "values": values, "objective": value, **summary,
                     "folder": str(folder), "wall_s": time.perf_counter() - t0})
        print(trial_line(i, trials, summary, values, min_success), file=sys.stderr, flush=True)
    complete = [t for t in done if not t["stopped"]] or done    # a stopped trial flew fewer runs
    best = min(complete, key=lambda t: t["objective"])
    result = {"best": best, "trials": done, "min_success": min_success, "runs_per_trial": runs,
              "wall_s": time.perf_counter() - started}
    if best["feasible"] and not best["stopped"]:
        header = tuned_header(best, len(done), config_source, parsed, min_success)
        write_text_atomic(out / "tuned.toml", tuned_text(config_text, extends, best["values"], header))
        from .report import write_report
        folder = Path(best["folder"])
        text = with_values(config_text, best["values"])
        rep = write_report(folder, read_records(folder), design_of(text), text, spec_text, wall_s=best["wall_s"],
                           jobs=jobs, scheduler=f"tune trial {best['trial']}", figures=figures)
        result["tuned_config"] = str(out / "tuned.toml")
        result["report"] = rep["report_json"]
    write_json_atomic(out / "tune.json", result)
    if as_json:
        print(json.dumps(result, sort_keys=True))
    else:
        print("best " + trial_line(best["trial"], trials, best, best["values"], min_success))
        print(f"tuned configuration: {result.get('tuned_config', 'none (no feasible trial)')}")
    return 0 if best["feasible"] and not best["stopped"] else 1
