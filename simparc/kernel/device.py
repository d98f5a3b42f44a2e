"""Devices: the kernel's interface to the world outside the CPUs.

A sensor is sampled at its own period (free-running) or when a task writes to it (on demand);
its ``SensorModel`` returns the value and how long the answer takes, after which the data is
ready (the device's interrupt fires, readers see the new value). An actuator applies a command
after its delay through its ``ActuatorModel``. The built-in models below are what timing-only
files use; a plant provides its own.
"""

from __future__ import annotations

from collections import deque
from heapq import heappop, heappush
from typing import TYPE_CHECKING, Any, Protocol

from simpy.events import Timeout

from .clock import Wake, make_push, new_wake

if TYPE_CHECKING:
    from .services import IrqLine as IrqRT
    from .services import Kernel

__all__ = ["ActuatorModel", "ActuatorRT", "FixedLatencySensor", "NullActuator", "SensorModel", "SensorRT"]


class SensorModel(Protocol):
    """What a sensor measures at virtual time ``t_ns`` and how long its answer takes (ns)."""

    def sample(self, t_ns: int) -> tuple[Any, int]: ...


class ActuatorModel(Protocol):
    """Receives a command value when the actuator applies it at ``t_ns``."""

    def apply(self, t_ns: int, value: Any) -> None: ...


class FixedLatencySensor:
    """Built-in sensor: the value is the sampling time in seconds, the answer takes ``latency``."""

    def __init__(self, latency: int):
        self.latency = latency

    def sample(self, t_ns: int) -> tuple[float, int]:
        return t_ns / 1e9, self.latency


class NullActuator:
    """Built-in actuator: commands are only recorded by the kernel."""

    def apply(self, t_ns: int, value: Any) -> None:
        return None


class SensorRT:
    """Runtime of a sensor device."""

    def __init__(
        self, kernel: Kernel, index: int, name: str, model: SensorModel, period: int | None, offset: int, irq: IrqRT | None, extra: int = 0
    ):
        self.kernel = kernel
        self.env = kernel.env
        self._push = make_push(kernel.env)
        self.index = index
        self.name = name
        self.model = model
        self.period = period
        self.offset = offset
        self.irq = irq
        #: added to every answer time of the model (ns): the device's own latency after a plant's
        self.extra = extra
        self.latest: Any = None
        self.samples = 0
        self._sample = model.sample
        self._rec = kernel.rec_samples
        self._end = kernel.end
        #: answers on their way: (ready time, order, value, sampling time), a heap; each has a
        #: bare event queued at its ready time (what a Timeout would be, without its value)
        self._answers: list[tuple[int, int, Any, int]] = []
        self._order = 0
        self._spare: list[Wake] = []  # processed events, reused

    def start(self) -> None:
        """Schedule the first free-running sample (if the sensor has a period)."""
        if self.period is not None and self.offset < self.kernel.end:
            Timeout(self.env, self.offset).callbacks.append(self._tick)

    def _tick(self, ev: Timeout) -> None:
        now = self.env.now
        nxt = now + self.period
        if nxt < self.kernel.end:
            # the processed event carries the next tick (SimPy is done with it)
            ev.callbacks = [self._tick]
            self._push(nxt, ev)
        self.request(now)
        self.kernel.flush()

    def request(self, now: int) -> None:
        """Take a measurement now (a period tick, or a task writing to the sensor)."""
        if now >= self._end:
            return
        value, latency = self._sample(now)
        latency += self.extra
        if latency:
            t = self.env.now + latency
            self._order += 1
            heappush(self._answers, (t, self._order, value, now))
            ev = self._spare.pop() if self._spare else new_wake()
            ev.callbacks = [self._answer]
            self._push(t, ev)
        else:  # ready at once (``_ready``, inline)
            self.latest = value
            self.samples += 1
            self._rec(self.index, now, now)
            if self.irq is not None:
                self.irq.fire(now)

    def _answer(self, ev: Wake) -> None:
        # this device's answer events come in (time, queueing order): the heap's first is this one
        self._spare.append(ev)
        _, _, value, sampled = heappop(self._answers)
        self._ready(value, sampled, self.env.now)
        self.kernel.flush()

    def _ready(self, value: Any, sampled: int, now: int) -> None:
        self.latest = value
        self.samples += 1
        self.kernel.rec_samples(self.index, sampled, now)
        if self.irq is not None:
            self.irq.fire(now)

    def read(self) -> Any:
        """The latest ready value (``None`` before the first answer)."""
        return self.latest


class ActuatorRT:
    """Runtime of an actuator device."""

    def __init__(self, kernel: Kernel, index: int, name: str, model: ActuatorModel, delay: int, inputs: tuple[str, ...] = ()):
        self.kernel = kernel
        self.inputs = inputs  # the plant inputs it drives (commands are checked against them)
        self.env = kernel.env
        self.index = index
        self.name = name
        self.model = model
        self.delay = delay
        self.commands = 0
        self._apply_model = model.apply
        self._rec = kernel.rec_actuations
        self._push = make_push(kernel.env)
        #: commands on their way, (value, command time), in order: the delay is the same for
        #: all, so they are applied in the order given, each by a bare event queued at its time
        self._pending: deque[tuple[Any, int]] = deque()
        self._spare: list[Wake] = []  # processed events, reused

    def command(self, now: int, value: Any) -> None:
        """A task writes ``value``; it is applied after the delay."""
        self.commands += 1
        if self.delay:
            self._pending.append((value, now))
            ev = self._spare.pop() if self._spare else new_wake()
            ev.callbacks = [self._apply]
            self._push(self.env.now + self.delay, ev)
        else:
            self._applied(value, now, now)

    def _apply(self, ev: Wake) -> None:
        self._spare.append(ev)
        value, commanded = self._pending.popleft()
        self._applied(value, commanded, self.env.now)
        self.kernel.flush()

    def _applied(self, value: Any, commanded: int, now: int) -> None:
        self._apply_model(now, value)
        self._rec(self.index, commanded, now)

    def request(self, now: int) -> None:  # a write to an actuator is a command
        self.command(now, None)
