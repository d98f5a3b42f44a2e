"""The simulator: builds the runtime components of an ``Architecture`` from its wiring and runs
them on SimPy.

The components live each in its module: ``cpu.py`` / ``multicore.py`` (dispatchers),
``task.py`` (``TaskRT``, ``Job``), ``interrupt.py`` (``IrqRT``, ``Isr``), ``message.py``
(``MessageRT``, ``Mailbox``, ``Transmission``), ``bus.py``, ``device.py``, ``plantrt.py``; they
share a ``context.KernelContext`` (clock, end, recorders, same-instant decisions), not the
``Simulator``. Only ``clock.py`` touches SimPy's internals.

Order of events at one instant (deterministic): every state change at time t (releases,
completions, interrupts, deliveries, in the order they were scheduled) happens before any
dispatch decision at t; the CPUs and bus ports that changed then decide, in the order they
changed. Nothing is released, raised or sampled at or after ``duration``; a job that completes
exactly at ``duration`` is finished.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
import simpy

from ..collector import paused, quiet_run
from ..config import Architecture, CodeLoader, model_loader, resolve_code
from ..errors import PeerError, RunError, SimparcError
from ..policy import SCHEDULERS
from ..wiring import wiring
from .bus import BusRT
from .context import KernelContext
from .cpu import CpuRT
from .device import ActuatorModel, ActuatorRT, FixedLatencySensor, NullActuator, SensorModel, SensorRT
from .exectime import scale
from .interrupt import IrqRT, Isr
from .message import Mailbox, MessageRT, Transmission
from .multicore import MultiCoreRT
from .record import NO_DEADLINE
from .streams import stream
from .tally import JobTally
from .task import Job, TaskRT

if TYPE_CHECKING:
    from ..plant_contracts import PlantHost

__all__ = [
    "NO_DEADLINE",
    "IrqRT",
    "Isr",
    "Job",
    "Mailbox",
    "MessageRT",
    "Readings",
    "SignalError",
    "Signals",
    "SimulationError",
    "Simulator",
    "TaskRT",
    "Transmission",
    "instantiate",
    "priority_ranks",
]


class SimulationError(SimparcError):
    """The architecture cannot be simulated as given (remote code without a co-simulation,
    task code whose constructor fails); nothing has run yet."""


def priority_ranks(model: Architecture) -> dict[str, int]:
    """Each task's fixed priority: explicit, or deadline monotonic (deadline, period, order)
    (``simparc.wiring.TaskWiring.rank``)."""
    return wiring(model).ranks


class Simulator:
    """One run of an architecture: ``Simulator(model).run() -> Result``."""

    def __init__(
        self,
        model: Architecture,
        seed: int | None = None,
        sensors: Mapping[str, SensorModel] | None = None,
        actuators: Mapping[str, ActuatorModel] | None = None,
        end: int | None = None,
        plant: Callable[[Any, Architecture, int, int], PlantHost] | None = None,
        codes: Mapping[str, Callable[..., Any]] | None = None,
        record: str = "all",
        max_bytes: int | None = None,
    ):
        """``plant`` builds the plant host (default: in-process, ``build_plant_rt``) from
        (env, model, seed, end); ``codes`` replaces tasks' code by name (remote code);
        ``record`` is what the run keeps: ``"all"``, ``"jobs"`` (no execution slices) or
        ``"none"`` (no slices and no job rows: the summary's per-task figures are totalled
        during the run; see ``context.KernelContext``); with ``max_bytes``, a plant's rows
        that turn out wider than estimated stop the run (``budget.MemoryBudgetError``) when the
        estimate with their width is more."""
        self.model = model
        self._plant_factory = plant
        self._codes = dict(codes or {})
        #: (reason, virtual time, kind) when the run stopped early: a co-simulation peer failed
        #: (kind "peer"), the task code broke its contract ("task") or the plant failed ("plant")
        self.incomplete: tuple[str, int, str] | None = None
        self.seed = model.seed if seed is None else seed
        self.env = simpy.Environment()
        self.end = model.duration if end is None else end
        self.chains = bool(model.chains)
        #: what the components share (clock, end, recorders, same-instant decisions)
        self.kernel = k = KernelContext(self.env, self.end, self.seed, self.chains, record)
        self.record = record
        self.slice_tally = k.slice_tally
        # the recording tables, read by ``Result.from_simulator``
        self.jobs = k.jobs
        self.segments = k.segments
        self.isrs = k.isrs
        self.messages = k.messages
        self.bus_frames = k.bus_frames
        self.samples = k.samples
        self.actuations = k.actuations
        self.chain_log = k.chain_log
        self._max_bytes = max_bytes
        with paused():  # the components: millions of objects for 20,000 tasks
            self._build(sensors or {}, actuators or {})
        if record == "none":
            k.job_tally = JobTally([t.rel_deadline for t in self.tasks])
        self.job_tally = k.job_tally

    # -------------------------------------------------------------- building

    def _build(self, sensors: Mapping[str, SensorModel], actuators: Mapping[str, ActuatorModel]) -> None:
        m = self.model
        k = self.kernel
        w = self.wiring = wiring(m)
        self.cpus = [
            MultiCoreRT(k, i, c.name, c.scheduler, c.context_switch, c.cores, c.migration)
            if SCHEDULERS[c.scheduler].runtime == "global"
            else CpuRT(k, i, c.name, c.scheduler, c.context_switch, c.quantum, c.interrupt_nesting)
            for i, c in enumerate(m.cpus)
        ]
        cpu_by = {c.name: c for c in self.cpus}
        speed = {c.name: c.speed for c in m.cpus}
        ranks = w.ranks
        self.tasks = [TaskRT(k, i, t, cpu_by[t.cpu], ranks[t.name], speed[t.cpu], m.allow_nonfinite) for i, t in enumerate(m.tasks)]
        task_by = {t.name: t for t in self.tasks}
        self.irqs = [
            IrqRT(k, i, q.name, cpu_by[q.cpu], scale(q.handler, speed[q.cpu]), q.priority, q.period, q.offset)
            for i, q in enumerate(m.interrupts)
        ]
        irq_by = {q.name: q for q in self.irqs}
        for c in self.cpus:
            c.irq_lines = self.irqs
        cpu_names = [c.name for c in m.cpus]
        self.buses = [BusRT(k, i, b, cpu_names) for i, b in enumerate(m.buses)]
        bus_by = {b.name: b for b in self.buses}
        self.plant: PlantHost | None = None
        if m.plant is not None:
            from .plantrt import DeviceActuator, DeviceSensor, PlantRT, PlantSensor, build_plant_rt

            factory = self._plant_factory or build_plant_rt
            self.plant = host = factory(self.env, m, self.seed, self.end)
            if self._max_bytes is not None and hasattr(host, "on_wider"):
                from ..budget import width_check

                host.on_wider = width_check(m, self.kernel.record, self._max_bytes)
            # an in-process plant is reached directly; any other host through its interface
            local = type(host) is PlantRT
            sensors = dict(sensors)
            actuators = dict(actuators)
            for d in m.devices:
                if d.sensor is not None and d.name not in sensors:
                    sensors[d.name] = PlantSensor(host, d.name) if local and d.name in host.sensors else DeviceSensor(host, d.name)
                if d.inputs and d.name not in actuators:
                    direct = host.actuators.get(d.name) if local else None
                    actuators[d.name] = direct if direct is not None else DeviceActuator(host, d.name)
        self.devices: list[SensorRT | ActuatorRT] = []
        for i, d in enumerate(m.devices):
            if d.kind == "sensor":
                plant_model = sensors.get(d.name)
                model = plant_model or FixedLatencySensor(d.latency)
                # a plant sensor's answer time comes from the plant; the device's own latency
                # (its electronics, a conversion) comes after it
                extra = d.latency if plant_model is not None else 0
                self.devices.append(SensorRT(k, i, d.name, model, d.period, d.offset, irq_by.get(d.irq) if d.irq else None, extra))
            else:
                self.devices.append(ActuatorRT(k, i, d.name, actuators.get(d.name) or NullActuator(), d.delay, d.inputs))
        dev_by = {d.name: d for d in self.devices}
        self.msgs: list[MessageRT] = []
        for x, xw in zip(m.messages, w.messages):
            rt = MessageRT(
                k,
                xw.index,
                x.name,
                task_by[xw.sender],
                task_by[xw.receiver],
                bus_by[xw.bus] if xw.bus else None,
                x.size,
                xw.priority,
                Mailbox(x.mailbox.kind, x.mailbox.capacity),
            )
            rt.latency = xw.latency
            if xw.irq:
                rt.irq = irq_by[xw.irq]
            rt.triggers = [task_by[n] for n in xw.triggers]
            if rt.bus is not None and rt.bus.model.loss:
                rt.loss = rt.bus.model.loss
                rt.rng = stream(self.seed, "loss", x.name)
            self.msgs.append(rt)
        msg_by = {x.name: x for x in self.msgs}
        for q, qw in zip(self.irqs, w.interrupts):
            q.activates.extend(task_by[n] for n in qw.activates)
        loader = model_loader(m)
        for t, tm, tw in zip(self.tasks, m.tasks, w.tasks):
            if tm.name in self._codes:
                t.code = self._codes[tm.name]
            elif tm.code is not None:
                if tm.code.startswith("zenoh://"):
                    raise SimulationError(f"task {tm.name!r}: its code is remote ({tm.code}): run with --cosim zenoh")
                try:
                    t.code = instantiate(tm.code, tm.params, loader)
                except Exception as exc:  # the user's constructor: anything
                    raise SimulationError(f"task {tm.name!r}: {tm.code} could not be created: {type(exc).__name__}: {exc}") from None
            t.followers = [task_by[n] for n in tw.followers]
            t.in_msgs = [msg_by[n] for n in tw.in_messages]
            t.out_msgs = [msg_by[n] for n in tw.out_messages]
            t.in_devs = [dev_by[n] for n in tw.in_devices]  # type: ignore[misc]
            t.out_devs = [dev_by[n] for n in tw.out_devices]
            t.out_names = list(tw.outputs)
            t.out_inputs = list(tw.output_inputs)
        for ci, ch in enumerate(m.chains):
            head = task_by[ch.tasks[0]]
            head.chain_head = True
            task_by[ch.tasks[-1]].chain_ends.append((ci, head.index))
        if self.plant is not None:
            self._probe_sensors: list[SensorRT] = [dev_by[n] for n in w.probe_sensors]  # type: ignore[misc]
            self._probe_tasks = [task_by[n] for n in w.probe_tasks]
            self._probe_signals = [(t, Signals(t.name)) for t in self._probe_tasks]
            self._readings = Readings()
            self.plant.probes.append(self._probe)
        # a task whose returned signals are recorded publishes them at completion, outputs or not
        probed = {id(t) for t in self._probe_tasks} if self.plant is not None else set()
        for t in self.tasks:
            t.needs_read = t.code is not None or bool(t.in_msgs) or self.chains
            t.has_outputs = bool(t.out_msgs or t.out_devs or t.followers or t.chain_ends or id(t) in probed)
            t.after_done = t.special or t.has_outputs
            t.read_at_start = t.needs_read and not t.let
            if t.policy == "abort":
                t.cpu.aborts = True
            t.prepare()
        self._plain_cpus()

    def _plain_cpus(self) -> None:
        """Put on their fused loop (``CpuRT.use_plain``) the CPUs that only their own calendar
        gives work: no interrupt line, a keyed ready heap, and only periodic tasks that no other
        component releases and that read, run and publish nothing (no code, inputs, outputs,
        chains, LET or miss policy)."""
        released = {id(t) for q in self.irqs for t in q.activates}
        released |= {id(t) for x in self.msgs for t in x.triggers}
        released |= {id(f) for t in self.tasks for f in t.followers}
        busy = {id(q.cpu) for q in self.irqs}
        tasks_of: dict[int, list[Any]] = {}
        for t in self.tasks:
            tasks_of.setdefault(id(t.cpu), []).append(t)
        for c in self.cpus:
            if type(c) is not CpuRT or c.policy.runtime != "heap" or c.policy.key not in ("priority", "deadline") or id(c) in busy:
                continue
            mine = tasks_of.get(id(c), [])
            if all(
                t.period is not None and id(t) not in released and not (t.special or t.after_done or t.needs_read or t.sampler.from_code)
                for t in mine
            ):
                c.use_plain()

    def _probe(self) -> dict[str, Any]:
        """Signals recorded beside the plant state: sensor readings and task outputs."""
        out: dict[str, Any] = {}
        try:
            for d in self._probe_sensors:
                self._readings.flatten(d.name, d.latest, out)
        except SignalError as exc:
            raise RunError(self.kernel.env.now, str(exc)) from None
        for t, signals in self._probe_signals:
            if t.code is not None and isinstance(t.last_outputs, dict):
                try:
                    signals.flatten(t.last_outputs, out)
                except SignalError as exc:
                    raise RunError(self.kernel.env.now, f"task {t.name!r}: {exc}") from None
        return out

    # -------------------------------------------------------------- running

    def run(self, progress: Callable[[float], None] | None = None, chunks: int = 100) -> Any:
        """Simulate ``[0, duration)`` in ``chunks`` steps; ``progress(fraction)`` is called
        after each."""
        from ..result import Result

        # the model's objects are kept out of the collections from the first releases to the
        # assembled result (a collection of them in between costs up to seconds)
        with quiet_run():
            for t in self.tasks:
                t.start()
            for q in self.irqs:
                q.start()
            for d in self.devices:
                if isinstance(d, SensorRT):
                    d.start()
            for c in self.cpus:
                c.arm()
            if self.plant is not None:
                self.plant.start_recording()
            env = self.env
            stop = self.end + 1  # completions at exactly `end` are processed
            # in chunks, the tables compacted after each one (their buffers stay small); the
            # boundaries change nothing: nothing happens between two events, chunked or not
            step = max(1, stop // chunks)
            at = 0
            try:
                while at < stop:
                    at = min(stop, at + step)
                    env.run(until=at)
                    if progress is not None:
                        progress(at / stop)
                    self.kernel.compact()
                if self.plant is not None:  # the last stretch to the end: a failure there is the run's too
                    self.plant.advance(self.end)
            except (PeerError, RunError) as exc:
                # what was simulated up to the failure is kept, and marked incomplete: at the
                # fault's own instant (a remote plant's may precede the kernel's, which ran on
                # without needing the plant), the kernel's tables up to where it stopped
                now = min(env.now, self.end)
                at = min(exc.t_ns, now) if isinstance(exc, RunError) else now
                self.incomplete = (str(exc), at, exc.kind if isinstance(exc, RunError) else "peer")
                self.end = now
            unfinished: list[Job] = []
            for c in self.cpus:
                unfinished.extend(c.close(self.end))
            self.kernel.compact()  # the slices cut by the end, into their table or tally
            return Result.from_simulator(self, unfinished)


def signal_value(v: Any) -> float | None:
    """A recorded signal's value: a real number (Python's or numpy's; a bool is 0.0 or 1.0) as a
    float, else None (not a signal). An integer too large for a float is an ``OverflowError``."""
    if type(v) is float:
        return v
    if isinstance(v, numbers.Real):
        return float(v)
    return None


def _signal_list(v: Any) -> list[float] | None:
    """A non-empty list, tuple or one-dimensional numpy array of real numbers (no bools) as
    floats, else None."""
    if isinstance(v, np.ndarray):
        if v.ndim != 1 or v.dtype.kind not in "iuf" or not v.size:
            return None
        return [float(x) for x in v.tolist()]
    if not isinstance(v, (list, tuple)) or not v:
        return None
    for x in v:
        if type(x) is not float and (isinstance(x, bool) or not isinstance(x, numbers.Real)):
            return None
    return [float(x) for x in v]


class SignalError(ValueError):
    """A task's signal that cannot be recorded: a number too large for a float, or two entries
    recorded as one column."""


class Signals:
    """``flatten(outputs, out)`` for one task: its numeric outputs as ``task.key`` and
    ``task.key[i]`` columns (a number, or a list, tuple or 1-D array of numbers; anything else is
    not recorded), the column names made once per key (and per length of a list), not once per
    recorded row. An integer too large for a float, or two entries recorded as one column (``e[0]``
    beside a list ``e``, in one job or two), is a ``SignalError`` naming the keys."""

    __slots__ = ("_lists", "_names", "_owners", "prefix")

    def __init__(self, prefix: str):
        self.prefix = prefix
        self._names: dict[str, str] = {}
        self._lists: dict[tuple[str, int], tuple[str, ...]] = {}
        self._owners: dict[str, str] = {}  # column -> what it records (checked once per column)

    def _claim(self, names: tuple[str, ...], what: list[str]) -> None:
        """Each column records one thing: ``e[0]`` returned beside a list ``e`` would be two."""
        for name, w in zip(names, what):
            other = self._owners.setdefault(name, w)
            if other != w:
                raise SignalError(f"{other} and {w} would both be recorded as the column {name!r}: rename one")

    def flatten(self, outputs: dict[str, Any], out: dict[str, Any]) -> None:
        """Add the numeric entries of ``outputs`` to ``out``."""
        for k, v in outputs.items():
            try:
                x = signal_value(v)
                values = _signal_list(v) if x is None else None
            except OverflowError:
                raise SignalError(f"its output {k!r} is a number too large for a float (a recorded signal must fit one)") from None
            if x is not None:
                name = self._names.get(k)
                if name is None:
                    name = f"{self.prefix}.{k}" if self.prefix else k
                    self._claim((name,), [f"its output {k!r}"])
                    self._names[k] = name
                out[name] = x
            elif values is not None:
                names = self._lists.get((k, len(values)))
                if names is None:
                    base = f"{self.prefix}.{k}" if self.prefix else k
                    names = tuple(f"{base}[{i}]" for i in range(len(values)))
                    self._claim(names, [f"element {i} of its output {k!r}" for i in range(len(values))])
                    self._lists[k, len(values)] = names
                for name, x in zip(names, values):
                    out[name] = x


class Readings:
    """``flatten(sensor, value, out)``: a sensor's reading as timeseries columns, as a task's
    signals are: a number as the sensor's name (NaN before its first reading), a list of numbers
    as ``name[i]``, a dict as ``name.key`` (and ``name.key[i]``); anything else is not recorded.
    A number too large for a float, or two entries as one column, is a ``SignalError``."""

    __slots__ = ("_dicts", "_plain")

    def __init__(self) -> None:
        self._plain = Signals("")
        self._dicts: dict[str, Signals] = {}

    def flatten(self, sensor: str, value: Any, out: dict[str, Any]) -> None:
        if value is None:
            out[sensor] = math.nan
            return
        try:
            if isinstance(value, dict):
                signals = self._dicts.get(sensor)
                if signals is None:
                    signals = self._dicts[sensor] = Signals(sensor)
                signals.flatten(value, out)
            else:
                self._plain.flatten({sensor: value}, out)
        except SignalError as exc:
            raise SignalError(f"sensor {sensor!r} answered a value that cannot be recorded: {exc}") from None


def instantiate(ref: str, params: Mapping[str, Any], loader: CodeLoader | None = None) -> Callable[..., Any]:
    """Task code: a class (instantiated with ``params``; its ``step`` or the instance is called)
    or a function ``f(t, inputs)``; ``loader`` imports it (``config.model_loader(model)``)."""
    obj = resolve_code(ref) if loader is None else loader.resolve(ref)
    if isinstance(obj, type):
        inst = obj(**params)
        return inst.step if hasattr(inst, "step") else inst
    if params:
        return lambda t, inputs: obj(t, inputs, **params)
    return obj
