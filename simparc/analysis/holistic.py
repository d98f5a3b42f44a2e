"""Whole-architecture analysis (holistic analysis, Tindell & Clark 1994; the compositional view of
Richter 2005 and pyCPA): an activation model (period, release jitter) for every task, ISR and
message; the per-CPU and per-bus kernels of ``rta``; jitter propagated along triggers and messages;
the whole system iterated from zero jitter to a fixed point, cycles included.

Jitter propagation: a job released at nominal instant n finishes (and writes its outputs) within
[n + BCET, n + R'] where R' is the bound from the *nominal* release (it already holds the job's own
release jitter), so what it activates inherits the period and the jitter

    J_out = R' − BCET          (a task; an ISR: R'_isr − C_isr; a message: R'_msg − L_min)

and a LET task writes at release + deadline D, or at completion when its job ends later (the
simulator sends it then): J_out = max(J, R' − D), its own release jitter J while it meets D.

Each scheduler's and each bus kind's plug-in (``simparc.policy``: ``Scheduler.analyse``,
``BusKind.analyse``) reads the current activation models and returns the bound of each of its
items, or why there is none.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..collector import paused
from ..config import Architecture, Message
from ..config.framing import frame_bits, frame_time
from ..kernel.exectime import ExecSampler, scale
from ..policy import BUS_KINDS, SCHEDULERS
from ..policy.schedulers._analysis import overload, utilisation
from ..wiring import wiring
from .rta import (
    Interferer,
    Item,
    Response,
    fp_np_response,
    fp_response,
)

__all__ = ["Bound", "Report", "analyze", "compare"]

Key = tuple[str, str]  # (kind, name): kind is "task", "interrupt" or "message"
#: what a solver returns for one item: a response, or the reason there is none
Outcome = Response | str


@dataclass
class Bound:
    """The analytic worst case of one task (response time), ISR (response) or message (latency).

    ``bound`` counts from the actual release (a message: from its queuing), the instant the
    simulator measures from and deadlines count from; ``bound_nominal`` from the nominal release
    (a message: the sender's nominal release plus its best-case execution time)."""

    kind: str
    name: str
    resource: str
    method: str
    bound: int | None
    deadline: int | None = None
    note: str = ""
    simulated: int | None = None
    bound_nominal: int | None = None
    jitter: int | None = None

    @property
    def status(self) -> str:
        """``ok``, ``EXCEEDED`` (simulation above the bound: a bug), ``unschedulable`` (bound
        above the deadline) or ``not analysable`` (``note`` says why)."""
        if self.bound is None:
            return "not analysable"
        if self.simulated is not None and self.simulated > self.bound:
            return "EXCEEDED"
        if self.deadline is not None and self.bound > self.deadline:
            return "unschedulable"
        return "ok"

    def as_dict(self) -> dict[str, Any]:
        """The JSON form (seconds and ns)."""

        def s(v: int | None) -> float | None:
            return None if v is None else v / 1e9

        return {
            "kind": self.kind,
            "name": self.name,
            "resource": self.resource,
            "method": self.method,
            "bound": s(self.bound),
            "bound_ns": self.bound,
            "bound_nominal": s(self.bound_nominal),
            "bound_nominal_ns": self.bound_nominal,
            "jitter_ns": self.jitter,
            "deadline": s(self.deadline),
            "simulated": s(self.simulated),
            "simulated_ns": self.simulated,
            "status": self.status,
            "note": self.note,
        }


@dataclass
class Report:
    """All bounds, per-resource utilisation, and how the holistic iteration ended."""

    bounds: list[Bound] = field(default_factory=list)
    resources: dict[str, dict[str, Any]] = field(default_factory=dict)
    iterations: int = 0
    converged: bool = True

    def get(self, kind: str, name: str) -> Bound:
        """The bound of item ``name`` of ``kind`` (task, interrupt, message)."""
        return next(b for b in self.bounds if b.kind == kind and b.name == name)

    @property
    def violations(self) -> list[Bound]:
        """Bounds a simulated value exceeds."""
        return [b for b in self.bounds if b.status == "EXCEEDED"]

    def as_dict(self) -> dict[str, Any]:
        """The JSON form printed by ``simparc analyze --json``."""
        return {
            "resources": self.resources,
            "iterations": self.iterations,
            "converged": self.converged,
            "bounded": sum(b.bound is not None for b in self.bounds),
            "bounds": [b.as_dict() for b in self.bounds],
            "violations": len(self.violations),
        }


@dataclass(frozen=True)
class _Act:
    """Activation model of an item: period ``t`` and release jitter ``j``."""

    t: int
    j: int


def _grouped(items: list[Any], attr: str = "cpu") -> dict[Any, list[Any]]:
    """The items (tasks, interrupts, messages) of each resource named by their ``attr``, in the
    model's order (grouped once: not a scan of every item per resource)."""
    out: dict[Any, list[Any]] = {}
    for t in items:
        out.setdefault(getattr(t, attr), []).append(t)
    return out


class _Holistic:
    """State of one analysis: static structure, current activation models, current outcomes."""

    def __init__(self, m: Architecture):
        self.m = m
        speed = {c.name: c.speed for c in m.cpus}
        self.cpu_by = {c.name: c for c in m.cpus}
        self.task_by = {t.name: t for t in m.tasks}
        self.irq_by = {q.name: q for q in m.interrupts}
        self.irqs_on = _grouped(m.interrupts)  # each CPU's interrupts, in the model's order
        self.msg_by = {x.name: x for x in m.messages}
        self.bus_by = {b.name: b for b in m.buses}
        #: who activates whom, message priorities, task ranks (shared with the kernel)
        self.wiring = wiring(m)
        self.ranks = self.wiring.ranks
        self.cost = {t.name: ExecSampler(t.execution_time, t.wcet, speed[t.cpu], None).bounds for t in m.tasks}
        self.isr_c = {q.name: scale(q.handler, speed[q.cpu]) for q in m.interrupts}
        periods = (
            [t.period for t in m.tasks if t.period]
            + [q.period for q in m.interrupts if q.period]
            + [d.period for d in m.devices if d.period]
        )
        #: busy windows and jitters beyond this diverge (stated in the README)
        self.horizon = 1000 * max(periods + [1]) + m.duration
        self.msg_prio = {x.name: x.priority for x in self.wiring.messages}
        self.frames = {
            x.name: [frame_time(self.bus_by[x.bus], b) for b in frame_bits(self.bus_by[x.bus], x.size)] for x in m.messages if x.bus
        }
        self.l_min = {x.name: self._l_min(x) for x in m.messages}
        self.sources = {k: self._sources(k) for k in self.keys()}
        self.period: dict[Key, int | str] = {}
        for k in self.keys():
            self.period[k] = self._period(k, ())
        #: items never activated (no source, or activated only by such an item): they interfere
        #: with nothing and are left out of every other item's analysis
        self.never: set[Key] = {k for k in self.keys() if self._never(k, ())}
        self.act: dict[Key, _Act | str] = {}
        for k in self.keys():
            p = self.period[k]
            if isinstance(p, str):
                self.act[k] = p
            else:
                src = self.sources[k]
                self.act[k] = _Act(p, src[0][2] if src[0][0] == "periodic" else 0)
        self.out: dict[Key, Outcome] = {}

    # ------------------------------------------------------------------ structure

    def keys(self) -> list[Key]:
        m = self.m
        return (
            [("interrupt", q.name) for q in m.interrupts] + [("task", t.name) for t in m.tasks] + [("message", x.name) for x in m.messages]
        )

    def _l_min(self, x: Message) -> int:
        """Best-case latency of a message (every frame sent at once, no wait); a bus-less one's is
        its memory's latency (0 on one CPU)."""
        if x.bus is None:
            return self.wiring.message(x.name).latency
        bus = self.bus_by[x.bus]
        frames = sum(self.frames[x.name])
        if bus.kind == "switched":
            return 2 * frames + 2 * bus.propagation + bus.switch_delay
        return frames + bus.propagation

    def _sources(self, key: Key) -> list[tuple]:
        """What activates ``key``: ("periodic", T, J), ("out", key) (the outputs of another item)
        or ("none", why)."""
        kind, name = key
        w = self.wiring
        if kind == "task":
            tw = w.task(name)
            src: list[tuple] = [("periodic", tw.period, self.task_by[name].jitter)] if tw.period else []
            src += [("out", s) for s in tw.sources]
            return src
        if kind == "interrupt":
            q = w.interrupt(name)
            # a timer period is one source among the others (devices, messages): all count
            src = [("periodic", q.period, 0, "its own period")] if q.period else []
            src += [("out", ("message", x)) for x in q.messages]
            for d in map(w.device, q.devices):
                if d.plant_sensor is not None:
                    src.append(
                        ("none", f"raised by sensor {d.name!r}, whose answer latency comes from the plant model (unbounded)", d.name)
                    )
                    continue
                if d.period:
                    src.append(("periodic", d.period, 0, f"sensor {d.name!r}"))
                src += [("out", ("task", t)) for t in d.writers]
            return src
        return [("out", ("task", w.message(name).sender))]

    def _never(self, key: Key, seen: tuple[Key, ...]) -> bool:
        """True if ``key`` has no source, or its only source is an item never activated."""
        src = self.sources[key]
        if not src:
            return True
        if len(src) > 1 or src[0][0] != "out" or src[0][1] in seen or src[0][1] == key:
            return False
        return self._never(src[0][1], (*seen, key))

    def _period(self, key: Key, seen: tuple[Key, ...]) -> int | str:
        """The period an item inherits, or why it has none (naming the item where the chain of
        activations breaks)."""
        if key in self.period:
            return self.period[key]
        src = self.sources[key]
        here = f"{key[0]} {key[1]!r}"
        if not src:
            return f"{here} is never activated (no period, no source): it interferes with nothing"
        if len(src) > 1:
            names = ", ".join(
                f"{s[1][0]} {s[1][1]!r}"
                if s[0] == "out"
                else (s[3] if len(s) > 3 else "its own period")
                if s[0] == "periodic"
                else f"plant sensor {s[2]!r}"
                for s in src
            )
            return f"{here} is activated by several sources ({names}): a merged stream has no single period; the analysis needs one source"
        s = src[0]
        if s[0] == "none":
            return f"{here} is {s[1]}"
        if s[0] == "periodic":
            return s[1]
        if s[1] in seen or s[1] == key:
            return "activation cycle without a periodic source: " + " <- ".join(k[1] for k in (*seen, key, s[1]))
        p = self._period(s[1], (*seen, key))
        if isinstance(p, str):
            return p if p.startswith("no period") else f"no period: {p}"
        return p

    # ------------------------------------------------------------------ jitter propagation

    def out_jitter(self, key: Key) -> int | str:
        """Jitter of the instants item ``key`` activates what it triggers (see the module)."""
        o = self.out.get(key)
        if o is None or isinstance(o, str):
            return f"{key[0]} {key[1]!r} is not analysable"
        kind, name = key
        if kind == "task":
            t = self.task_by[name]
            if t.io == "let":
                a = self.act[key]
                if not isinstance(a, _Act):
                    return str(a)
                d = t.relative_deadline
                return a.j if d is None else max(a.j, o.nominal - d)
            return o.nominal - self.cost[name][0]
        if kind == "interrupt":
            return o.nominal - self.isr_c[name]
        return o.nominal - self.l_min[name]

    def update(self) -> bool:
        """New activation models from the current outcomes; True if any changed."""
        changed = False
        for k in self.keys():
            a = self.act[k]
            if isinstance(a, str):
                continue  # sticky: jitters only grow
            s = self.sources[k][0]
            if s[0] != "out":
                continue
            j = self.out_jitter(s[1])
            if isinstance(j, str):
                new: _Act | str = f"its source {j}"
            elif j > self.horizon:
                new = f"the jitter inherited from {s[1][0]} {s[1][1]!r} grows past the limit ({self.horizon} ns): the iteration diverges"
            else:
                new = _Act(a.t, max(a.j, j))
            if new != a:
                self.act[k] = new
                changed = True
        return changed

    # ------------------------------------------------------------------ one pass

    def solve(self) -> None:
        """Every item's outcome under the current activation models."""
        m = self.m
        out: dict[Key, Outcome] = {k: str(self.act[k]) for k in self.never}
        live_tasks = [t for t in m.tasks if ("task", t.name) not in self.never]
        live_msgs = [x for x in m.messages if ("message", x.name) not in self.never]
        irqs_on = self.irqs_on
        for cpu in m.cpus:
            out.update(_isrs(self, cpu.name, irqs_on.get(cpu.name, [])))
        by_cpu = _grouped(live_tasks)
        for cpu in m.cpus:
            on = by_cpu.get(cpu.name, [])
            isr_int: list[Interferer] | str = []
            for q in irqs_on.get(cpu.name, []):
                if ("interrupt", q.name) not in self.never:
                    a = self.act[("interrupt", q.name)]
                    if isinstance(a, str):
                        isr_int = f"interrupt {q.name!r} on this cpu is not analysable ({a})"
                        break
                    isr_int.append(Interferer(self.isr_c[q.name], a.t, a.j))  # type: ignore[union-attr]
            out.update(SCHEDULERS[cpu.scheduler].analyse(self, cpu.name, on, isr_int))
        for x in live_msgs:
            if x.bus is None:
                a = self.act[("message", x.name)]
                lat = self.l_min[x.name]  # the memory's latency: a constant delay, no jitter added
                out[("message", x.name)] = a if isinstance(a, str) else Response(lat, lat + a.j)
        msgs_on = _grouped(live_msgs, "bus")
        for bus in m.buses:
            out.update(BUS_KINDS[bus.kind].analyse(self, bus, msgs_on.get(bus.name, [])))
        for k, o in self.out.items():
            if isinstance(o, str):
                out[k] = o  # jitters only grow: the first reason (the root cause) stands
        self.out = out

    # ------------------------------------------------------------------ helpers for solvers

    def acts_or_reason(self, keys: list[Key], what: str) -> list[_Act] | str:
        """The activation models of ``keys``, or why one is unknown."""
        acts = []
        for k in keys:
            a = self.act[k]
            if isinstance(a, str):
                return f"{what} {k[1]!r} is not analysable: {a}"
            acts.append(a)
        return acts


# ---------------------------------------------------------------------- CPUs


def _isrs(h: _Holistic, cpu: str, on: list[Any]) -> dict[Key, Outcome]:
    """ISRs of a CPU (``on``: the model's interrupts of it): preemptive fixed priority with
    nesting, else non-preemptive (the most urgent pending ISR runs next; a lower one running
    blocks for its handler minus 1 ns)."""
    irqs = [q for q in on if ("interrupt", q.name) not in h.never]
    out: dict[Key, Outcome] = {}
    nesting = h.cpu_by[cpu].interrupt_nesting
    for q in irqs:
        key = ("interrupt", q.name)
        a = h.act[key]
        if isinstance(a, str):
            out[key] = a
            continue
        others = [x for x in irqs if x is not q]
        hp = [x for x in others if x.priority <= q.priority]
        hp_keys = [("interrupt", x.name) for x in hp]
        why = next(
            (
                f"{'equal-priority' if x.priority == q.priority else 'more urgent'} interrupt {x.name!r} is not analysable: {b}"
                for x, b in ((x, h.act[("interrupt", x.name)]) for x in hp)
                if isinstance(b, str)
            ),
            None,
        )
        if why is not None:
            out[key] = why
            continue
        acts = [h.act[k] for k in hp_keys]
        hp_int = [Interferer(h.isr_c[k[1]], b.t, b.j) for k, b in zip(hp_keys, acts)]  # type: ignore[union-attr]
        item = Item(h.isr_c[q.name], a.t, a.j)
        if nesting:
            r = fp_response(item, hp_int, h.horizon)
        else:
            lp = [h.isr_c[x.name] for x in others if x.priority > q.priority]
            r = fp_np_response(item, hp_int, [], max(lp) - 1 if lp else 0, h.horizon)
        out[key] = r if r is not None else overload(h.horizon, [(i.c, i.t) for i in hp_int] + [(item.c, item.t)])
    return out


# ---------------------------------------------------------------------- entry points


def _resources(h: _Holistic, rep: Report) -> None:
    """Per-CPU and per-bus utilisation Σ C / T over every item whose period is known (from its own
    period or inherited along its chain), analysable or not, so that an overloaded resource shows
    its overload; the items whose rate is unknown are listed in ``unknown_rate`` (an item never
    activated counts 0). A CPU counts its
    tasks' WCETs and its ISRs' handlers, a bus every frame of each message (without context switches
    or idle slots)."""
    m = h.m

    def part(items: list[tuple[Key, int]]) -> dict[str, Any]:
        known = [(c, p) for k, c in items if isinstance(p := h.period[k], int)]
        unknown = [k[1] for k, _ in items if not isinstance(h.period[k], int) and k not in h.never]
        return {"utilization": float(utilisation(known)), "unknown_rate": unknown}

    tasks_on, irqs_on, msgs_on = _grouped(m.tasks), h.irqs_on, _grouped(m.messages, "bus")
    for cpu in m.cpus:
        items = [(("task", t.name), h.cost[t.name][1]) for t in tasks_on.get(cpu.name, [])]
        items += [(("interrupt", q.name), h.isr_c[q.name]) for q in irqs_on.get(cpu.name, [])]
        rep.resources[cpu.name] = {"kind": "cpu", "scheduler": cpu.scheduler, **part(items)}
    for bus in m.buses:
        items = [(("message", x.name), sum(h.frames[x.name])) for x in msgs_on.get(bus.name, [])]
        sched = bus.kind + (f" ({bus.arbitration})" if bus.kind == "shared" else "")
        rep.resources[bus.name] = {"kind": "bus", "scheduler": sched, **part(items)}


def analyze(m: Architecture, max_iterations: int = 1000) -> Report:
    """Bounds for every task, interrupt and message (or the reason there is none).

    Holistic iteration (Tindell & Clark 1994): every inherited jitter starts at zero; each pass
    solves every CPU and bus under the current jitters and then propagates them; the iteration
    stops when no jitter changes (``Report.converged``) or after ``max_iterations`` passes. Jitters
    only grow, so an item whose bound or jitter diverges stays not analysable. The cyclic
    collector is paused meanwhile (``collector.paused``)."""
    with paused():
        return _analyze(m, max_iterations)


def _analyze(m: Architecture, max_iterations: int) -> Report:
    h = _Holistic(m)
    rep = Report()
    for n in range(1, max_iterations + 1):
        h.solve()
        rep.iterations = n
        if not h.update():
            break
    else:
        rep.converged = False
    _resources(h, rep)

    def bound(kind: str, name: str, resource: str, method: str, deadline: int | None) -> Bound:
        o = h.out.get((kind, name), "not reached")
        a = h.act[(kind, name)]
        jit = a.j if isinstance(a, _Act) else None
        if not rep.converged:
            return Bound(
                kind,
                name,
                resource,
                method,
                None,
                deadline,
                f"the holistic iteration did not converge in {max_iterations} passes",
                jitter=jit,
            )
        if isinstance(o, str):
            return Bound(kind, name, resource, method, None, deadline, o, jitter=jit)
        return Bound(kind, name, resource, method, o.actual, deadline, "", bound_nominal=o.nominal, jitter=jit)

    for q in m.interrupts:
        rep.bounds.append(bound("interrupt", q.name, q.cpu, "FP RTA" if h.cpu_by[q.cpu].interrupt_nesting else "FP-NP", None))
    for t in m.tasks:
        rep.bounds.append(bound("task", t.name, t.cpu, SCHEDULERS[h.cpu_by[t.cpu].scheduler].method or "none", t.relative_deadline))
    for x in m.messages:
        bus = h.bus_by.get(x.bus) if x.bus else None
        xw = h.wiring.message(x.name)
        if bus is not None:
            where, method = x.bus, BUS_KINDS[bus.kind].method(bus)
        elif xw.memory is not None:
            where, method = xw.memory, "memory latency"
        else:
            where, method = "(local)", "local"
        rep.bounds.append(bound("message", x.name, where, method, x.deadline))
    return rep


def compare(rep: Report, result: Any) -> Report:
    """Fill in the simulated worst cases of ``result`` (a ``Result``) beside the bounds: task
    responses from the actual release, ISR responses from the raise, message latencies from the
    queuing (the references of ``Bound.bound``)."""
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
