"""``edf``: preemptive earliest deadline first."""

from __future__ import annotations

from typing import Any

from ..base import Scheduler
from ._analysis import task_setup

__all__ = ["Edf"]


class Edf(Scheduler):
    """The key is (absolute deadline, release, declaration order, job index); preemptive."""

    name = "edf"
    summary = "preemptive earliest deadline first"
    key = "deadline"
    preemptive = True
    method = "EDF demand (QPA)"

    @classmethod
    def analyse(cls, h: Any, cpu: str, on: list[Any], isr_int: list[Any] | str) -> dict[tuple[str, str], Any]:
        """Processor demand with jitter (Baruah, Rosier & Howell 1990; deadlines from the actual
        release) checked by QPA (Zhang & Burns 2009); a schedulable task's bound is its deadline
        (from the actual release), its nominal bound deadline + J."""
        from ...analysis.rta import Response, edf_schedulable

        out, rest = task_setup(h, on, isr_int)
        if len(rest) != len(on):
            why = "another task on this EDF cpu is not analysable"
            return {("task", t.name): out.get(("task", t.name), why) for t in on}
        cs = h.cpu_by[cpu].context_switch
        rows = []
        for t in on:
            a = h.act[("task", t.name)]
            rows.append((h.cost[t.name][1] + 2 * cs, a.t, t.relative_deadline, a.j))
        missing = [t.name for t in on if t.relative_deadline is None]
        if missing:
            why = f"EDF needs a deadline for every task of the cpu; without one: {', '.join(missing)}"
            return {("task", t.name): why for t in on}
        if not edf_schedulable(rows, list(isr_int), h.horizon):
            why = (
                "the CPU's tasks fail the EDF demand test: in the worst case (releases as dense as the jitters allow, "
                "from one instant) some job misses its deadline; the test does not say which"
            )
            return {("task", t.name): why for t in on}
        return {("task", t.name): Response(t.relative_deadline, t.relative_deadline + r[3]) for t, r in zip(on, rows)}
