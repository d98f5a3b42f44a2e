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
    method = "RR (per-job cap, safe)"

    @classmethod
    def check(
        cls, cpu: Any, where: tuple[Any, ...], tasks: Sequence[tuple[int, Any]], interrupts: Sequence[tuple[int, Any]]
    ) -> list[Violation]:
        """A quantum is required."""
        return [((*where, "scheduler"), "round_robin needs a quantum")] if cpu.quantum is None else []

    @classmethod
    def analyse(cls, h: Any, cpu: str, on: list[Any], isr_int: list[Any] | str) -> dict[tuple[str, str], Any]:
        """Round robin over jobs with a quantum (``rta.rr_response``)."""
        from ...analysis.rta import Interferer, Item, rr_response

        out, rest = task_setup(h, on, isr_int)
        c = h.cpu_by[cpu]
        quantum, cs = c.quantum or 0, c.context_switch
        for t in rest:
            key = ("task", t.name)
            if quantum <= cs:
                out[key] = f"quantum ({quantum} ns) not longer than the context switch ({cs} ns): a preempted job may never progress"
                continue
            o_keys = [("task", o.name) for o in on if o is not t]
            acts = h.acts_or_reason(o_keys, "task")
            if isinstance(acts, str):
                out[key] = acts
                continue
            a = h.act[key]
            others = [Interferer(h.cost[k[1]][1], b.t, b.j) for k, b in zip(o_keys, acts)]
            item = Item(h.cost[t.name][1], a.t, a.j)
            isr = list(isr_int)
            r = rr_response(item, others, isr, quantum, cs, h.horizon)
            out[key] = r if r is not None else overload(h.horizon, [(i.c, i.t) for i in others + isr] + [(item.c, item.t)])
        return out
