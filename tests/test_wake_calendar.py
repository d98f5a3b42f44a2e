"""The CPUs' wake-ups in one calendar (``clock.WakeCalendar``): many CPUs waking at the same
instants behave as independent copies of one CPU, and CPUs coupled by a bus keep the
same-instant rules."""

from __future__ import annotations

import numpy as np

import simparc
from simparc.kernel.sim import Simulator


def cpu_block(c: int, prefix: str) -> list[str]:
    """One CPU's tasks: periodic ones (one preempted by a shorter period), a follower released
    at a completion, an ISR-free general path (the follower makes the CPU non-plain)."""
    return [
        f"  - {{name: {prefix}a, cpu: c{c}, period: 2 ms, wcet: 300 us, priority: 1}}",
        f"  - {{name: {prefix}b, cpu: c{c}, period: 3 ms, wcet: 700 us, priority: 2}}",
        f"  - {{name: {prefix}c, cpu: c{c}, period: 5 ms, wcet: 1100 us, priority: 3}}",
        f"  - {{name: {prefix}d, cpu: c{c}, trigger: {prefix}b, wcet: 200 us, deadline: 3 ms, priority: 0}}",
        f"  - {{name: {prefix}e, cpu: c{c}, period: 4 ms, offset: 1 ms, wcet: 400 us, priority: 4}}",
    ]


def model(cpus: int) -> str:
    out = ["duration: 60 ms", "cpus:"]
    out += [f"  - {{name: c{i}, scheduler: fixed_priority, context_switch: 10 us}}" for i in range(cpus)]
    out.append("tasks:")
    for i in range(cpus):
        out += cpu_block(i, f"k{i}")
    return "\n".join(out) + "\n"


def rows_by_task(result, names: list[str]) -> dict[str, list[tuple[int, int, int, int]]]:
    j = result.jobs
    out: dict[str, list[tuple[int, int, int, int]]] = {}
    for t, k, rel, st, fin in zip(j["task"], j["job"], j["release"], j["start"], j["finish"]):
        out.setdefault(names[int(t)], []).append((int(k), int(rel), int(st), int(fin)))
    return {n: sorted(v) for n, v in out.items()}


def test_many_cpus_waking_together_run_as_copies_of_one():
    one = simparc.loads(model(1))
    many = simparc.loads(model(40))
    r1 = Simulator(one).run()
    rn = Simulator(many).run()
    ref = rows_by_task(r1, [t.name for t in one.tasks])
    got = rows_by_task(rn, [t.name for t in many.tasks])
    assert ref and all(len(v) > 5 for v in ref.values())
    for i in range(40):
        for name in "abcde":
            assert got[f"k{i}{name}"] == ref[f"k0{name}"]


def test_cpus_coupled_by_a_bus_deliver_in_priority_order():
    # 30 CPUs release at the same instants and each sends one frame at its sender's completion;
    # the frames of one instant are arbitrated together: by message priority, not by sender
    lines = ["duration: 20 ms", "cpus:"]
    lines += [f"  - {{name: c{i}, scheduler: fixed_priority}}" for i in range(31)]
    lines += ["buses:", "  - {name: net, kind: can, bandwidth: 1 Mbit/s}", "tasks:"]
    lines += [f"  - {{name: s{i}, cpu: c{i}, period: 10 ms, wcet: 100 us}}" for i in range(30)]
    lines += [f"  - {{name: r{i}, cpu: c30, trigger: m{i}, wcet: 10 us, deadline: 10 ms}}" for i in range(30)]
    lines.append("messages:")
    lines += [f"  - {{name: m{i}, from: s{i}, to: r{i}, bus: net, size: 1 B, priority: {30 - i}}}" for i in range(30)]
    m = simparc.loads("\n".join(lines) + "\n")
    r = Simulator(m).run()
    msg = r.messages
    first = [(int(d), int(x)) for x, s, d in zip(msg["message"], msg["seq"], msg["delivered"]) if s == 0]
    first.sort()
    # every message was sent at 100 us; the bus serves them one frame at a time, highest
    # priority (lowest number: m29) first
    assert [x for _, x in first] == list(range(29, -1, -1))
    assert len({d for d, _ in first}) == 30
    sent = msg["sent"][msg["seq"] == 0]
    assert np.all(sent == 100_000)
