"""Whole-architecture analysis: activation models of every task, ISR and message, the per-CPU
and per-bus response-time kernels of ``rta``, iterated until inherited jitters settle."""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

from ..config import Architecture
from ..kernel.bus import frame_bits, frame_time
from ..kernel.exectime import ExecSampler, scale
from ..kernel.sim import priority_ranks
from .rta import Interferer, Item, edf_schedulable, fp_np_response, fp_response

__all__ = ["Bound", "Report", "analyze", "compare"]


@dataclass
class Bound:
    """The analytic worst case of one task (response time), ISR (response) or message (latency)."""

    kind: str
    name: str
    resource: str
    method: str
    bound: int | None
    deadline: int | None = None
    note: str = ""
    simulated: int | None = None

    @property
    def status(self) -> str:
        """``ok``, ``EXCEEDED`` (simulation above the bound: a bug), ``miss`` (bound above the
        deadline: not schedulable) or ``n/a``."""
        if self.bound is None:
            return "n/a"
        if self.simulated is not None and self.simulated > self.bound:
            return "EXCEEDED"
        if self.deadline is not None and self.bound > self.deadline:
            return "unschedulable"
        return "ok"

    def as_dict(self) -> dict[str, Any]:
        s = lambda v: None if v is None else v / 1e9
        return {
            "kind": self.kind,
            "name": self.name,
            "resource": self.resource,
            "method": self.method,
            "bound": s(self.bound),
            "bound_ns": self.bound,
            "deadline": s(self.deadline),
            "simulated": s(self.simulated),
            "simulated_ns": self.simulated,
            "status": self.status,
            "note": self.note,
        }


@dataclass
class Report:
    bounds: list[Bound] = field(default_factory=list)
    resources: dict[str, dict[str, Any]] = field(default_factory=dict)

    def get(self, kind: str, name: str) -> Bound:
        return next(b for b in self.bounds if b.kind == kind and b.name == name)

    @property
    def violations(self) -> list[Bound]:
        return [b for b in self.bounds if b.status == "EXCEEDED"]

    def as_dict(self) -> dict[str, Any]:
        return {"resources": self.resources, "bounds": [b.as_dict() for b in self.bounds], "violations": len(self.violations)}


@dataclass
class _Act:
    """Activation model: minimum inter-arrival ``t`` (None: unknown), jitter ``j``."""

    t: int | None
    j: int = 0


