"""``global_edf``: earliest deadline first over ``cores`` cores sharing one ready queue."""

from __future__ import annotations

from fractions import Fraction
from typing import Any

from ._analysis import task_setup
from ._global import GlobalScheduler

__all__ = ["GlobalEdf"]


class GlobalEdf(GlobalScheduler):
    """At every decision the ``cores`` jobs with the smallest (absolute deadline, release,
    declaration order, job index) among the ready and running ones run."""

    name = "global_edf"
    summary = "global preemptive EDF on `cores` cores"
    key = "deadline"
    method = "GFB density test (Goossens, Funk & Baruah 2003)"

    @classmethod
    def analyse(cls, h: Any, cpu: str, on: list[Any], isr_int: list[Any] | str) -> dict[tuple[str, str], Any]:
        """The density bound: sporadic tasks with constrained deadlines are schedulable by global
        EDF on m cores if Σ λ_i <= m − (m − 1) max λ_i, λ_i = C_i / min(D_i, T_i) (Goossens, Funk &
        Baruah 2003 for implicit deadlines; Bertogna, Cirinei & Lipari 2005 for densities). A
        schedulable task's bound is its deadline. Only without release jitter, context switch,
        migration cost and affinities (the test accounts for none of them)."""
        from ...analysis.rta import Response

        out, rest = task_setup(h, on, isr_int)
        if len(rest) != len(on):
            why = "another task on this global EDF cpu is not analysable"
            return {("task", t.name): out.get(("task", t.name), why) for t in on}
        c = h.cpu_by[cpu]
        why = ""
        if c.context_switch or c.migration:
            why = "the GFB test does not account for context switch or migration costs"
        elif any(getattr(t, "affinity", None) for t in on):
            why = "the GFB test does not account for affinities"
        elif any(h.act[("task", t.name)].j for t in on):
            why = "the GFB test does not account for release jitter"
        elif any(t.relative_deadline is None for t in on):
            why = "the GFB test needs a deadline for every task of the cpu"
        if why:
            return {("task", t.name): why for t in on}
        dens = [Fraction(h.cost[t.name][1], min(t.relative_deadline, h.act[("task", t.name)].t)) for t in on]
        m = c.cores
        if dens and sum(dens) > m - (m - 1) * max(dens):
            return {
                ("task", t.name): f"GFB density test fails (sum {float(sum(dens)):.3f} > {float(m - (m - 1) * max(dens)):.3f})" for t in on
            }
        return {("task", t.name): Response(t.relative_deadline, t.relative_deadline) for t in on}
