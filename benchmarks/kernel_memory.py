"""Kernel memory: peak resident set of a run recording 10,000,000 jobs (``--quick``: 1,000,000)
and computing its summary, against the baseline of the same interpreter with the same imports.
Each measurement runs in its own process. The model is the three-task fixed-priority set of
``kernel_speed.py`` (7/1, 12/3, 20/5 ms on one CPU). Nothing here asserts a figure."""

from __future__ import annotations

import argparse
import subprocess
import sys

CHILD = """
import resource, sys, simparc
jobs, record = int(sys.argv[1]), sys.argv[2]
if jobs:
    # 1/7 + 1/12 + 1/20 jobs per ms
    duration_ms = int(jobs / (1 / 7 + 1 / 12 + 1 / 20)) + 1
    m = simparc.loads(f'''
duration: {duration_ms} ms
cpus: [{{name: cpu0, scheduler: fixed_priority}}]
tasks:
  - {{name: t1, cpu: cpu0, period: 7 ms, wcet: 1 ms, priority: 1}}
  - {{name: t2, cpu: cpu0, period: 12 ms, wcet: 3 ms, priority: 2}}
  - {{name: t3, cpu: cpu0, period: 20 ms, wcet: 5 ms, priority: 3}}
''', 'bench')
    r = simparc.simulate(m, record=record)
    r.summary
    n = sum(t['jobs'] for t in r.summary['tasks'].values())
else:
    import numpy, simpy, simparc.kernel.sim, simparc.result  # the same imports, no run
    n = 0
print(n, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss // 1024)
"""


def measure(jobs: int, record: str) -> tuple[int, int]:
    """(jobs simulated, peak RSS in MB) of a child process."""
    out = subprocess.run([sys.executable, "-c", CHILD, str(jobs), record], capture_output=True, text=True, check=True).stdout.split()
    return int(out[0]), int(out[1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--jobs", type=int, default=10_000_000, help="jobs to simulate (default 10,000,000)")
    ap.add_argument("--quick", action="store_true", help="1,000,000 jobs (for CI)")
    ap.add_argument("--record", choices=("all", "jobs", "none"), default="all", help="what the run keeps (default all)")
    args = ap.parse_args()
    jobs = 1_000_000 if args.quick else args.jobs
    _, base = measure(0, args.record)
    n, peak = measure(jobs, args.record)
    print(f"python {sys.version.split()[0]} ({sys.executable})")
    print(f"baseline (imports only): {base} MB peak RSS")
    print(
        f"run recording {n:,} jobs (record {args.record}), summary included: {peak} MB peak RSS "
        f"({peak - base} MB above baseline, {(peak - base) * 2**20 / max(n, 1):.0f} bytes per job)"
    )
    print("target: < 1 GB for 10M jobs (record all)")


if __name__ == "__main__":
    main()