def analyze(m: Architecture, max_iterations: int = 100) -> Report:
    """Bounds for every task, interrupt and message the analyses cover."""
    speed = {c.name: c.speed for c in m.cpus}
    cpu_of = {t.name: t.cpu for t in m.tasks}
    sched = {c.name: c for c in m.cpus}
    ranks = priority_ranks(m)
    cost = {t.name: ExecSampler(t.execution_time, t.wcet, speed[t.cpu], None).bounds for t in m.tasks}
    isr_c = {q.name: scale(q.handler, speed[q.cpu]) for q in m.interrupts}
    periods = (
        [t.period for t in m.tasks if t.period] + [q.period for q in m.interrupts if q.period] + [d.period for d in m.devices if d.period]
    )
    horizon = 1000 * max(periods + [1]) + m.duration
    bus_by = {b.name: b for b in m.buses}
    dev_by = {d.name: d for d in m.devices}
    raised_by: dict[str, list[tuple[str, str]]] = {q.name: [] for q in m.interrupts}
    for d in m.devices:
        if d.irq:
            raised_by[d.irq].append(("device", d.name))
    for x in m.messages:
        if x.irq:
            raised_by[x.irq].append(("message", x.name))
    activates: dict[str, str] = {}
    for q in m.interrupts:
        for t in q.activates:
            activates[t] = q.name

    R: dict[tuple[str, str], int | None] = {}  # (kind, name) -> worst response / latency
    L_min: dict[str, int] = {}  # message: best-case latency

    def out_jitter(task: str) -> tuple[int | None, int | None]:
        """(period, jitter) of the instants a task's job writes its outputs."""
        a = acts[("task", task)]
        r = R.get(("task", task))
        if a.t is None or r is None:
            return None, None
        t = m.task(task)
        if t.io == "let":
            return a.t, a.j
        return a.t, a.j + r - cost[task][0]

    def msg_act(name: str) -> _Act:
        x = next(y for y in m.messages if y.name == name)
        t, j = out_jitter(x.from_)
        return _Act(t, j or 0) if t is not None and j is not None else _Act(None)

    def delivery(name: str) -> tuple[int | None, int | None]:
        a = acts[("message", name)]
        r = R.get(("message", name))
        if a.t is None or r is None:
            return None, None
        return a.t, r - L_min[name]

    acts: dict[tuple[str, str], _Act] = {}
    for q in m.interrupts:
        acts[("irq", q.name)] = _Act(q.period, 0) if q.period else _Act(None)
    for t in m.tasks:
        acts[("task", t.name)] = _Act(t.period, t.jitter) if t.period else _Act(None)
    for x in m.messages:
        acts[("message", x.name)] = _Act(None)

    def update_acts() -> bool:
        changed = False

        def setact(key: tuple[str, str], a: _Act) -> None:
            nonlocal changed
            if acts[key] != a:
                acts[key] = a
                changed = True

        for q in m.interrupts:
            if q.period:
                continue
            cands: list[_Act] = []
            for kind, src in raised_by[q.name]:
                if kind == "device":
                    d = dev_by[src]
                    cands.append(_Act(d.period, 0) if d.period else _Act(None))
                else:
                    t, j = delivery(src)
                    cands.append(_Act(t, j) if t is not None and j is not None else _Act(None))
            if len(cands) == 1:
                setact(("irq", q.name), cands[0])
            else:
                setact(("irq", q.name), _Act(None))
        for x in m.messages:
            setact(("message", x.name), msg_act(x.name))
        for t in m.tasks:
            if t.period:
                continue
            src = t.trigger or activates.get(t.name)
            a = _Act(None)
            if src in isr_c:
                ia = acts[("irq", src)]
                r = R.get(("irq", src))
                if ia.t is not None and r is not None:
                    a = _Act(ia.t, ia.j + r - isr_c[src])
            elif src in cost:
                per, j = out_jitter(src)
                if per is not None and j is not None:
                    a = _Act(per, j)
            elif src is not None:
                per, j = delivery(src)
                if per is not None and j is not None:
                    a = _Act(per, j)
            setact(("task", t.name), a)
        return changed

    def solve() -> None:
        # ISRs
        for cpu in m.cpus:
            irqs = [q for q in m.interrupts if q.cpu == cpu.name]
            for q in irqs:
                a = acts[("irq", q.name)]
                if a.t is None:
                    R[("irq", q.name)] = None
                    continue
                others = [x for x in irqs if x is not q]
                hp, ok = [], True
                for x in others:
                    if x.priority <= q.priority:
                        xa = acts[("irq", x.name)]
                        if xa.t is None:
                            ok = False
                            break
                        hp.append(Interferer(isr_c[x.name], xa.t, xa.j))
                if not ok:
                    R[("irq", q.name)] = None
                    continue
                item = Item(isr_c[q.name], a.t, a.j)
                if cpu.interrupt_nesting:
                    R[("irq", q.name)] = fp_response(item, hp, horizon)
                else:
                    lp = [isr_c[x.name] for x in others if x.priority > q.priority]
                    R[("irq", q.name)] = fp_np_response(item, hp, [], max(lp) - 1 if lp else 0, horizon)
        # tasks
        for cpu in m.cpus:
            on = [t for t in m.tasks if t.cpu == cpu.name]
            isr_int, isr_ok = [], True
            for q in m.interrupts:
                if q.cpu == cpu.name:
                    qa = acts[("irq", q.name)]
                    if qa.t is None:
                        isr_ok = False
                    else:
                        isr_int.append(Interferer(isr_c[q.name], qa.t, qa.j))
            cs = cpu.context_switch
            if cpu.scheduler == "round_robin":
                for t in on:
                    R[("task", t.name)] = None
                continue
            if cpu.scheduler == "edf":
                rows, ok = [], isr_ok
                for t in on:
                    a = acts[("task", t.name)]
                    if a.t is None or t.relative_deadline is None:
                        ok = False
                        break
                    rows.append((cost[t.name][1] + 2 * cs, a.t, t.relative_deadline, a.j))
                good = ok and edf_schedulable(rows, isr_int, horizon)
                for t in on:
                    # deadlines count from each job's actual release, so a schedulable task's
                    # response from its release is at most its deadline
                    R[("task", t.name)] = t.relative_deadline if good else None
                continue
            for t in on:
                a = acts[("task", t.name)]
                if a.t is None or not isr_ok:
                    R[("task", t.name)] = None
                    continue
                hp, lp, ok = [], [], True
                for o in on:
                    if o is t:
                        continue
                    oa = acts[("task", o.name)]
                    if ranks[o.name] <= ranks[t.name]:
                        if oa.t is None:
                            ok = False
                            break
                        hp.append((cost[o.name][1], oa))
                    else:
                        lp.append(cost[o.name][1])
                if not ok:
                    R[("task", t.name)] = None
                    continue
                c = cost[t.name][1]
                if cpu.scheduler == "fixed_priority":
                    inter = [Interferer(ch + 2 * cs, oa.t, oa.j) for ch, oa in hp] + isr_int
                    R[("task", t.name)] = fp_response(Item(c + cs, a.t, a.j), inter, horizon)
                else:
                    inter = [Interferer(ch + cs, oa.t, oa.j) for ch, oa in hp]
                    block = max(lp) + cs - 1 if lp else 0
                    R[("task", t.name)] = fp_np_response(Item(c + cs, a.t, a.j), inter, isr_int, block, horizon)
        # messages
        for x in m.messages:
            a = acts[("message", x.name)]
            if x.bus is None:
                L_min[x.name] = 0
                R[("message", x.name)] = a.j if a.t is not None else None
                continue
            bus = bus_by[x.bus]
            frames = frame_bits(bus, x.size)
            c = frame_time(bus, frames[0])
            L_min[x.name] = sum(frame_time(bus, b) for b in frames) + bus.propagation
            if a.t is None or len(frames) != 1 or not (bus.kind == "can" or (bus.kind == "shared" and bus.arbitration == "priority")):
                R[("message", x.name)] = None
                continue
            same = [y for y in m.messages if y.bus == x.bus and y is not x]
            prio = lambda y: y.priority if y.priority is not None else m.messages.index(y)
            hp, lp, ok = [], [], True
            for y in same:
                yb = frame_bits(bus, y.size)
                yc = sum(frame_time(bus, b) for b in yb)
                if prio(y) <= prio(x):
                    ya = acts[("message", y.name)]
                    if ya.t is None:
                        ok = False
                        break
                    hp.append(Interferer(yc, ya.t, ya.j))
                else:
                    lp.append(max(frame_time(bus, b) for b in yb))
            if not ok:
                R[("message", x.name)] = None
                continue
            r = fp_np_response(Item(c, a.t, a.j), hp, [], max(lp) - 1 if lp else 0, horizon)
            R[("message", x.name)] = None if r is None else r + bus.propagation

    for _ in range(max_iterations):
        solve()
        if not update_acts():
            break

    rep = Report()
    for cpu in m.cpus:
        u = sum(
            (Fraction(cost[t.name][1], acts[("task", t.name)].t) for t in m.tasks if t.cpu == cpu.name and acts[("task", t.name)].t),
            Fraction(0),
        )
        u += sum(
            (Fraction(isr_c[q.name], acts[("irq", q.name)].t) for q in m.interrupts if q.cpu == cpu.name and acts[("irq", q.name)].t),
            Fraction(0),
        )
        rep.resources[cpu.name] = {"kind": "cpu", "scheduler": cpu.scheduler, "utilization": float(u)}
    method = {"fixed_priority": "FP RTA", "fixed_priority_np": "FP-NP (Davis 2007)", "edf": "EDF demand (QPA)", "round_robin": "-"}
    for q in m.interrupts:
        r = R.get(("irq", q.name))
        note = "" if r is not None else "unknown minimum inter-arrival time"
        rep.bounds.append(Bound("interrupt", q.name, q.cpu, "FP RTA" if sched[q.cpu].interrupt_nesting else "FP-NP", r, None, note))
    for t in m.tasks:
        r = R.get(("task", t.name))
        s = sched[cpu_of[t.name]].scheduler
        note = ""
        if r is None:
            if s == "round_robin":
                note = "no analysis for round_robin"
            elif acts[("task", t.name)].t is None:
                note = "unknown minimum inter-arrival time (trigger source not analysable)"
            elif s == "edf":
                note = "EDF demand test fails: not schedulable"
            else:
                note = "busy window does not close (overload)"
        rep.bounds.append(Bound("task", t.name, t.cpu, method[s], r, t.relative_deadline, note))
    for x in m.messages:
        r = R.get(("message", x.name))
        bus = bus_by.get(x.bus) if x.bus else None
        note = ""
        if r is None:
            if bus is not None and len(frame_bits(bus, x.size)) != 1:
                note = "multi-frame messages not analysed"
            elif bus is not None and not (bus.kind == "can" or (bus.kind == "shared" and bus.arbitration == "priority")):
                note = f"no analysis for {bus.kind}{' fifo' if bus.arbitration == 'fifo' else ''} buses"
            else:
                note = "sender not analysable"
        rep.bounds.append(Bound("message", x.name, x.bus or "(local)", "CAN/NP (Davis 2007)" if bus else "local", r, None, note))
    return rep


def compare(rep: Report, result: Any) -> Report:
    """Fill in the simulated worst cases of ``result`` (a ``Result``) beside the bounds."""
    irqs = [q.name for q in result.model.interrupts]
    msgs = [x.name for x in result.model.messages]
    for b in rep.bounds:
        if b.kind == "task":
            r = result.response_times(b.name)
            b.simulated = int(r.max()) if r.size else None
        elif b.kind == "interrupt":
            i = irqs.index(b.name)
            mask = result.isrs["irq"] == i
            v = result.isrs["finish"][mask] - result.isrs["raised"][mask]
            b.simulated = int(v.max()) if v.size else None
        else:
            i = msgs.index(b.name)
            mm = result.messages
            mask = (mm["message"] == i) & (mm["delivered"] >= 0)
            v = mm["delivered"][mask] - mm["sent"][mask]
            b.simulated = int(v.max()) if v.size else None
    return rep
