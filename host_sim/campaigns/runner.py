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
as they complete; records do not depend on the backend or the order.
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from arva_es.design import parse_config
from arva_es.design.config import read_config_text
from arva_es.errors import DesignRefused, InputError
from arva_es.files import write_json_atomic, write_text_atomic

from .run import FAILURES, design_of, run_record
from .spec import DEFAULT_SPEC_PATH, CampaignSpecError, parse_spec

MANIFEST = "campaign.json"
RECORDS = "records.jsonl"


def _refusal(design) -> str:
    return str(DesignRefused.of(design, "every run is recorded as design_refused"))


class CampaignFolderError(InputError):
    """The --out folder cannot hold this campaign (another campaign is there, or none to resume)."""


# ------------------------------------------------------------------------------ the records

def read_records(out: Path) -> dict[int, dict]:
    """The complete records in ``out/records.jsonl`` by run id.

    A last line cut short by an interruption (no newline, or not JSON) is dropped and the
    file truncated to the last complete record, so appending continues cleanly.
    """
    path = out / RECORDS
    if not path.exists():
        return {}
    data = path.read_bytes()
    records, good = {}, 0
    for line in data.splitlines(keepends=True):
        if not line.endswith(b"\n"):
            break
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            break
        records[int(rec["run"])] = rec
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
    try:
        return json.loads((out / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise CampaignFolderError(f"{out}: no campaign to read ({MANIFEST}: {exc})") from None


# ----------------------------------------------------------------------------- the backends

@contextlib.contextmanager
def executor(jobs: int, scheduler: str | None):
    """``(submit, as_completed)`` of local worker processes or of a Dask client.

    ``submit(fn, *args)`` returns a future with ``.result()``; ``as_completed(futures)``
    yields them as they finish.  Workers forked locally inherit the parent's computed design.
    """
    if scheduler is None:
        ctx = multiprocessing.get_context("fork") if "fork" in multiprocessing.get_all_start_methods() else None
        pool = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx)
        try:
            yield pool.submit, as_completed
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        return
    from dask.distributed import Client, LocalCluster
    from dask.distributed import as_completed as dask_as_completed
    cluster = None
    if scheduler == "local":
        cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=40)
        client = Client(cluster)
    else:
        client = Client(scheduler, timeout="20s")
    try:
        yield (lambda fn, *args: client.submit(fn, *args, pure=False)), dask_as_completed
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _progress(total: int, initial: int, quiet: bool):
    if quiet:
        return None
    from tqdm import tqdm
    try:
        size = os.get_terminal_size(sys.stderr.fileno())
    except (OSError, ValueError, AttributeError):
        size = os.terminal_size((0, 0))
    # A terminal that reports 0 x 0 (a pty nobody sized: `script` without a terminal, some CI
    # runners) hides tqdm's bar (0 columns, 0 rows to draw in): draw 80 x 24 there instead.
    width = {"dynamic_ncols": True} if size.columns > 0 and size.lines > 0 else {"ncols": 80, "nrows": 24}
    return tqdm(total=total, initial=initial, unit="run", desc="campaign", file=sys.stderr,
                smoothing=0.1, **width)


def fly_campaign(out: Path, config_text: str, spec_text: str, runs: int, jobs: int,
                 scheduler: str | None, quiet: bool) -> dict[int, dict]:
    """Fly the runs of ``range(runs)`` not yet in ``out``; returns all records by run id."""
    records = read_records(out)
    todo = [i for i in range(runs) if i not in records]
    bar = _progress(runs, runs - len(todo), quiet)
    failures = sum(r["outcome"] in FAILURES for i, r in records.items() if i < runs)
    writer = RecordWriter(out)
    try:
        if todo:
            with executor(jobs, scheduler) as (submit, completed):
                futures = [submit(run_record, i, config_text, spec_text) for i in todo]
                for fut in completed(futures):
                    rec = fut.result()
                    writer.append(rec)
                    records[rec["run"]] = rec
                    failures += rec["outcome"] in FAILURES
                    if bar is not None:
                        bar.set_postfix_str(f"failures {failures}", refresh=False)
                        bar.update(1)
    finally:
        writer.close()
        if bar is not None:
            bar.close()
    return {i: records[i] for i in range(runs) if i in records}


# ------------------------------------------------------------------------------------- CLI

def _read(path, default, what: str, error) -> tuple[str, str]:
    p = Path(path) if path is not None else default
    try:
        return p.read_text(encoding="utf-8"), str(p)
    except OSError as exc:
        raise error(f"{p}: cannot read {what}: {exc.strerror}") from None


