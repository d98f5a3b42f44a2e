"""``round_robin``: a FIFO of ready jobs with a quantum."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..base import Option, Scheduler, Violation
from ._analysis import overload, task_setup

__all__ = ["RoundRobin"]


class RoundRobin(Scheduler):
    """FIFO of ready jobs (simultaneous releases in declaration order); the running job moves to
    the tail when its quantum of execution is used and another job waits."""

    name = "round_robin"
    summary = "FIFO of ready jobs with a time slice (quantum)"
    runtime = "fifo"
    key = None
    preemptive = True
    cpu_options = (Option("quantum", "positive_duration", None, "time slice of round_robin"),)
    method = "RR (per-job cap, carry-in, safe)"

    @classmethod
    def check(
        cls, cpu: Any, where: tuple[Any, ...], tasks: Sequence[tuple[int, Any]], interrupts: Sequence[tuple[int, Any]]
    ) -> list[Violation]:
        """A quantum is required."""
        return [((*where, "scheduler"), "round_robin needs a quantum")] if cpu.quantum is None else []

    @classmethod
    def analyse(cls, h: Any, cpu: str, on: list[Any], isr_int: list[Any] | str) -> dict[tuple[str, str], Any]:
        """Round robin over jobs with a quantum: every task of the cpu at once
        (``rta.rr_responses``), each one interfering with all the others."""
        from ...analysis.rta import Item, rr_responses

        out, rest = task_setup(h, on, isr_int)
        c = h.cpu_by[cpu]
        quantum, cs = c.quantum or 0, c.context_switch
        if not rest:
            return out
        if quantum <= cs:
            why = f"quantum ({quantum} ns) not longer than the context switch ({cs} ns): a preempted job may never progress"
            return {**out, **{("task", t.name): why for t in rest}}
        if len(rest) != len(on):
            bad = next(t.name for t in on if t not in rest)
            return {**out, **{("task", t.name): f"task {bad!r} is not analysable: {out[('task', bad)]}" for t in rest}}
        items = [Item(h.cost[t.name][1], a.t, a.j) for t in rest for a in [h.act[("task", t.name)]]]
        isr = list(isr_int)
        for t, item, r in zip(rest, items, rr_responses(items, isr, quantum, cs, h.horizon)):
            others = [i for i in items if i is not item]
            out[("task", t.name)] = r if r is not None else overload(h.horizon, [(i.c, i.t) for i in others + isr] + [(item.c, item.t)])
        return out
