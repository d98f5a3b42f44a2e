"""``fixed_priority_np``: non-preemptive fixed priorities."""

from __future__ import annotations

from typing import Any

from ..base import Scheduler
from .fixed_priority import fp_analysis

__all__ = ["FixedPriorityNP"]


class FixedPriorityNP(Scheduler):
    """The order of ``fixed_priority``, but a started job runs to completion (ISRs still
    interrupt it)."""

    name = "fixed_priority_np"
    summary = "non-preemptive fixed priorities"
    key = "priority"
    preemptive = False
    priorities = True
    method = "FP-NP (Davis 2007)"

    @classmethod
    def analyse(cls, h: Any, cpu: str, on: list[Any], isr_int: list[Any] | str) -> dict[tuple[str, str], Any]:
        """Non-preemptive analysis (Davis, Burns, Bril & Lukkien 2007): see ``fp_analysis``."""
        return fp_analysis(h, cpu, on, isr_int, preemptive=False)
