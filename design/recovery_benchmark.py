"""``python3 -m arva_es.design.recovery_benchmark [--config PATH]``: the recovery check's
cases one by one (verdict, recovery time, largest tilt) and the CPU time of the batch.  A
benchmark that prints, not a test; a module of its own so that ``-m`` does not re-run
design/recovery.py, which the design package has already imported."""

from __future__ import annotations

import argparse
import math
import time

from .config import load_config
from .design import compute_design
from .recovery import simulate_recovery


def main(argv=None) -> int:
    """Print every envelope case of the recovery check and the batch's CPU time; 1 if a case
    fails."""
    parser = argparse.ArgumentParser(description=main.__doc__.splitlines()[0])
    parser.add_argument("--config", default=None, help="configuration TOML (default: paper.toml)")
    args = parser.parse_args(argv)
    d = compute_design(load_config(args.config))
    cpu = time.process_time()
    r = simulate_recovery(d)
    cpu = time.process_time() - cpu
    for i, label in enumerate(r.labels):
        print(f"{'ok  ' if r.ok[i] else 'FAIL'} {label:48s} back by {r.recovery_time_s[i]:5.2f} s, "
              f"tilt {math.degrees(r.max_tilt_rad[i]):5.1f} deg" + ("  FLIPPED" if r.flipped[i] else ""))
    print(f"{int(r.ok.sum())} of {len(r.labels)} cases recover (horizon {r.horizon_s:.1f} s, flown "
          f"{r.flown_s:.2f} s); {cpu:.2f} s of CPU for the batch")
    return 0 if r.ok.all() else 1


if __name__ == "__main__":
    raise SystemExit(main())
