"""Kernel speed: simulated jobs per second, against a plain heapq scheduler and the raw SimPy
event rate, all measured in the same process.

The model is the README's minimal file extended with a third task (period 20 ms, wcet 5 ms), run
for a long duration with every job recorded; simparc's time includes building the ``Result``.
The reference is the simplest honest preemptive fixed-priority scheduler in pure Python: one
event heap of releases and completions, a ready heap, each job's release, start and finish
appended to lists. The raw rates are a SimPy process yielding ``env.timeout(1)`` and a chain of
bare callback timeouts: the ceiling any SimPy model sits under. Nothing here asserts a timing.
"""

from __future__ import annotations

import argparse
import sys
import time
from heapq import heappop, heappush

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

#: (period, wcet, priority) of the model's tasks, in ns
TASKS = [(7_000_000, 1_000_000, 1), (12_000_000, 3_000_000, 2), (20_000_000, 5_000_000, 3)]

DONE, RELEASE = 0, 1


def reference(tasks: list[tuple[int, int, int]], duration: int) -> tuple[list[int], list[int], list[int], list[int], list[int], int]:
    """Preemptive fixed priorities (lower number first; ties by release, task, job) on one CPU
    for [0, duration]: releases before ``duration``, completions up to ``duration`` included.
    Returns the finished jobs' task, job index, release, start and finish lists, and the number
    of jobs released."""
    events: list[tuple[int, int, int]] = [(0, RELEASE, i) for i in range(len(tasks))]
    ready: list[tuple[int, int, int, int, int, int]] = []  # (priority, release, task, job, remaining, start)
    count = [0] * len(tasks)
    task_l: list[int] = []
    job_l: list[int] = []
    rel_l: list[int] = []
    start_l: list[int] = []
    fin_l: list[int] = []
    running = None  # the ready entry of the running job
    remaining = since = 0
    token = 0  # the completion event of the running job carries it; older ones are stale
    released = 0
    while events:
        t, kind, x = heappop(events)
        if t > duration:
            break
        if kind == DONE:
            if x == token and running is not None:
                _, rel, i, k, _, st = running
                task_l.append(i)
                job_l.append(k)
                rel_l.append(rel)
                start_l.append(st)
                fin_l.append(t)
                running = None
        else:
            period, wcet, prio = tasks[x]
            heappush(ready, (prio, t, x, count[x], wcet, -1))
            count[x] += 1
            released += 1
            if t + period < duration:
                heappush(events, (t + period, RELEASE, x))
        if events and events[0][0] == t:
            continue  # decide once every event of this instant is in
        if ready and (running is None or ready[0] < running):
            if running is not None:  # preempted: back to the ready heap with its work left
                p, rel, i, k, _, st = running
                heappush(ready, (p, rel, i, k, remaining - (t - since), st))
            p, rel, i, k, remaining, st = running = heappop(ready)
            if st < 0:
                running = (p, rel, i, k, remaining, t)
            since = t
            token += 1
            heappush(events, (t + remaining, DONE, token))
    return task_l, job_l, rel_l, start_l, fin_l, released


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


def same_response_times(r: simparc.Result, ref: tuple[list[int], ...]) -> bool:
    """Whether every finished job has the same response time in both, and no other finishes."""
    ours = {}
    for name_index, name in enumerate(r.task_names):
        j = r.task_jobs(name)
        done = j["finish"] >= 0
        ours.update({(name_index, int(k)): int(v) for k, v in zip(j["job"][done], (j["finish"] - j["release"])[done])})
    task_l, job_l, rel_l, _, fin_l = ref[:5]
    theirs = {(i, k): f - rel for i, k, rel, f in zip(task_l, job_l, rel_l, fin_l)}
    return ours == theirs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=1000.0, help="simulated seconds (default 1000: ~276,000 jobs)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="a short run for CI (100 s simulated, ~27,600 jobs)")
    args = ap.parse_args()
    duration = 100.0 if args.quick else args.duration
    model = simparc.loads(MODEL.format(duration=duration), "bench")
    best = best_ref = 0.0
    jobs = 0
    r = None
    ref: tuple = ()
    for _ in range(args.repeat):  # interleaved, so that both see the same machine load
        t = time.perf_counter()
        r = simparc.simulate(model)
        dt = time.perf_counter() - t
        jobs = len(r.jobs["task"])
        best = max(best, jobs / dt)
        t = time.perf_counter()
        ref = reference(TASKS, model.duration)
        dt = time.perf_counter() - t
        best_ref = max(best_ref, ref[5] / dt)
    n_raw = 30_000 if args.quick else 300_000
    proc = max(raw_process_rate(n_raw) for _ in range(args.repeat))
    cb = max(raw_callback_rate(n_raw) for _ in range(args.repeat))
    print(f"python {sys.version.split()[0]} ({sys.version}) at {sys.executable}")
    print(f"simulated jobs:           {jobs:,} per run ({duration:g} s simulated), best of {args.repeat}")
    print(f"simparc jobs/s:           {best:,.0f} (simulate(), Result included)")
    print(f"reference jobs/s:         {best_ref:,.0f} (plain heapq preemptive fixed priorities, pure Python)")
    print(f"ratio simparc/reference:  {best / best_ref:.2f}")
    print(f"same response times:      {'yes' if r is not None and same_response_times(r, ref) else 'no'}")
    print(f"raw SimPy timeouts/s:     {proc:,.0f} (process yielding env.timeout)  -> ratio jobs/timeouts {best / proc:.3f}")
    print(f"raw SimPy callbacks/s:    {cb:,.0f} (bare callback timeouts)        -> ratio {best / cb:.3f}")
    print("target: >= 400,000 jobs/s")


if __name__ == "__main__":
    main()
