"""``fixed_priority``: preemptive fixed priorities (explicit, or deadline monotonic)."""

from __future__ import annotations

from typing import Any

from ..base import Scheduler
from ._analysis import overload, task_setup

__all__ = ["FixedPriority", "fp_analysis"]


def fp_analysis(h: Any, cpu: str, on: list[Any], isr_int: list[Any] | str, preemptive: bool) -> dict[tuple[str, str], Any]:
    """Fixed priority, preemptive (Tindell's busy window, ``rta.fp_response``; Joseph & Pandya
    1986, Audsley et al. 1993) or not (Davis, Burns, Bril & Lukkien 2007, ``rta.fp_np_response``,
    with ISRs still preempting). A context switch costs ``cs`` per dispatch: C + cs for the job,
    C_j + 2 cs per preemption by a higher-priority job (C_j + cs without preemption)."""
    from ...analysis.rta import Interferer, Item, fp_np_response, fp_response

    out, rest = task_setup(h, on, isr_int)
    cs = h.cpu_by[cpu].context_switch
    for t in rest:
        key = ("task", t.name)
        a = h.act[key]
        hp_keys = [("task", o.name) for o in on if o is not t and h.ranks[o.name] <= h.ranks[t.name]]
        acts = h.acts_or_reason(hp_keys, "higher-priority task")
        if isinstance(acts, str):
            out[key] = acts
            continue
        extra = 2 * cs if preemptive else cs
        hp = [Interferer(h.cost[k[1]][1] + extra, b.t, b.j) for k, b in zip(hp_keys, acts)]
        item = Item(h.cost[t.name][1] + cs, a.t, a.j)
        isr = list(isr_int)
        if preemptive:
            r = fp_response(item, hp + isr, h.horizon)
        else:
            lp = [h.cost[o.name][1] for o in on if o is not t and h.ranks[o.name] > h.ranks[t.name]]
            r = fp_np_response(item, hp, isr, max(lp) + cs - 1 if lp else 0, h.horizon)
        out[key] = r if r is not None else overload(h.horizon, [(i.c, i.t) for i in hp + isr] + [(item.c, item.t)])
    return out


class FixedPriority(Scheduler):
    """The ready job with the smallest (priority, release, declaration order, job index) runs; a
    job is preempted only by a strictly smaller key."""

    name = "fixed_priority"
    summary = "preemptive fixed priorities (priority, or deadline monotonic)"
    key = "priority"
    preemptive = True
    priorities = True
    method = "FP RTA (Tindell 1994)"

    @classmethod
    def analyse(cls, h: Any, cpu: str, on: list[Any], isr_int: list[Any] | str) -> dict[tuple[str, str], Any]:
        """Preemptive response-time analysis: see ``fp_analysis``."""
        return fp_analysis(h, cpu, on, isr_int, preemptive=True)
