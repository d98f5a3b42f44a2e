"""Kernel speed: simulated jobs per second against the raw SimPy event rate, same process.

The model is the README's minimal file extended with a third task (period 20 ms, wcet 5 ms), run
for a long duration with every job recorded. The raw rates are a SimPy process yielding
``env.timeout(1)`` and a chain of bare callback timeouts: the ceiling any SimPy model sits under.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time

import simpy
from simpy.events import Timeout

import simparc

MODEL = """
duration: {duration} s
cpus:
  - {{name: cpu0, scheduler: fixed_priority}}
tasks:
  - {{name: t1, cpu: cpu0, period: 7 ms, wcet: 1 ms, priority: 1}}
  - {{name: t2, cpu: cpu0, period: 12 ms, wcet: 3 ms, priority: 2}}
  - {{name: t3, cpu: cpu0, period: 20 ms, wcet: 5 ms, priority: 3}}
"""


def raw_process_rate(n: int) -> float:
    env = simpy.Environment()

    def proc(env: simpy.Environment):
        for _ in range(n):
            yield env.timeout(1)

    env.process(proc(env))
    t = time.perf_counter()
    env.run()
    return n / (time.perf_counter() - t)


def raw_callback_rate(n: int) -> float:
    env = simpy.Environment()
    left = [n]

    def cb(_ev: object) -> None:
        left[0] -= 1
        if left[0]:
            Timeout(env, 1).callbacks.append(cb)

    Timeout(env, 1).callbacks.append(cb)
    t = time.perf_counter()
    env.run()
    return n / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=1000.0, help="simulated seconds (default 1000: ~276,000 jobs)")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    model = simparc.loads(MODEL.format(duration=args.duration), "bench")
    best = 0.0
    jobs = 0
    for _ in range(args.repeat):
        t = time.perf_counter()
        r = simparc.simulate(model)
        dt = time.perf_counter() - t
        jobs = len(r.jobs["task"])
        best = max(best, jobs / dt)
    proc = max(raw_process_rate(300_000) for _ in range(args.repeat))
    cb = max(raw_callback_rate(300_000) for _ in range(args.repeat))
    print(f"python {platform.python_version()} ({sys.executable})")
    print(f"simulated jobs:           {jobs:,} per run ({args.duration:g} s simulated), best of {args.repeat}")
    print(f"simparc jobs/s:           {best:,.0f}")
    print(f"raw SimPy timeouts/s:     {proc:,.0f} (process yielding env.timeout)  -> ratio jobs/timeouts {best / proc:.3f}")
    print(f"raw SimPy callbacks/s:    {cb:,.0f} (bare callback timeouts)        -> ratio {best / cb:.3f}")
    print("target: >= 150,000 jobs/s")


if __name__ == "__main__":
    main()
