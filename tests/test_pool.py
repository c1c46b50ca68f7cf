"""Where a campaign's runs execute: bounds on --jobs and --scheduler, and workers that die
with their parent."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from arva_es.errors import InputError
from arva_es.pool import cap_jobs, check_scheduler, cores
from tests.processes import alive, kill_parent_and_check_workers_die


def test_jobs_are_capped_at_the_cores_and_the_runs_left():
    n = cores()
    assert cap_jobs(None, 10_000) == (n, None)
    assert cap_jobs(None, 1) == (1, None)
    jobs, note = cap_jobs(100_000, 2)
    assert jobs == min(n, 2) and note.startswith("--jobs 100000 capped at") and "runs to fly" in note
    jobs, note = cap_jobs(n + 7, 10_000)
    assert jobs == n and note == f"--jobs {n + 7} capped at {n} ({n} cores)"
    assert cap_jobs(1, 10_000) == (1, None)
    with pytest.raises(InputError, match="--jobs must be >= 1"):
        cap_jobs(0, 5)


@pytest.mark.parametrize("address", ["not a url", "tcp://host", "http://host:8786", "tcp://:8786",
                                     "tcp://host:99999", "tcp://host:0", "tcp://host:8786/path", ""])
def test_a_bad_scheduler_address_is_a_named_error(address):
    with pytest.raises(InputError, match="--scheduler .*expected 'local' or a Dask scheduler address"):
        check_scheduler(address)


@pytest.mark.parametrize("address", [None, "local", "tcp://127.0.0.1:8786", "tls://scheduler.example:8786"])
def test_good_scheduler_addresses_pass(address):
    assert check_scheduler(address) == address


PARENT = """
import os, sys, time
from arva_es.pool import local_pool
pool = local_pool(2)
futures = [pool.submit(time.sleep, 600) for _ in range(2)]
while len(pool._processes) < 2:
    time.sleep(0.01)
print(" ".join(str(p) for p in pool._processes), flush=True)
time.sleep(600)
"""


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads /proc to see the workers")
def test_workers_die_when_their_parent_is_killed():
    proc = subprocess.Popen([sys.executable, "-c", PARENT], stdout=subprocess.PIPE, text=True)
    workers = [int(p) for p in proc.stdout.readline().split()]
    try:
        assert len(workers) == 2 and all(alive(p) for p in workers)
    finally:
        kill_parent_and_check_workers_die(proc, workers, "workers")