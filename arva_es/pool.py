"""Where a campaign's runs execute: local worker processes or a Dask scheduler.

The bounds are checked before anything is written: :func:`cap_jobs` keeps ``--jobs`` at
most the cores and the runs left, :func:`check_scheduler` accepts ``local`` or a
``tcp://host:port`` / ``tls://host:port`` address.  Local workers die with their parent
(:func:`die_with_parent`), so a killed campaign leaves no process flying runs nobody records.
"""

from __future__ import annotations

import contextlib
import ctypes
import itertools
import multiprocessing
import os
import signal
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from urllib.parse import urlsplit

from arva_es.errors import InputError

#: Schemes of a Dask scheduler address.
SCHEDULER_SCHEMES = ("tcp", "tls")
#: Linux prctl option: the signal a process gets when its parent dies.
_PR_SET_PDEATHSIG = 1
#: Period of the parent watch where prctl is not available, s.
_WATCH_PERIOD_S = 0.5
#: How long a scheduler may take to answer before the command gives up, s.
SCHEDULER_TIMEOUT_S = 20.0


def cores() -> int:
    """The cores this process may run on (its CPU affinity, else the machine's)."""
    try:
        return len(os.sched_getaffinity(0)) or 1
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def cap_jobs(jobs: int | None, runs_left: int) -> tuple[int, str | None]:
    """Worker processes for ``runs_left`` runs: ``--jobs`` (default: all cores) capped.

    Returns
    -------
    (int, str or None)
        The number of workers, at least 1, at most :func:`cores` and ``runs_left``; and the
        sentence to print when a given ``--jobs`` was capped (None otherwise).

    Raises
    ------
    InputError
        ``--jobs`` below 1.
    """
    if jobs is not None and jobs < 1:
        raise InputError(f"--jobs must be >= 1, got {jobs}")
    n = cores()
    want = n if jobs is None else jobs
    capped = max(1, min(want, n, runs_left))
    if jobs is None or capped == jobs or runs_left == 0:
        return capped, None
    limits = [f"{n} cores"] if want > n else []
    limits += [f"{runs_left} runs to fly"] if want > runs_left else []
    return capped, f"--jobs {jobs} capped at {capped} ({' and '.join(limits)})"


def check_scheduler(address: str | None) -> str | None:
    """``--scheduler``: None (local processes), ``local`` (a LocalCluster) or a Dask address.

    Raises
    ------
    InputError
        Not ``local`` and not ``tcp://host:port`` or ``tls://host:port`` with a port in
        1..65535.
    """
    if address is None or address == "local":
        return address
    form = "expected 'local' or a Dask scheduler address tcp://host:port"
    try:
        parts = urlsplit(address)
        port = parts.port
    except ValueError as exc:
        raise InputError(f"--scheduler {address!r}: {form} ({exc})") from None
    if parts.scheme not in SCHEDULER_SCHEMES or not parts.hostname or port is None or not 0 < port < 65536 \
            or parts.path not in ("", "/") or parts.query or parts.fragment:
        raise InputError(f"--scheduler {address!r}: {form}")
    return address


def die_with_parent(parent: int) -> None:
    """Initializer of a worker process: end it when process ``parent`` ends.

    On Linux the kernel sends SIGKILL when the parent dies (``prctl(PR_SET_PDEATHSIG)``);
    elsewhere a daemon thread polls the parent's id.  A parent already gone when the worker
    starts (it died between the fork and here) ends the worker at once.
    """
    armed = False
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            armed = libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
        except (OSError, AttributeError):
            armed = False
    if os.getppid() != parent:
        os._exit(1)
    if armed:
        return

    def watch():
        while os.getppid() == parent:
            time.sleep(_WATCH_PERIOD_S)
        os._exit(1)

    threading.Thread(target=watch, name="die-with-parent", daemon=True).start()


def local_pool(jobs: int) -> ProcessPoolExecutor:
    """``jobs`` worker processes (forked where possible: they inherit the computed design)
    that die with this process."""
    ctx = multiprocessing.get_context("fork") if "fork" in multiprocessing.get_all_start_methods() else None
    return ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=die_with_parent,
                               initargs=(os.getpid(),))


#: Runs in flight per worker: enough to keep every worker busy, few enough that a million-run
#: campaign holds a few futures at a time, not a million.
IN_FLIGHT_PER_WORKER = 4


@contextlib.contextmanager
def executor(jobs: int, scheduler: str | None):
    """``map_unordered(fn, args)`` on local worker processes or on a Dask cluster.

    ``map_unordered`` calls ``fn(*a)`` for each tuple ``a`` of the iterable ``args`` and
    yields the results as they finish, with at most :data:`IN_FLIGHT_PER_WORKER` calls per
    worker submitted at a time.  Workers forked locally inherit the parent's computed
    design.  The scheduler is contacted on entry, so a caller that enters before writing
    anything leaves nothing behind when it cannot be reached.

    Raises
    ------
    InputError
        The scheduler does not answer within :data:`SCHEDULER_TIMEOUT_S`, or a local
        cluster cannot start.
    """
    if scheduler is None:
        pool = local_pool(jobs)
        try:
            yield lambda fn, args: _local_map(pool, fn, args, IN_FLIGHT_PER_WORKER * jobs)
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        return
    from dask.distributed import Client, LocalCluster
    cluster = None
    try:
        if scheduler == "local":
            cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=40)
            client = Client(cluster)
        else:
            client = Client(scheduler, timeout=f"{SCHEDULER_TIMEOUT_S:g}s")
    except (OSError, TimeoutError) as exc:
        if cluster is not None:
            cluster.close()
        what = "start a local Dask cluster" if scheduler == "local" else f"reach the Dask scheduler at {scheduler}"
        raise InputError(f"--scheduler: cannot {what} within {SCHEDULER_TIMEOUT_S:g} s "
                         f"({type(exc).__name__}: {' '.join(str(exc).split())[:200]})") from None
    try:
        workers = max(jobs, sum(client.nthreads().values()))
        yield lambda fn, args: _dask_map(client, fn, args, IN_FLIGHT_PER_WORKER * workers)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _local_map(pool, fn, args, window: int):
    it = iter(args)
    pending = {pool.submit(fn, *a) for a in itertools.islice(it, window)}
    while pending:
        done, pending = wait(pending, return_when=FIRST_COMPLETED)
        for fut in done:
            nxt = next(it, None)
            if nxt is not None:
                pending.add(pool.submit(fn, *nxt))
            yield fut.result()


def _dask_map(client, fn, args, window: int):
    from dask.distributed import as_completed
    it = iter(args)
    running = as_completed([client.submit(fn, *a, pure=False) for a in itertools.islice(it, window)])
    for fut in running:
        nxt = next(it, None)
        if nxt is not None:
            running.add(client.submit(fn, *nxt, pure=False))
        yield fut.result()
