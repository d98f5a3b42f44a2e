"""Kernel memory: peak resident set of a run recording 1,000,000 jobs, against the baseline of
the same interpreter with the same imports. Each measurement runs in its own process."""

from __future__ import annotations

import argparse
import subprocess
import sys

CHILD = """
import resource, sys, simparc
jobs = int(sys.argv[1])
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
    r = simparc.simulate(m)
    r.summary
    n = len(r.jobs['task'])
else:
    import numpy, simpy, simparc.kernel.sim, simparc.result  # the same imports, no run
    n = 0
print(n, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss // 1024)
"""


def measure(jobs: int) -> tuple[int, int]:
    out = subprocess.run([sys.executable, "-c", CHILD, str(jobs)], capture_output=True, text=True, check=True).stdout.split()
    return int(out[0]), int(out[1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--jobs", type=int, default=1_000_000)
    args = ap.parse_args()
    _, base = measure(0)
    n, peak = measure(args.jobs)
    print(f"baseline (imports only): {base} MB peak RSS")
    print(
        f"run recording {n:,} jobs: {peak} MB peak RSS ({peak - base} MB above baseline, {1e6 * (peak - base) / max(n, 1):.0f} bytes per job)"
    )
    print("target: < 300 MB")


if __name__ == "__main__":
    main()
