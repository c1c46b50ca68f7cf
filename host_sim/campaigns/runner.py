"""``arva-es campaign``: fly a Monte Carlo campaign on local processes or a Dask cluster.

The campaign folder (``--out``) holds

``campaign.json``
    the configuration and spec texts the runs are drawn from (written first, atomically);
``records.jsonl``
    one JSON record per finished run (host_sim/campaigns/run.py), appended and flushed as each
    run finishes, so an interrupted campaign loses nothing and ``--resume`` flies only the
    missing run ids;
``report.json``, ``report.txt``, ``*.png``
    the report of host_sim/campaigns/report.py, rewritten when the campaign completes.

Local worker processes (``--jobs``, default all cores) and Dask (``--scheduler
tcp://host:port``, or ``local`` for a LocalCluster of ``--jobs`` single-threaded workers) run
the same function, :func:`arva_es.host_sim.campaigns.run.run_record`, and results are consumed
as they complete (:mod:`arva_es.pool`); records do not depend on the backend or the order.
Every argument is checked, and the scheduler contacted, before anything is written.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import time
from pathlib import Path

from arva_es import progress
from arva_es.design import parse_config
from arva_es.design.config import read_config_text
from arva_es.errors import DesignRefused, InputError
from arva_es.files import write_json_atomic
from arva_es.pool import cap_jobs, check_scheduler, cores, executor

from .run import FAILURES, design_of, run_record
from .spec import MAX_RUNS, parse_spec, read_spec_text

MANIFEST = "campaign.json"
RECORDS = "records.jsonl"


def _refusal(design) -> str:
    return str(DesignRefused.of(design, "every run is recorded as design_refused"))


class CampaignFolderError(InputError):
    """The --out folder cannot hold this campaign (another campaign is there, or none to resume)."""


# ------------------------------------------------------------------------------ the records

def _record(line: bytes, path: Path, number: int) -> dict:
    """One line of ``records.jsonl`` as a record, or CampaignFolderError naming the line."""
    def bad(why: str):
        text = line.decode("utf-8", "replace").strip()
        shown = text if len(text) <= 60 else text[:57] + "..."
        return CampaignFolderError(f"{path}: line {number} is not a campaign record ({why}): {shown!r}; "
                                   "fix or remove that line and --resume")
    try:
        rec = json.loads(line)
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise bad("not JSON") from None
    if not isinstance(rec, dict):
        raise bad("not a JSON object")
    run = rec.get("run")
    if isinstance(run, bool) or not isinstance(run, int) or not 0 <= run < MAX_RUNS:
        raise bad(f"no run id: 'run' must be an integer in [0, {MAX_RUNS}), got {run!r}")
    if not isinstance(rec.get("outcome"), str):
        raise bad("no outcome")
    return rec


def read_records(out: Path) -> dict[int, dict]:
    """The records in ``out/records.jsonl`` by run id.

    A last line cut short by an interruption (no newline) is dropped and the file truncated
    to the last complete record, so appending continues cleanly.  Any complete line that is
    not a record, or a run recorded twice, is an error naming the line: never silently cut.

    Raises
    ------
    CampaignFolderError
        A line that is not a record, a run id recorded twice.
    """
    path = out / RECORDS
    if not path.exists():
        return {}
    data = path.read_bytes()
    records, lines, good = {}, {}, 0
    for number, line in enumerate(data.splitlines(keepends=True), 1):
        if not line.endswith(b"\n"):
            break
        rec = _record(line, path, number)
        if rec["run"] in records:
            raise CampaignFolderError(f"{path}: line {number} records run {rec['run']} again "
                                      f"(first on line {lines[rec['run']]}); remove one and --resume")
        records[rec["run"]], lines[rec["run"]] = rec, number
        good += len(line)
    if good != len(data):
        with open(path, "r+b") as f:
            f.truncate(good)
    return records


class RecordWriter:
    """Appends one record per line; each is flushed and fsync'ed before the next run counts."""

    def __init__(self, out: Path):
        self._f = open(out / RECORDS, "a", encoding="utf-8")

    def append(self, record: dict) -> None:
        self._f.write(json.dumps(record, sort_keys=True, allow_nan=False) + "\n")
        self._f.flush()
        os.fsync(self._f.fileno())

    def close(self) -> None:
        self._f.close()


