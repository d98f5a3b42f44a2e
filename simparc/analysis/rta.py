"""Response-time analysis kernels on plain integers (ns). Each returns ``None`` when the busy
window does not close within ``horizon`` (the load is 1 or more at that level)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Interferer", "Item", "edf_schedulable", "fp_np_response", "fp_response"]


def _ceil(a: int, b: int) -> int:
    return -(-a // b)


@dataclass(frozen=True)
class Interferer:
    """A source of higher-priority work: ``c`` every ``t`` at most, with release jitter ``j``."""

    c: int
    t: int
    j: int = 0


@dataclass(frozen=True)
class Item:
    """The analysed task or message: cost ``c``, period ``t``, jitter ``j``."""

    c: int
    t: int
    j: int = 0


def fp_response(item: Item, hp: list[Interferer], horizon: int) -> int | None:
    """Preemptive fixed priority: worst response time from the nominal release.

    w(q) = (q+1) C + Σ ⌈(w + J_j) / T_j⌉ C_j,   R = max_q w(q) − q T + J   (Tindell's busy window).
    """
    q = 0
    worst = 0
    w = item.c
    while True:
        while True:
            nxt = (q + 1) * item.c + sum(_ceil(w + h.j, h.t) * h.c for h in hp)
            if nxt == w:
                break
            if nxt > horizon:
                return None
            w = nxt
        worst = max(worst, w - q * item.t + item.j)
        if w + item.j <= (q + 1) * item.t:
            return worst
        q += 1
        w = w + item.c


def fp_np_response(item: Item, hp: list[Interferer], preemptors: list[Interferer], blocking: int, horizon: int) -> int | None:
    """Non-preemptive fixed priority (Davis et al. 2007), with ``preemptors`` (ISRs) that still
    interrupt a running job, in 1 ns discrete time.

    s(q) = B + q C + Σ_hp (⌊(s + J_j) / T_j⌋ + 1) C_j + Σ_isr ⌈(s + J) / T⌉ C   (start)
    f(q) = s + C + ISR work arriving in [s, f)                                  (finish)
    R = max over the jobs of the level-i busy period of f(q) − q T + J.
    """
    # length of the level-i busy period
    t = blocking + item.c
    while True:
        nxt = (
            blocking
            + _ceil(t + item.j, item.t) * item.c
            + sum(_ceil(t + h.j, h.t) * h.c for h in hp)
            + sum(_ceil(t + p.j, p.t) * p.c for p in preemptors)
        )
        if nxt == t:
            break
        if nxt > horizon:
            return None
        t = nxt
    jobs = _ceil(t + item.j, item.t)
    worst = 0
    s = blocking
    for q in range(jobs):
        s = max(s, blocking + q * item.c)
        while True:
            nxt = blocking + q * item.c + sum(((s + h.j) // h.t + 1) * h.c for h in hp) + sum(_ceil(s + p.j, p.t) * p.c for p in preemptors)
            if nxt <= s:
                break
            if nxt > horizon:
                return None
            s = nxt
        f = s + item.c
        base = sum(_ceil(s + p.j, p.t) * p.c for p in preemptors)
        while True:
            nxt = s + item.c + sum(_ceil(f + p.j, p.t) * p.c for p in preemptors) - base
            if nxt == f:
                break
            if nxt > horizon:
                return None
            f = nxt
        worst = max(worst, f - q * item.t + item.j)
    return worst


def edf_schedulable(tasks: list[tuple[int, int, int, int]], isr: list[Interferer], horizon: int) -> bool:
    """Processor-demand test with QPA; ``tasks`` are (C, T, D, J), ISRs interfere as full load.

    h(t) = Σ max(0, ⌊(t + J_i − D_i) / T_i⌋ + 1) C_i + Σ_isr ⌈(t + J) / T⌉ C  ≤ t  for all t.
    """
    if not tasks:
        return True
    from fractions import Fraction

    u = sum(Fraction(c, t) for c, t, _, _ in tasks) + sum(Fraction(p.c, p.t) for p in isr)
    if u > 1:
        return False

    def h(t: int) -> int:
        dem = 0
        for c, per, d, j in tasks:
            if t + j >= d:
                dem += ((t + j - d) // per + 1) * c
        return dem + sum(_ceil(t + p.j, p.t) * p.c for p in isr)

    # synchronous busy period bounds the deadlines to check
    busy = sum(c for c, _, _, _ in tasks)
    while True:
        nxt = sum(_ceil(busy + j, per) * c for c, per, _, j in tasks) + sum(_ceil(busy + p.j, p.t) * p.c for p in isr)
        if nxt == busy:
            break
        if nxt > horizon:
            return False
        busy = nxt
    d_min = min(max(1, d - j) for _, _, d, j in tasks)

    def last_deadline_before(t: int) -> int:
        best = 0
        for _, per, d, j in tasks:
            first = d - j
            if first < t:
                best = max(best, first + ((t - 1 - first) // per) * per)
        return best

    t = last_deadline_before(busy + 1)
    while True:
        ht = h(t)
        if ht > t:
            return False
        if ht <= d_min:
            return True
        t = ht if ht < t else last_deadline_before(t)
        if t < d_min:
            return True
