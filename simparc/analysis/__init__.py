"""Analytic worst-case response times, to set beside the simulated ones.

- fixed-priority preemptive: response-time analysis with release jitter and arbitrary deadlines
  (Joseph & Pandya 1986; Audsley, Burns, Richardson, Tindell & Wellings 1993; Tindell's busy
  window for D > T), ISR interference and context-switch costs;
- fixed-priority non-preemptive and CAN / priority-arbitrated buses: the revised analysis of
  Davis, Burns, Bril & Lukkien (2007), in discrete time (1 ns);
- EDF: the processor-demand criterion (Baruah, Rosier & Howell 1990) checked with QPA
  (Zhang & Burns 2009); a schedulable task's bound is its deadline;
- triggered tasks and messages inherit period and jitter from their source, iterated to a fixed
  point across CPUs and buses (holistic analysis, Tindell & Clark 1994).
"""

from .holistic import Bound, Report, analyze, compare

__all__ = ["Bound", "Report", "analyze", "compare"]