def main(args) -> int:
    """Handler of ``arva-es campaign`` (arguments parsed in arva_es/cli.py).

    Returns 0 when every run is recorded and the report written, 1 if the design fails its
    checks (the runs are then recorded as ``design_refused``, nothing is flown).
    """
    out = Path(args.out)
    if args.jobs is not None and args.jobs < 1:
        raise InputError(f"--jobs must be >= 1, got {args.jobs}")
    if args.runs is not None and args.runs < 1:
        raise InputError(f"--runs must be >= 1, got {args.runs}")
    jobs = args.jobs or os.cpu_count() or 1
    if args.resume:
        manifest = load_manifest(out)
        config_text, spec_text = manifest["config_text"], manifest["spec_text"]
        for given, stored, what in ((args.config, config_text, "configuration"), (args.spec, spec_text, "spec")):
            if given is not None and Path(given).read_text(encoding="utf-8") != stored:
                raise CampaignFolderError(f"{out}: --resume with another {what} than the campaign's ({given})")
        runs = args.runs or manifest["runs"]
    else:
        config_text, config_src = read_config_text(args.config)
        spec_text, spec_src = _read(args.spec, DEFAULT_SPEC_PATH, "campaign spec", CampaignSpecError)
        parse_config(config_text, source=config_src)
        spec = parse_spec(spec_text, source=spec_src)
        runs = args.runs or spec.runs
        if (out / MANIFEST).exists() or (out / RECORDS).exists():
            raise CampaignFolderError(f"{out}: holds a campaign already; --resume it or choose another --out")
        write_json_atomic(out / MANIFEST, {"config_source": config_src, "spec_source": spec_src,
                                           "config_text": config_text, "spec_text": spec_text, "runs": runs})
    parse_spec(spec_text, source="campaign spec")          # the stored spec must still be valid
    design = design_of(config_text)
    refused = not design.ok
    if refused:
        print(f"arva-es campaign: {_refusal(design)}", file=sys.stderr)
    else:
        from arva_es.host_sim.loops.compiled_loop import load_module
        load_module(design)                                 # build once, before the workers start
    quiet = args.json or not sys.stderr.isatty()
    t0 = time.perf_counter()
    records = fly_campaign(out, config_text, spec_text, runs, jobs, args.scheduler, quiet)
    wall = time.perf_counter() - t0
    from .report import write_report
    report = write_report(out, records, design, config_text, spec_text, wall_s=wall, jobs=jobs,
                          scheduler=args.scheduler or "local processes", figures=not args.no_figures)
    if args.json:
        print(json.dumps(report, sort_keys=True))
    else:
        print((out / "report.txt").read_text(encoding="utf-8"), end="")
    return 1 if refused else 0


def refly(args) -> int:
    """``arva-es sim --campaign DIR --run ID``: fly one campaign run again and check its bits."""
    out = Path(args.campaign)
    manifest = load_manifest(out)
    records = read_records(out)
    if args.run not in records:
        raise CampaignFolderError(f"{out}: run {args.run} is not among the {len(records)} recorded runs")
    from .run import fly_and_judge
    from .spec import RunScenario, sample_run
    stored = records[args.run]
    design = design_of(manifest["config_text"])
    spec = parse_spec(manifest["spec_text"], source="campaign spec")
    scenario = RunScenario.from_json(stored["scenario"])
    if sample_run(spec, design, args.run).to_json() != stored["scenario"]:
        print(f"arva-es sim: run {args.run} of {out} is not the run this spec draws", file=sys.stderr)
        return 1
    if stored["outcome"] == "design_refused":
        raise DesignRefused.of(design, "not flying it")
    judged, result, _ = fly_and_judge(design, spec, scenario)
    same = all(judged[k] == stored.get(k) for k in ("digest", "metrics", "mission", "outcome", "mission_outcome"))
    dest = Path(args.out)
    summary = {"campaign": str(out), "run": args.run, **judged, "same_bits_as_record": same}
    if not args.no_figures:
        from arva_es.host_sim.judging.figures import save_paper_figure
        summary["figure"] = str(save_paper_figure(result, dest / "paper_figure.png",
                                                  title=f"campaign {out.name}, run {args.run}: {judged['outcome']}, "
                                                        f"mission {judged['mission_outcome']}"))
    write_json_atomic(dest / "metrics.json", summary)
    if args.json:
        print(json.dumps(summary, sort_keys=True))
    else:
        m, mi = judged["metrics"], judged["mission"]
        print(f"run {args.run}: {judged['outcome']} ({judged['reason']}); t_box5 {m['t_box5_s']}, "
              f"t_box1 {m['t_box1_s']}, final error {m['final_centre_error_m']} m")
        print(f"mission: {judged['mission_outcome']} ({judged['mission_reason']}); dig point error "
              f"{mi.get('dig_point_error_m')} m, t_dig {mi.get('t_dig_s')} s, DIG entry {mi.get('t_dig_entry_s')} s")
        print(f"same bits as the campaign record: {'yes' if same else 'NO'}")
        print(f"metrics: {dest / 'metrics.json'}" + (f"\nfigure:  {summary['figure']}" if "figure" in summary else ""))
    return 0 if same else 1
