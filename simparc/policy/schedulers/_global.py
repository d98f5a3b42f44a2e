"""What the global schedulers share: ``cores``, ``migration`` and task ``affinity``, their
checks, and no analysis."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..base import Option, Scheduler, Violation

__all__ = ["GlobalScheduler"]


class GlobalScheduler(Scheduler):
    """``cores`` cores share one ready queue ordered by the key (``kernel.multicore``)."""

    runtime = "global"
    cpu_options = (
        Option("cores", "count", 1, "global schedulers: the number of cores sharing the ready queue"),
        Option("migration", "duration", 0, "global schedulers: charged when a job resumes on another core than it last ran on"),
    )
    task_options = (Option("affinity", "cores", None, "global schedulers: the cores this task may run on (default: all)"),)

    @classmethod
    def check(
        cls, cpu: Any, where: tuple[Any, ...], tasks: Sequence[tuple[int, Any]], interrupts: Sequence[tuple[int, Any]]
    ) -> list[Violation]:
        """Affinities name existing cores, at most once each; no interrupt is mapped here (ISRs
        on a multi-core cpu are not modelled yet)."""
        out = super().check(cpu, where, tasks, interrupts)
        for i, t in tasks:
            aff = getattr(t, "affinity", None)
            if aff is None:
                continue
            if not aff:
                out.append((("tasks", i, "affinity"), "an empty affinity: the task could never run"))
            elif len(set(aff)) != len(aff):
                out.append((("tasks", i, "affinity"), "a core is listed twice"))
            bad = [c for c in aff if not 0 <= c < cpu.cores]
            if bad:
                out.append((("tasks", i, "affinity"), f"core {bad[0]} does not exist: cpu {cpu.name!r} has cores 0 to {cpu.cores - 1}"))
        for i, _q in interrupts:
            out.append(
                (
                    ("interrupts", i, "cpu"),
                    f"cpu {cpu.name!r} is scheduled globally ({cls.name}): interrupts on a global cpu are not supported",
                )
            )
        return out

    @classmethod
    def analyse(cls, h: Any, cpu: str, on: list[Any], isr_int: list[Any] | str) -> dict[tuple[str, str], Any]:
        """Not analysable: no analysis for global scheduling."""
        return {("task", t.name): f"no analysis for global scheduling ({cls.name})" for t in on}
