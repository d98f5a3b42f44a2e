"""Warnings about legitimate but suspicious designs (an overload is an experiment, not an error)."""

from __future__ import annotations

from fractions import Fraction

from ..policy import BUS_KINDS
from ..units import written_ratio
from .code import resolve_code
from .framing import frame_time
from .schema import Architecture
from .types import REMOTE_CODE

__all__ = ["warnings_for"]


def warnings_for(m: Architecture) -> list[str]:
    """Legitimate but suspicious designs (overload is an experiment, not an error)."""
    out = []
    demand: dict[str, Fraction] = {}
    for t in m.tasks:
        if t.period is not None:
            demand[t.cpu] = demand.get(t.cpu, Fraction(0)) + Fraction(t.wcet, t.period)
    for irq in m.interrupts:
        if irq.period is not None:
            demand[irq.cpu] = demand.get(irq.cpu, Fraction(0)) + Fraction(irq.handler, irq.period)
    for cpu in m.cpus:
        u = demand.get(cpu.name, Fraction(0)) / written_ratio(cpu.speed)
        cores = getattr(cpu, "cores", None) or 1  # a global scheduler's cores share the load
        if u > cores:
            out.append(f"cpu {cpu.name!r}: periodic utilisation {float(u):.3f} > {cores} (overloaded)")
    for cpu in m.cpus:
        quantum = getattr(cpu, "quantum", None)
        if quantum is not None and cpu.context_switch and quantum <= cpu.context_switch:
            out.append(
                f"cpu {cpu.name!r}: round_robin quantum ({quantum / 1e3:g} us) not longer than its context_switch "
                f"({cpu.context_switch / 1e3:g} us): a dispatch's switch uses the whole quantum, so jobs that share "
                "the CPU (of two tasks, or two of one task) may never progress"
            )
    for d in m.devices:
        for key in ("latency", "delay"):
            v = getattr(d, key, None) or 0
            if v >= m.duration:
                what = "no reading arrives" if key == "latency" else "no command takes effect"
                out.append(f"device {d.name!r}: {key} {v / 1e9:g} s is not shorter than the run ({m.duration / 1e9:g} s): {what}")
    out += _bus_warnings(m)
    for t in m.tasks:
        d = t.relative_deadline
        if d is not None and t.wcet > d:
            out.append(f"task {t.name!r}: wcet exceeds its deadline")
    for t in m.tasks:
        out += [f"task {t.name!r}: {w}" for w in _code_warnings(t.code, t.params)]
    raised = {d.irq for d in m.devices} | {x.irq for x in m.messages}
    for irq in m.interrupts:
        if irq.period is None and irq.name not in raised:
            out.append(f"interrupt {irq.name!r} is never raised (no period, no device or message raises it)")
    if m.plant is not None and m.plant.signal_metrics and m.duration // m.plant.record < 20:
        rows = m.duration // m.plant.record + 1
        out.append(
            f"plant.metrics: {rows} timeseries row(s) over the run (record {m.plant.record / 1e9:g} s, duration "
            f"{m.duration / 1e9:g} s): the signal metrics have that resolution; use a finer plant.record"
        )
    return out


def _bus_warnings(m: Architecture) -> list[str]:
    """A bus port whose periodic load (the frames of each message over its sender's period,
    on every port its route crosses) exceeds 1: its queue grows without end."""
    out = []
    tasks = {t.name: t for t in m.tasks}
    cpus = [c.name for c in m.cpus]
    index = {c: i for i, c in enumerate(cpus)}
    for bus in m.buses:
        kind = BUS_KINDS[bus.kind]
        layout = kind.layout(bus, cpus)
        ports = kind.ports(bus, cpus, layout)
        load = [Fraction(0)] * len(ports)
        for x in m.messages:
            src, dst = tasks.get(x.from_), tasks.get(x.to)
            if x.bus != bus.name or src is None or dst is None or src.period is None or not x.size:
                continue
            per = kind.frame_payload(bus, x.size)
            full, last = divmod(x.size, per)
            busy = full * frame_time(bus, per) + (frame_time(bus, last) if last else 0)
            for p, _ in kind.hops(bus, layout, index[src.cpu], index[dst.cpu], len(ports)):
                load[p] += Fraction(busy, src.period)
        for p, u in enumerate(load):
            cap = kind.capacity(bus, layout, p)
            if u > cap:
                where = f" port {ports[p][0]!r}" if len(ports) > 1 else ""
                of = "1" if cap == 1 else f"{float(cap):.3f}, its share of the slots"
                out.append(f"bus {bus.name!r}{where}: periodic load {float(u):.3f} > {of} (overloaded: its queue grows without end)")
    return out


def _code_warnings(code: str | None, params: dict) -> list[str]:
    """What a task code class says of its ``params`` through an optional static
    ``param_warnings(params) -> list[str]`` (design constraints the values break, not errors)."""
    if code is None or code.startswith(REMOTE_CODE):
        return []
    try:
        obj = resolve_code(code)
    except Exception:  # an import failure is reported by the checks as an error
        return []
    fn = getattr(obj, "param_warnings", None)
    if not callable(fn):
        return []
    try:
        return [str(w) for w in fn(dict(params))]
    except Exception:  # user code: a failing check only loses its warnings
        return []
