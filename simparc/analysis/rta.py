"""Response-time analysis kernels on plain integers (ns), one function per scheduler or server.

Every kernel analyses one *item* (a task, an ISR, a message) activated periodically with release
jitter (the PJ event model: the k-th activation happens in ``[k T − J, k T]`` after the first
one's nominal instant, so that ``n`` activations span at least ``δ⁻(n) = max(0, (n − 1) T − J)``)
and returns a :class:`Response`, or ``None`` when its busy window does not close within
``horizon`` (the load is 1 or more at that level).

Two reference instants are returned (see the README, "Analysis"):

- ``actual``: from the item's actual (jittered) release, or for a message from its queuing; the
  instant the simulator measures from and counts deadlines from. For the busy window of ``q + 1``
  activations, R = max_q (w_q − δ⁻(q + 1)) = max_q (w_q − max(0, q T − J)) (Lehoczky 1990; the
  compositional form of Richter 2005, eq. 2.3-2.5, as in pyCPA's ``Scheduler.compute_wcrt``).
- ``nominal``: from the nominal (un-jittered) release, Tindell's R = max_q (w_q − q T + J)
  (Tindell, Burns & Wellings 1994). It is at most ``actual + J`` and is what holistic analysis
  propagates: outputs happen within ``[BCET, nominal]`` of the nominal release.

Discrete time: a lower-priority job or frame blocks for at most its cost minus 1 ns, and a
higher-priority activation at exactly the start instant wins.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

__all__ = [
    "Interferer",
    "Item",
    "Response",
    "edf_schedulable",
    "fifo_response",
    "fp_np_response",
    "fp_response",
    "rr_responses",
    "tdma_response",
    "tdma_supply_delay",
]


def _ceil(a: int, b: int) -> int:
    return -(-a // b)


@dataclass(frozen=True)
class Interferer:
    """A source of competing work: ``c`` every ``t`` at most, with release jitter ``j``."""

    c: int
    t: int
    j: int = 0

    def eta(self, w: int) -> int:
        """Activations in a half-open window of length ``w`` (η⁺(w) = ⌈(w + J) / T⌉)."""
        return _ceil(w + self.j, self.t) if w > 0 else 0

    def eta_closed(self, w: int) -> int:
        """Activations in a closed window of length ``w`` (⌊(w + J) / T⌋ + 1)."""
        return (w + self.j) // self.t + 1


@dataclass(frozen=True)
class Item:
    """The analysed task or message: cost ``c``, period ``t``, jitter ``j``."""

    c: int
    t: int
    j: int = 0

    def earliest(self, q: int) -> int:
        """The earliest release of activation ``q`` (0-based) after the first: δ⁻(q + 1)."""
        return max(0, q * self.t - self.j)


def _over(item: Item, others: list[Interferer], capacity: Fraction = Fraction(1)) -> bool:
    """More work per unit of time than the server gives (the busy window never closes)."""
    return Fraction(item.c, item.t) + sum((Fraction(o.c, o.t) for o in others), Fraction(0)) > capacity


@dataclass(frozen=True)
class Response:
    """Worst-case response from the actual release (``actual``) and from the nominal release
    (``nominal``), and the number of activations in the longest busy window (``jobs``)."""

    actual: int
    nominal: int
    jobs: int = 1


def fp_response(item: Item, hp: list[Interferer], horizon: int) -> Response | None:
    """Preemptive fixed priority, arbitrary deadlines, release jitter.

    w_q = (q + 1) C + Σ_hp ⌈(w_q + J_j) / T_j⌉ C_j        (Joseph & Pandya 1986; Tindell 1994)
    R   = max_q (w_q − max(0, q T − J))   from the actual release,
    R'  = max_q (w_q − q T + J)           from the nominal release,
    over q = 0, 1, ... while w_q > δ⁻(q + 2) (the busy window holds the next activation).
    """
    if _over(item, hp):
        return None
    q = 0
    worst_a = worst_n = 0
    w = item.c
    while True:
        while True:
            nxt = (q + 1) * item.c + sum(h.eta(w) * h.c for h in hp)
            if nxt == w:
                break
            if nxt > horizon:
                return None
            w = nxt
        worst_a = max(worst_a, w - item.earliest(q))
        worst_n = max(worst_n, w - q * item.t + item.j)
        if w <= item.earliest(q + 1):
            return Response(worst_a, worst_n, q + 1)
        q += 1
        w = w + item.c


def fp_np_response(
    item: Item, hp: list[Interferer], preemptors: list[Interferer], blocking: int, horizon: int, last: int | None = None
) -> Response | None:
    """Non-preemptive fixed priority and CAN (Davis, Burns, Bril & Lukkien 2007, eq. 10-16), with
    ``preemptors`` (ISRs) that still interrupt a running job and, for a message of several frames,
    preemption points between frames (fixed priority with deferred preemption, Bril, Lukkien &
    Verhaegh 2009): only the ``last`` part (default: all of ``item.c``) runs without preemption.

    t   = B + Σ_{i, hp, isr} ⌈(t + J) / T⌉ C                              (level-i busy period)
    s_q = B + q C + (C − F) + Σ_hp (⌊(s_q + J_j) / T_j⌋ + 1) C_j + Σ_isr ⌈(s_q + J) / T⌉ C
    f_q = s_q + F + ISR work arriving in [s_q, f_q)
    R   = max_q (f_q − max(0, q T − J)),   R' = max_q (f_q − q T + J)   for q < ⌈(t + J) / T⌉.
    """
    if _over(item, hp + preemptors):
        return None
    f_last = item.c if last is None else last
    t = blocking + item.c
    while True:
        nxt = blocking + _ceil(t + item.j, item.t) * item.c
        nxt += sum(h.eta(t) * h.c for h in hp) + sum(p.eta(t) * p.c for p in preemptors)
        if nxt == t:
            break
        if nxt > horizon:
            return None
        t = nxt
    jobs = _ceil(t + item.j, item.t)
    worst_a = worst_n = 0
    s = 0
    for q in range(jobs):
        base = blocking + q * item.c + item.c - f_last
        s = max(s, base)
        while True:
            nxt = base + sum(h.eta_closed(s) * h.c for h in hp) + sum(p.eta(s) * p.c for p in preemptors)
            if nxt <= s:
                break
            if nxt > horizon:
                return None
            s = nxt
        f = s + f_last
        before = sum(p.eta(s) * p.c for p in preemptors)
        while True:
            nxt = s + f_last + sum(p.eta(f) * p.c for p in preemptors) - before
            if nxt == f:
                break
            if nxt > horizon:
                return None
            f = nxt
        worst_a = max(worst_a, f - item.earliest(q))
        worst_n = max(worst_n, f - q * item.t + item.j)
    return Response(worst_a, worst_n, jobs)


def _fifo_like(item: Item, others: list[Interferer], finish, horizon: int, capacity: Fraction = Fraction(1)) -> Response | None:
    """FIFO service of jittered streams: the analysed activation ``k`` queued at ``a`` waits for
    everything queued in ``[0, a]`` (ties broken against it), its own ``k`` predecessors and
    itself; ``finish(W)`` is the latest time by which a backlog of work ``W`` present from the
    start of the busy period is served. R = max_{k, a} finish(W_k(a)) − a over
    a ∈ [max(0, k T − J), k T], where the maximum is at the lower end or at a jump of another
    stream (a = m T_j − J_j)."""
    own = Interferer(item.c, item.t, item.j)
    every = [own, *others]
    if _over(item, others, capacity):
        return None
    # busy period: work arriving in [0, L) is served by L
    length = finish(sum(s.c for s in every))
    while True:
        if length is None or length > horizon:
            return None
        nxt = finish(sum(s.eta(length) * s.c for s in every))
        if nxt is None:
            return None
        if nxt <= length:
            break
        length = nxt
    worst = 0
    k = 0
    while item.earliest(k) < length:
        lo, hi = item.earliest(k), k * item.t
        cands = {lo}
        for o in others:
            m = max(0, _ceil(lo + o.j, o.t))
            while m * o.t - o.j <= min(hi, length):
                cands.add(m * o.t - o.j)
                m += 1
        for a in cands:
            w = (k + 1) * item.c + sum(o.eta_closed(a) * o.c for o in others)
            f = finish(w)
            if f is None or f > horizon:
                return None
            worst = max(worst, f - a)
        k += 1
    return Response(worst, worst + item.j, k)


def fifo_response(item: Item, others: list[Interferer], horizon: int) -> Response | None:
    """A non-preemptive FIFO server (a FIFO-arbitrated shared bus, an Ethernet switch port):
    finish(W) = W, R = max_{k, a} (k + 1) C + Σ_j (⌊(a + J_j) / T_j⌋ + 1) C_j − a (the FIFO
    analysis of pyCPA's ``FIFOScheduler``; Le Boudec & Thiran 2001, ch. 1.8 for the fluid form).
    The nominal-release figure is ``actual + J``."""
    return _fifo_like(item, others, lambda w: w, horizon)


def tdma_supply_delay(work: int, slots: list[tuple[int, int]], cycle: int, longest_frame: int) -> int | None:
    """The longest time a FIFO TDMA port, backlogged from any phase of the slot table, needs to
    send ``work`` ns of frames.

    A frame starts only if it fits in what is left of its owner's slot, so a slot [s, e) surely
    carries frames while backlogged during [s, s + u) with u = e − s − F + 1 (F the longest frame
    of the port), back to back; the worst phase starts just after such a usable part ends. This
    is the periodic-resource supply bound of Shin & Lee (2003), with the usable part of each slot
    as the resource. ``None`` if no slot can hold the longest frame."""
    usable = [(s, s + (e - s) - longest_frame + 1) for s, e in slots if e - s >= longest_frame]
    per_cycle = sum(u - s for s, u in usable)
    if per_cycle <= 0:
        return None
    if work <= 0:
        return 0
    worst = 0
    n = len(usable)
    for i in range(n):
        phase = usable[i][1]  # the end of usable part i: the rest of that slot is lost
        full = (work - 1) // per_cycle
        rem = work - full * per_cycle
        at = 0
        for step in range(1, n + 1):
            s, u = usable[(i + step) % n]
            base = s + (cycle if (i + step) >= n else 0)
            if rem <= u - s:
                at = base + rem
                break
            rem -= u - s
        worst = max(worst, full * cycle + at - phase)
    return worst


def tdma_response(
    item: Item, others: list[Interferer], slots: list[tuple[int, int]], cycle: int, longest_frame: int, horizon: int
) -> Response | None:
    """A FIFO port on a TDMA bus (a cyclic slot table; the port transmits only in its owner's
    slots and a frame only if it fits): the FIFO analysis with finish(W) =
    ``tdma_supply_delay(W)``. Safe; tight when the longest frame is the one that just fails to
    fit. The nominal-release figure is ``actual + J``."""
    usable = sum(e - s - longest_frame + 1 for s, e in slots if e - s >= longest_frame)
    return _fifo_like(item, others, lambda w: tdma_supply_delay(w, slots, cycle, longest_frame), horizon, Fraction(usable, cycle))


def rr_responses(items: list[Item], isr: list[Interferer], quantum: int, cs: int, horizon: int) -> list[Response | None]:
    """Round robin over jobs (a FIFO ready queue; the running job goes to the tail when its
    quantum — context switch included — is used and another job waits) with ISRs: the bounds of
    every task of one CPU at once.

    A job of cost C needs at most n = ⌈C / (Q − cs)⌉ dispatches, each charged cs: C' = C + n cs.
    The per-dispatch cap is the one of round-robin analysis (Racu, Li, Henia, Hamann & Ernst 2007,
    as pyCPA's ``RoundRobinScheduler.b_plus``: another task runs at most ⌈q C_i / s_i⌉ s_j while
    task i's q jobs are served), applied per job since the ready queue holds jobs: from the
    release r of job i to its finish f = r + w, every other job waits at the tail behind it
    between two of its dispatches, so it runs at most n_i Q in [r, f). Which jobs run in [r, f)
    is bounded from the response bounds R_j themselves (the carry-in of holistic analysis): a job
    of j still pending at r was released after r − R_j, one released at f or later cannot run
    before f, so with integer instants at most η_j = ⌊(R_j + w − 2 + J_j) / T_j⌋ + 1 jobs of j
    run in [r, f), and at most η_j(L) (L the CPU's busy period, which holds them all):

        w = C'_i + (k_i⁻ + k_i⁺) C'_i + Σ_j min(η_j, η_j(L)) min(C'_j, n_i Q) + Σ_isr ⌈(w + D + J) / T⌉ C

    with k_i⁻ (k_i⁺) the own jobs that can be released in (r − R_i, r] (in (r, f)) beside job i:
    #{k ≥ 1: max(0, k T − J) < R_i} (< w), and D the busy period of the ISRs alone (an ISR
    pending at r arrived within D before). R_i = min(w, L). The R are the least fixed point of
    these equations, iterated upwards from R = C': by induction over release instants (the jobs
    released before r meet their bounds, so only those released after r − R_j are pending),
    every job meets it. Safe, not exact. The nominal-release figure is ``actual + J``.
    """
    slice_work = quantum - cs

    def cost(c: int) -> tuple[int, int]:
        n = _ceil(c, slice_work)
        return c + n * cs, n

    costs = [cost(i.c) for i in items]
    streams = [Interferer(c, i.t, i.j) for (c, _), i in zip(costs, items)]
    if not items:
        return []
    if _over(Item(streams[0].c, streams[0].t), streams[1:] + isr):
        return [None] * len(items)
    length = sum(s.c for s in streams) + sum(p.c for p in isr)
    while True:
        nxt = sum(s.eta(length) * s.c for s in streams) + sum(p.eta(length) * p.c for p in isr)
        if nxt == length:
            break
        if nxt > horizon:
            return [None] * len(items)
        length = nxt
    d_isr = sum(p.c for p in isr)
    while isr:
        nxt = sum(p.eta(d_isr) * p.c for p in isr)
        if nxt == d_isr:
            break
        d_isr = nxt
    in_l = [s.eta(length) for s in streams]

    def own(item: Item, span: int) -> int:
        k = 1
        while item.earliest(k) < span:
            k += 1
        return k - 1

    resp = [c for c, _ in costs]
    while True:
        new = []
        for i, item in enumerate(items):
            ci, ni = costs[i]
            cap = ni * quantum
            w = ci
            while True:
                nxt = ci + min(own(item, resp[i]) + own(item, w), in_l[i] - 1) * ci
                nxt += sum(min(s.eta_closed(resp[j] + w - 2), in_l[j]) * min(s.c, cap) for j, s in enumerate(streams) if j != i)
                nxt += sum(p.eta(w + d_isr) * p.c for p in isr)
                nxt = min(nxt, length)
                if nxt <= w:
                    break
                w = nxt
            new.append(max(resp[i], w))
        if new == resp:
            break
        resp = new
    return [Response(r, r + item.j, in_l[i]) for i, (r, item) in enumerate(zip(resp, items))]


def edf_schedulable(tasks: list[tuple[int, int, int, int]], isr: list[Interferer], horizon: int) -> bool:
    """Processor-demand test with QPA; ``tasks`` are (C, T, D, J), deadlines from the actual
    release, ISRs interfere as full load.

    A job whose actual release falls in a window of length t has its deadline in it only if
    t >= D; release jitter J packs at most ⌊(t − D + J) / T⌋ + 1 such releases into the
    t − D before the deadline (Spuri 1996, with deadlines counted from the actual release):

    h(t) = Σ_{t ≥ D_i} (⌊(t + J_i − D_i) / T_i⌋ + 1) C_i + Σ_isr ⌈(t + J) / T⌉ C  ≤ t

    at every point where the tasks' demand steps (t = D_i, and D_i − J_i + k T_i beyond it)
    within the synchronous busy period; QPA (Zhang & Burns 2009) visits the ones it must.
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
            if t >= d:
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
    d_min = min(d for _, _, d, _ in tasks)

    def last_deadline_before(t: int) -> int:
        """The largest step point of the demand below ``t`` (0: none)."""
        best = 0
        for _, per, d, j in tasks:
            if d >= t:
                continue
            best = max(best, d)  # the first step, D (⌊J / T⌋ + 1 jobs at once)
            # the later ones: D − J + k T for the k with D − J + k T > D, below t
            k = (t - 1 - (d - j)) // per
            if k * per > j:
                best = max(best, d - j + k * per)
        return best

    t = last_deadline_before(busy + 1)
    if t < d_min:
        return True  # no deadline within the busy period
    while True:
        ht = h(t)
        if ht > t:
            return False
        if ht <= d_min:
            return True  # every point from d_min to t has h <= h(t) <= d_min <= the point
        t = ht if ht < t else last_deadline_before(t)
        if t < d_min:
            return True