def load_manifest(out: Path) -> dict:
    """The manifest of the campaign in ``out``; CampaignFolderError if there is none or it is damaged."""
    try:
        manifest = json.loads((out / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CampaignFolderError(f"{out}: no campaign to read ({MANIFEST}: {exc})") from None
    if not (isinstance(manifest, dict) and isinstance(manifest.get("config_text"), str)
            and isinstance(manifest.get("spec_text"), str) and isinstance(manifest.get("runs"), int)):
        raise CampaignFolderError(f"{out}/{MANIFEST}: not a campaign manifest (config_text, spec_text, runs)")
    return manifest


# ------------------------------------------------------------------------------- the flying

def fly_campaign(out: Path, config_text: str, spec_text: str, runs: int, map_unordered,
                 quiet: bool, label: str = "campaign") -> dict[int, dict]:
    """Fly the runs of ``range(runs)`` not yet in ``out``; returns all records by run id.

    ``map_unordered`` is what :func:`arva_es.pool.executor` yields; None when no run is left.
    ``label`` names the progress bar (drawn unless ``quiet``, when stderr is a terminal).
    """
    records = read_records(out)
    todo = [i for i in range(runs) if i not in records]
    failures = sum(r["outcome"] in FAILURES for i, r in records.items() if i < runs)
    writer = RecordWriter(out)
    try:
        with progress.bar(runs, label, "run", initial=runs - len(todo), quiet=quiet) as bar:
            if todo:
                for rec in map_unordered(run_record, ((i, config_text, spec_text) for i in todo)):
                    writer.append(rec)
                    records[rec["run"]] = rec
                    failures += rec["outcome"] in FAILURES
                    bar.set_postfix_str(f"failures {failures}", refresh=False)
                    bar.update(1)
    finally:
        writer.close()
    return {i: records[i] for i in range(runs) if i in records}


def check_runs(runs: int | None, flag: str = "--runs") -> int | None:
    """``--runs``: None (the spec's) or an integer in [1, MAX_RUNS], the spec's own bounds."""
    if runs is not None and not 1 <= runs <= MAX_RUNS:
        raise InputError(f"{flag} must be an integer in [1, {MAX_RUNS}] (the spec's bounds), got {runs}")
    return runs


def workers(jobs: int | None, scheduler: str | None, runs_left: int, command: str) -> int:
    """Worker processes: ``--jobs`` capped at the cores and the runs left (said on stderr
    when a given value is capped); a remote scheduler's workers are its own."""
    if scheduler not in (None, "local"):
        if jobs is not None and jobs < 1:
            raise InputError(f"--jobs must be >= 1, got {jobs}")
        return jobs or cores()
    n, note = cap_jobs(jobs, runs_left)
    if note:
        print(f"arva-es {command}: {note}", file=sys.stderr)
    return n


# ------------------------------------------------------------------------------------- CLI

def run_campaign(out: Path, *, config: str | None = None, spec: str | None = None, runs: int | None = None,
                 jobs: int | None = None, scheduler: str | None = None, resume: bool = False,
                 as_json: bool = False, figures: bool = True) -> int:
    """``arva-es campaign``: fly the campaign into ``out`` and write its report.

    Parameters
    ----------
    out : Path
        The campaign folder.
    config, spec : str, optional
        Configuration (a file or a packaged name) and campaign spec; default the packaged
        ones, or with ``resume`` the campaign's (a given one must be the same text).
    runs : int, optional
        Runs of the campaign, in [1, MAX_RUNS]; default the spec's (or the manifest's).
    jobs : int, optional
        Local worker processes (default all cores), capped at the cores and the runs left.
    scheduler : str, optional
        ``local`` or a Dask scheduler address; contacted before anything is written.
    resume, as_json, figures : bool

    Returns
    -------
    int
        0 when every run is recorded and the report written, 1 if the design fails its
        checks (the runs are then recorded as ``design_refused``, nothing is flown).

    Raises
    ------
    InputError, ConfigError, CampaignSpecError, CampaignFolderError
        A bad argument, file or folder; nothing is written.
    """
    scheduler = check_scheduler(scheduler)
    check_runs(runs)
    if jobs is not None and jobs < 1:
        raise InputError(f"--jobs must be >= 1, got {jobs}")
    if resume:
        manifest = load_manifest(out)
        config_text, spec_text = manifest["config_text"], manifest["spec_text"]
        for given, stored, what, read in ((config, config_text, "configuration", read_config_text),
                                          (spec, spec_text, "spec", read_spec_text)):
            if given is not None and read(given)[0] != stored:
                raise CampaignFolderError(f"{out}: --resume with another {what} than the campaign's ({given})")
        runs = runs or manifest["runs"]
        done = read_records(out)
    else:
        config_text, config_src = read_config_text(config)
        spec_text, spec_src = read_spec_text(spec)
        parse_config(config_text, source=config_src)
        runs = runs or parse_spec(spec_text, source=spec_src).runs
        if (out / MANIFEST).exists() or (out / RECORDS).exists():
            raise CampaignFolderError(f"{out}: holds a campaign already; --resume it or choose another --out")
        done = {}
    parse_spec(spec_text, source="campaign spec")          # the stored spec must still be valid
    left = sum(i not in done for i in range(runs))
    jobs = workers(jobs, scheduler, left, "campaign")
    with (executor(jobs, scheduler) if left else contextlib.nullcontext()) as map_unordered:
        design = design_of(config_text)
        refused = not design.ok
        if refused:
            print(f"arva-es campaign: {_refusal(design)}", file=sys.stderr)
        elif left:
            from arva_es.host_sim.loops.compiled_loop import load_module
            load_module(design)                             # build once, before the workers start
        if not resume:
            write_json_atomic(out / MANIFEST, {"config_source": config_src, "spec_source": spec_src,
                                               "config_text": config_text, "spec_text": spec_text, "runs": runs})
        t0 = time.perf_counter()
        records = fly_campaign(out, config_text, spec_text, runs, map_unordered, as_json)
        wall = time.perf_counter() - t0
    from .report import write_report
    report = write_report(out, records, design, config_text, spec_text, wall_s=wall, jobs=jobs,
                          scheduler=scheduler or "local processes", figures=figures)
    if as_json:
        print(json.dumps(report, sort_keys=True))
    else:
        print((out / "report.txt").read_text(encoding="utf-8"), end="")
    return 1 if refused else 0


def _fmt(value, unit: str = "", digits: int = 2) -> str:
    """A figure for a person: rounded, ``never`` for a time that did not happen."""
    if value is None:
        return "never" if unit == " s" else "none"
    return f"{value:.{digits}f}{unit}"


def refly(campaign: Path, run: int, out: Path, *, figures: bool = True, as_json: bool = False) -> int:
    """``arva-es sim --campaign DIR --run ID``: fly one campaign run again and check its bits.

    The ES figures printed are those of the flight the run's ES outcome was judged on: the
    mission flight, or the ES-only re-flight (localisation off) when the mission entered DIG
    before the ES reached the 1x1 m box; the mission figures and the figure are the mission
    flight's.  Each line says which.

    Returns
    -------
    int
        0 if the flight gives the recorded bits, 1 if not (or the spec no longer draws the run).
    """
    campaign = Path(campaign)
    manifest = load_manifest(campaign)
    records = read_records(campaign)
    if run not in records:
        raise CampaignFolderError(f"{campaign}: run {run} is not among the {len(records)} recorded runs")
    from .run import fly_and_judge
    from .spec import RunScenario, sample_run
    stored = records[run]
    design = design_of(manifest["config_text"])
    spec = parse_spec(manifest["spec_text"], source="campaign spec")
    scenario = RunScenario.from_json(stored["scenario"])
    if sample_run(spec, design, run).to_json() != stored["scenario"]:
        print(f"arva-es sim: run {run} of {campaign} is not the run this spec draws", file=sys.stderr)
        return 1
    if stored["outcome"] == "design_refused":
        raise DesignRefused.of(design, "not flying it")
    judged, result, es_only = fly_and_judge(design, spec, scenario)
    same = all(judged[k] == stored.get(k) for k in ("digest", "metrics", "mission", "outcome", "mission_outcome"))
    summary = {"campaign": str(campaign), "run": run, **judged, "same_bits_as_record": same}
    if figures:
        from arva_es.host_sim.judging.figures import save_paper_figure
        summary["figure"] = str(save_paper_figure(result, out / "paper_figure.png",
                                                  title=f"campaign {campaign.name}, run {run}: mission flight; "
                                                        f"ES {judged['outcome']}, mission {judged['mission_outcome']}"))
    write_json_atomic(out / "metrics.json", summary)
    if as_json:
        print(json.dumps(summary, sort_keys=True))
        return 0 if same else 1
    m, mi = judged["metrics"], judged["mission"]
    if judged.get("es_flight") == "es_only":
        part = "" if es_only is None else f", parting from the mission at {es_only.extra['split_tick'] * result.dt:.1f} s"
        flight = f"the ES-only re-flight (localisation off{part}: the mission entered DIG before the 1x1 m box)"
    else:
        flight = "the mission flight"
    print(f"run {run}, ES judged on {flight}: {judged['outcome']} ({judged['reason']}); "
          f"t_box5 {_fmt(m.get('t_box5_s'), ' s', 1)}, t_box1 {_fmt(m.get('t_box1_s'), ' s', 1)}, "
          f"final centre error {_fmt(m.get('final_centre_error_m'), ' m')}")
    print(f"mission flight: {judged['mission_outcome']} ({judged['mission_reason']}); time to find "
          f"{_fmt(mi.get('time_to_find_s'), ' s', 1)}, held dig point error {_fmt(mi.get('held_dig_error_m'), ' m')} "
          f"(estimator frame {_fmt(mi.get('held_dig_error_estimator_frame_m'), ' m')}), last estimate error "
          f"{_fmt(mi.get('dig_point_error_m'), ' m')}, DIG entry {_fmt(mi.get('t_dig_entry_s'), ' s', 1)}")
    print(f"same bits as the campaign record: {'yes' if same else 'NO'}")
    print(f"metrics: {out / 'metrics.json'}"
          + (f"\nfigure (mission flight): {summary['figure']}" if "figure" in summary else ""))
    return 0 if same else 1
