"""Buses: a message becomes frames, each a non-preemptive transmission of
``overhead + payload/bandwidth`` (CAN: the worst-case stuffed frame length) on a server.

Kinds:
- ``shared``: one medium, frames served by (message priority, submission order) or FIFO.
- ``can``: ``shared`` with CAN framing (8-byte frames, 55 + 10 s bits for a standard
  identifier, 80 + 10 s extended, worst-case bit stuffing; Davis et al. 2007) and identifier
  priority.
- ``switched``: full-duplex links through one store-and-forward switch: the sender CPU's
  uplink, then the receiver CPU's output port, each FIFO.
- ``tdma``: a cyclic slot table starting at t = 0; a CPU transmits only inside its own slots, a
  frame starts only if it fits in what is left of the slot; FIFO per CPU.
Arbitration among frames queued at the same instant happens after all of them are queued.
"""

from __future__ import annotations

import math
from fractions import Fraction
from heapq import heappop, heappush
from typing import TYPE_CHECKING

from simpy.events import Timeout

from ..config import Bus

if TYPE_CHECKING:
    from .sim import Simulator, Transmission

__all__ = ["BusRT", "frame_bits", "frame_time"]


def frame_bits(bus: Bus, size_bits: int) -> list[int]:
    """Payload bits of each frame of a message of ``size_bits``."""
    if bus.kind == "can":
        per = 64
    else:
        per = bus.frame_payload or size_bits or 1
    full, rest = divmod(size_bits, per)
    return [per] * full + ([rest] if rest else [])


def frame_time(bus: Bus, payload_bits: int) -> int:
    """Transmission time (ns) of one frame carrying ``payload_bits``."""
    if bus.kind == "can":
        s = math.ceil(payload_bits / 8)
        bits = (55 if bus.id_format == "standard" else 80) + 10 * s
    else:
        bits = payload_bits
    return bus.overhead + math.ceil(Fraction(bits * 10**9) / bus.bandwidth)


class _Port:
    """One non-preemptive frame server with its queue."""

    __slots__ = ("bus", "busy", "busy_ns", "dirty", "fifo", "frames", "index", "name", "next_hop", "queue")

    def __init__(self, bus: BusRT, index: int, name: str, fifo: bool):
        self.bus = bus
        self.index = index
        self.name = name
        self.queue: list = []
        self.busy = False
        self.busy_ns = 0
        self.frames = 0
        self.dirty = False
        self.fifo = fifo

    def put(self, tx: Transmission, frame: int, dur: int) -> None:
        bus = self.bus
        bus.order += 1
        key = (bus.order,) if self.fifo else (tx.msg.priority, bus.order)
        heappush(self.queue, (key, tx, frame, dur))
        if not self.dirty:
            self.dirty = True
            bus.sim.dirty.append(self)

    def dispatch(self) -> None:
        self.dirty = False
        if self.busy or not self.queue:
            return
        _, tx, frame, dur = heappop(self.queue)
        bus = self.bus
        now = bus.env.now
        start = bus.start_time(self, now, dur)
        if tx.first_start < 0:
            tx.first_start = start
        self.busy = True
        self.busy_ns += dur
        self.frames += 1
        bus.sim.rec_bus(bus.index, self.index, tx.msg.index, tx.seq, frame, start, start + dur)
        ev = Timeout(bus.env, start + dur - now, (tx, frame))
        ev.callbacks.append(self._on_end)

    def _on_end(self, ev: Timeout) -> None:
        self.busy = False
        tx, _frame = ev._value
        tx.frames_left -= 1
        if tx.frames_left == 0:
            self.bus.frame_done(self, tx)
        if not self.dirty:
            self.dirty = True
            self.bus.sim.dirty.append(self)
        self.bus.sim.flush()


class BusRT:
    """Runtime state of one bus."""

    def __init__(self, sim: Simulator, index: int, model: Bus, cpu_names: list[str]):
        self.sim = sim
        self.env = sim.env
        self.index = index
        self.model = model
        self.name = model.name
        self.order = 0
        fifo = model.arbitration == "fifo" or model.kind in ("switched", "tdma")
        if model.kind in ("shared", "can"):
            self.ports = [_Port(self, 0, model.name, fifo)]
        elif model.kind == "switched":
            self.ports = [_Port(self, i, f"{c}->switch", True) for i, c in enumerate(cpu_names)]
            self.ports += [_Port(self, len(cpu_names) + i, f"switch->{c}", True) for i, c in enumerate(cpu_names)]
        else:  # tdma: one queue per slot owner
            owners = sorted({s.owner for s in model.slots}, key=cpu_names.index)
            self.ports = [_Port(self, i, c, True) for i, c in enumerate(owners)]
            self._owner_port = {p.name: p for p in self.ports}
            self.cycle = sum(s.length for s in model.slots)
            self._slots: dict[str, list[tuple[int, int]]] = {}
            at = 0
            for s in model.slots:
                self._slots.setdefault(s.owner, []).append((at, at + s.length))
                at += s.length
        self._ncpu = len(cpu_names)
        self._durations: dict[int, tuple[int, ...]] = {}
        self._cpu_index = {c: i for i, c in enumerate(cpu_names)}

    def durations(self, size_bits: int) -> tuple[int, ...]:
        """Transmission time of each frame of a message of ``size_bits`` (computed once per size)."""
        d = self._durations.get(size_bits)
        if d is None:
            d = self._durations[size_bits] = tuple(frame_time(self.model, b) for b in frame_bits(self.model, size_bits))
        return d

    def submit(self, tx: Transmission) -> None:
        """Queue the frames of a message sent now."""
        durations = self.durations(tx.msg.size)
        tx.frames_left = len(durations)
        tx.hop = 0
        port = self._first_port(tx)
        for i, d in enumerate(durations):
            port.put(tx, i, d)

    def _first_port(self, tx: Transmission) -> _Port:
        kind = self.model.kind
        if kind == "switched":
            return self.ports[self._cpu_index[tx.msg.src_cpu]]
        if kind == "tdma":
            return self._owner_port[tx.msg.src_cpu]
        return self.ports[0]

    def start_time(self, port: _Port, now: int, dur: int) -> int:
        """When a frame picked now starts: now, or on TDMA the next slot of its owner it fits in."""
        if self.model.kind != "tdma":
            return now
        base = now - now % self.cycle
        for b in (base, base + self.cycle):
            for s, e in self._slots[port.name]:
                start = max(now, b + s)
                if start + dur <= b + e:
                    return start
        raise AssertionError("frame longer than its slot (rejected at validation)")

    def frame_done(self, port: _Port, tx: Transmission) -> None:
        """All frames of ``tx`` left ``port``: forward to the next hop or deliver."""
        m = self.model
        if m.kind == "switched" and tx.hop == 0:
            tx.hop = 1
            delay = m.propagation + m.switch_delay
            out = self.ports[self._ncpu + self._cpu_index[tx.msg.dst_cpu]]
            durations = self.durations(tx.msg.size)

            def forward(_ev: object = None) -> None:
                tx.frames_left = len(durations)
                for i, d in enumerate(durations):
                    out.put(tx, i, d)
                self.sim.flush()

            if delay:
                Timeout(self.env, delay).callbacks.append(forward)
            else:
                forward()
            return
        self.sim.arrive(tx, m.propagation)

    @property
    def busy_ns(self) -> int:
        return sum(p.busy_ns for p in self.ports)

    @property
    def frames(self) -> int:
        return sum(p.frames for p in self.ports)
