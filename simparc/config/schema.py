"""The sections of an architecture file (CPUs, buses, devices, interrupts, tasks, messages,
chains, plant) and the ``Architecture`` that holds them: frozen pydantic models, one field per
key. Single-field rules live here; rules between fields and sections live in ``checks``."""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, Discriminator, Field, Tag, create_model, model_validator

from ..policy import BUS_KINDS, SCHEDULERS
from .types import (
    CodeDir,
    CodeRef,
    DurationSamples,
    FileName,
    Model,
    Name,
    NonNegativeDuration,
    PositiveDuration,
    PositiveSizeBits,
    Priority,
    Rate,
    SizeBits,
    TaskCodeRef,
    _anchored_dir,
)

__all__ = [
    "Architecture",
    "Bus",
    "Chain",
    "Cpu",
    "Device",
    "ExecCode",
    "ExecEmpirical",
    "ExecFixed",
    "ExecNormal",
    "ExecUniform",
    "ExecutionTime",
    "Integrator",
    "Interrupt",
    "Mailbox",
    "Memory",
    "Message",
    "PlantSpec",
    "SignalMetric",
    "Slot",
    "Task",
]


#: the value type of each ``policy.Option.kind``
_OPTION_TYPES: Mapping[str, Any] = {
    "duration": NonNegativeDuration,
    "positive_duration": PositiveDuration,
    "count": Annotated[int, Field(ge=1, le=4096)],
    "cores": tuple[Annotated[int, Field(ge=0, le=4095)], ...],
}


def _option_owners(attr: str) -> dict[str, tuple[str, ...]]:
    """Each key the schedulers add (``attr``: ``cpu_options`` or ``task_options``) and the
    schedulers that own it."""
    owners: dict[str, tuple[str, ...]] = {}
    for name, s in SCHEDULERS.items():
        for o in getattr(s, attr):
            owners[o.name] = (*owners.get(o.name, ()), name)
    return owners


def _option_fields(attr: str) -> dict[str, Any]:
    """The pydantic fields of the keys the schedulers add (the first declaration of a key)."""
    fields: dict[str, Any] = {}
    for s in SCHEDULERS.values():
        for o in getattr(s, attr):
            if o.name not in fields:
                typ = _OPTION_TYPES[o.kind]
                fields[o.name] = (typ | None if o.default is None else typ, Field(o.default, description=o.description))
    return fields


def _bus_key_owners() -> dict[str, tuple[str, ...]]:
    """Each bus key some bus kinds read (``BusKind.keys``) and the kinds that read it."""
    owners: dict[str, tuple[str, ...]] = {}
    for kind in BUS_KINDS.values():
        for key in kind.keys:
            owners[key] = (*owners.get(key, ()), kind.name)
    return owners


#: cpu keys added by schedulers -> the schedulers that own them (``simparc.policy``)
CPU_OPTIONS: Mapping[str, tuple[str, ...]] = MappingProxyType(_option_owners("cpu_options"))
#: task keys added by schedulers -> the schedulers that own them
TASK_OPTIONS: Mapping[str, tuple[str, ...]] = MappingProxyType(_option_owners("task_options"))
#: bus keys read by some bus kinds -> the kinds that read them
BUS_OPTIONS: Mapping[str, tuple[str, ...]] = MappingProxyType(_bus_key_owners())


class _CpuFields(Model):
    """A processor: one core with its own ready queue (tasks are partitioned), or ``cores``
    cores sharing one under a global scheduler."""

    name: Name
    scheduler: Literal[tuple(SCHEDULERS)] = Field(  # type: ignore[valid-type]
        description="; ".join(f"{n}: {s.summary}" for n, s in SCHEDULERS.items())
    )
    speed: Annotated[float, Field(ge=1e-6, le=1e6, description="execution times are divided by this factor (1e-6 to 1e6)")] = 1.0
    context_switch: NonNegativeDuration = Field(0, description="charged on every dispatch of a job other than the last one run")
    interrupt_nesting: bool = Field(True, description="a more urgent ISR preempts a running ISR")


#: ``_CpuFields`` plus the keys of the schedulers (quantum, cores, migration, ...)
Cpu = create_model("Cpu", __base__=_CpuFields, __module__=__name__, __doc__=_CpuFields.__doc__, **_option_fields("cpu_options"))


class Slot(Model):
    """One slot of a TDMA table: the CPU allowed to transmit, and for how long."""

    owner: str
    length: PositiveDuration


class Bus(Model):
    """A communication medium between CPUs."""

    name: Name
    kind: Literal[tuple(BUS_KINDS)] = Field(description="; ".join(f"{n}: {k.summary}" for n, k in BUS_KINDS.items()))  # type: ignore[valid-type]
    bandwidth: Rate
    overhead: NonNegativeDuration = Field(0, description="per-frame time added to size/bandwidth")
    propagation: NonNegativeDuration = 0
    arbitration: Literal["priority", "fifo"] = "priority"
    frame_payload: PositiveSizeBits | None = Field(None, description="shared/tdma: largest payload of one frame (default: whole message)")
    id_format: Literal["standard", "extended"] = "standard"
    slots: tuple[Slot, ...] = ()
    switch_delay: NonNegativeDuration = 0
    loss: Annotated[float, Field(ge=0, lt=1, description="probability that a message is lost")] = 0.0
    cpus: tuple[str, ...] | None = Field(None, description="the CPUs attached to the bus (default: every CPU)")


class Memory(Model):
    """Memory shared by CPUs (a dual-port RAM, a VME board): a message between tasks on two of
    its CPUs without a ``bus`` is delivered through it, ``latency`` after it is sent."""

    name: Name
    cpus: Annotated[tuple[str, ...], Field(min_length=2, description="the CPUs that share it")]
    latency: NonNegativeDuration = Field(0, description="from a write to the data readable by the other CPUs")


class Device(Model):
    """A sensor (samples at its period or when a task writes to it) or an actuator."""

    name: Name
    kind: Literal["sensor", "actuator"]
    period: PositiveDuration | None = None
    offset: NonNegativeDuration = 0
    latency: NonNegativeDuration = Field(0, description="sensor: time from sampling to data ready")
    delay: NonNegativeDuration = Field(0, description="actuator: time from command to application")
    irq: str | None = Field(None, description="interrupt raised when a sensor's data is ready")
    sensor: str | None = Field(None, description="sensor: the plant sensor it reads (plant.sensors)")
    inputs: tuple[str, ...] = Field((), description="actuator: the plant inputs it drives, in the order of the commanded values")
    lag: NonNegativeDuration = Field(0, description="actuator: first-order lag time constant")
    saturation: Annotated[float, Field(gt=0)] | None = Field(None, description="actuator: |command| limit, in the inputs' unit")


class Interrupt(Model):
    """An interrupt line: a timer (``period``), or raised by a device or a message delivery."""

    name: Name
    cpu: str
    handler: PositiveDuration
    priority: Priority = Field(0, description="among ISRs of the CPU; lower number is more urgent")
    period: PositiveDuration | None = None
    offset: NonNegativeDuration = 0
    activates: tuple[str, ...] = ()


# --------------------------------------------------------------------------- software


class ExecFixed(Model):
    distribution: Literal["fixed"]


class ExecUniform(Model):
    distribution: Literal["uniform"]
    min: PositiveDuration
    max: PositiveDuration


class ExecNormal(Model):
    distribution: Literal["normal"]
    mean: PositiveDuration
    std: NonNegativeDuration
    min: PositiveDuration = Field(1, description="truncation below (BCET)")
    max: PositiveDuration | None = Field(None, description="truncation above (default: wcet)")


class ExecEmpirical(Model):
    distribution: Literal["empirical"]
    samples: DurationSamples = Field(description="measured execution times: a list, or {file: times.csv, unit: us}")


class ExecCode(Model):
    """The task's code returns ``(outputs, execution_time_seconds)``; capped at wcet."""

    distribution: Literal["code"]


ExecutionTime = Annotated[ExecFixed | ExecUniform | ExecNormal | ExecEmpirical | ExecCode, Field(discriminator="distribution")]


class _TaskFields(Model):
    """A recurring piece of software mapped on one CPU."""

    name: Name
    cpu: str
    period: PositiveDuration | None = None
    offset: NonNegativeDuration = 0
    jitter: NonNegativeDuration = Field(0, description="release jitter: each release delayed by U[0, jitter]")
    jitter_trace: tuple[NonNegativeDuration, ...] = Field(
        (), description="the jitter of successive releases instead of random draws (the last value repeats); each at most jitter"
    )
    trigger: str | None = Field(None, description="an interrupt, a message or a task whose completion releases a job")
    deadline: PositiveDuration | None = Field(None, description="relative deadline (default: the period)")
    priority: Priority | None = Field(None, description="lower number is more urgent (default: deadline monotonic)")
    wcet: PositiveDuration
    execution_time: ExecutionTime | None = None
    miss_policy: Literal["continue", "abort", "skip_next"] = "continue"
    io: Literal["implicit", "let"] = Field(
        "implicit", description="implicit: read at start, write at completion; let: read at release, write at deadline"
    )
    code: TaskCodeRef | None = None
    params: dict[str, Any] = Field(default_factory=dict)
    reads: tuple[str, ...] = ()
    writes: tuple[str, ...] = ()

    @property
    def relative_deadline(self) -> int | None:
        """The deadline in ns: explicit, else the period, else none."""
        return self.deadline if self.deadline is not None else self.period


#: ``_TaskFields`` plus the task keys of the schedulers (affinity, ...)
Task = create_model("Task", __base__=_TaskFields, __module__=__name__, __doc__=_TaskFields.__doc__, **_option_fields("task_options"))


class Mailbox(Model):
    kind: Literal["latest", "fifo"] = "latest"
    capacity: Annotated[int, Field(ge=1, le=2**31)] = 1


class Message(Model):
    """Data sent by a task's job when it writes its outputs, delivered to another task's mailbox."""

    name: Name
    from_: str = Field(alias="from")
    to: str
    bus: str | None = Field(
        None, description="none: on one CPU, delivered at once; between CPUs, through a memory they share (its latency)"
    )
    size: SizeBits = 0
    priority: Priority | None = Field(None, description="arbitration priority / CAN identifier; lower wins (default: declaration order)")
    mailbox: Mailbox = Mailbox()
    irq: str | None = Field(None, description="interrupt raised at the receiver on delivery")
    deadline: PositiveDuration | None = Field(None, description="latency the message must meet, from its queuing (analysis verdict)")


class Chain(Model):
    """A cause-effect chain whose end-to-end latency is measured (data age)."""

    name: Name
    tasks: Annotated[tuple[str, ...], Field(min_length=2)]


class Integrator(Model):
    """How the plant is integrated between I/O instants (inputs held constant)."""

    method: Literal["rk4", "solve_ivp"] = Field(
        "rk4", description="rk4: fixed-step Runge-Kutta 4 (fast); solve_ivp: scipy's adaptive RK45 (reference)"
    )
    step: PositiveDuration = Field(10_000_000, description="rk4: largest sub-step")
    rtol: Annotated[float, Field(gt=0)] = 1e-9
    atol: Annotated[float, Field(gt=0)] = 1e-9


class SignalMetric(Model):
    """Control metrics of one recorded signal (``simparc.signal_metrics``): step figures as
    python-control's ``step_info`` defines them and the error integrals, or (``tracking``) the
    integrals, rms and max of the error to a reference signal."""

    signal: Annotated[
        str, Field(min_length=1, max_length=200, description="a timeseries.csv column: a state, an input, a sensor, a task signal")
    ]
    kind: Literal["step", "tracking"] = "step"
    reference: float | Annotated[str, Field(min_length=1, max_length=200)] | None = Field(
        None, description="the value to reach (the signal's SI unit; required for a step), or another recorded signal (tracking; default 0)"
    )
    start: NonNegativeDuration = Field(0, description="the step instant: metrics count from it")
    settling: Annotated[float, Field(gt=0, lt=1, description="settling band, a fraction of the step (python-control: 0.02)")] = 0.02
    rise: tuple[Annotated[float, Field(ge=0, le=1)], Annotated[float, Field(ge=0, le=1)]] = Field(
        (0.1, 0.9), description="rise-time limits, fractions of the step"
    )
    name: Name | None = Field(None, description="the metrics' name in the summary (default: the signal)")

    @model_validator(mode="before")
    @classmethod
    def _no_bool(cls, data: Any) -> Any:
        if isinstance(data, dict) and isinstance(data.get("reference"), bool):
            raise ValueError("reference: expected a number or a signal name, not a boolean")
        return data

    @model_validator(mode="after")
    def _rise_order(self) -> SignalMetric:
        if self.rise[0] >= self.rise[1]:
            raise ValueError("rise: the lower limit must be below the upper one")
        if self.kind == "step" and self.reference is None:
            raise ValueError("reference: a step needs the value it goes to")
        if self.kind == "step" and isinstance(self.reference, str):
            raise ValueError(
                f"reference: a step goes to a number in the signal's SI unit, not {self.reference!r} (a signal reference is for kind: tracking)"
            )
        if self.reference is None:
            object.__setattr__(self, "reference", 0.0)
        return self


#: an FMU file (relative: to the architecture file's folder)
FmuFile = Annotated[str, Field(min_length=1, max_length=4096), AfterValidator(_anchored_dir)]
#: the ``model`` of an FMU plant (``simparc.fmu.FMU_MODEL``)
FMU_MODEL = "simparc.fmu:FMUPlant"


class PlantSpec(Model):
    """A continuous plant coupled to the devices, integrated lazily between I/O instants."""

    model: CodeRef = Field(description="the model class, 'module:Name' or 'path/to/file.py:Name' (not with fmu)")
    fmu: FmuFile | None = Field(None, description="an FMU (FMI 2.0 or 3.0) as the plant: its .fmu file (simparc[fmu])")
    interface: Literal["co-simulation", "model-exchange"] | None = Field(
        None, description="fmu: the interface used (default: co-simulation when the FMU has it)"
    )
    inputs: dict[str, str] | tuple[str, ...] | None = Field(
        None, description="fmu: plant input name -> FMU input, or a list of FMU inputs (default: its real inputs)"
    )
    outputs: dict[str, str] | tuple[str, ...] | None = Field(
        None, description="fmu: recorded name -> FMU variable, or a list of FMU variables (default: its real outputs)"
    )
    parameters: dict[str, Any] = Field(default_factory=dict, description="fmu: FMU parameter -> value (a unit is converted to the FMU's)")
    params: dict[str, Any] = Field(default_factory=dict, description="the model's parameters (its own schema)")
    initial: dict[str, Any] = Field(default_factory=dict, description="the model's initial values (its own schema)")
    sensors: dict[str, dict[str, Any]] = Field(default_factory=dict, description="named sensors: {kind: ..., model-specific keys}")
    integrator: Integrator = Integrator()
    record: PositiveDuration = Field(100_000_000, description="period of timeseries.csv rows")
    plot: tuple[Annotated[str, Field(min_length=1, max_length=200)], ...] = Field(
        (), description="the signals of signals.png (default: every state and input)"
    )
    metrics: Annotated[
        Annotated[dict[str, Any], Tag("Mapping")] | Annotated[tuple[SignalMetric, ...], Tag("List")],
        Discriminator(lambda v: "List" if isinstance(v, (list, tuple)) else "Mapping"),
    ] = Field(
        default_factory=dict,
        description="settings of the model's control metrics (a mapping), or metrics of named signals (a list; in a mapping: its 'signals' key)",
    )

    @model_validator(mode="before")
    @classmethod
    def _fmu_model(cls, data: Any) -> Any:
        """An FMU plant's model is the FMU adapter (``config.check_plant`` refuses both keys)."""
        if isinstance(data, dict) and data.get("fmu") is not None and "model" not in data:
            return {**data, "model": FMU_MODEL}
        return data

    @property
    def model_metrics(self) -> dict[str, Any]:
        """The settings of the model's own metrics (the mapping form, without ``signals``)."""
        return {k: v for k, v in self.metrics.items() if k != "signals"} if isinstance(self.metrics, dict) else {}

    @property
    def signal_metrics(self) -> tuple[SignalMetric, ...]:
        """The metrics of named signals (the list form, or the mapping's ``signals``; validated
        when the file is loaded)."""
        if isinstance(self.metrics, tuple):
            return self.metrics
        return tuple(SignalMetric.model_validate(x) for x in self.metrics.get("signals") or ())


class Architecture(Model):
    """A whole architecture file."""

    name: FileName = Field("model", description="names the default output folder out/<name>")
    duration: PositiveDuration
    seed: Annotated[int, Field(ge=0, le=2**63 - 1, description="the run seed: a non-negative integer")] = 0
    cpus: Annotated[tuple[Cpu, ...], Field(min_length=1)]
    buses: tuple[Bus, ...] = ()
    memory: tuple[Memory, ...] = Field((), description="memories shared by CPUs (bus-less messages between them)")
    devices: tuple[Device, ...] = ()
    interrupts: tuple[Interrupt, ...] = ()
    tasks: tuple[Task, ...] = ()
    messages: tuple[Message, ...] = ()
    chains: tuple[Chain, ...] = ()
    plant: PlantSpec | None = None
    python_path: tuple[CodeDir, ...] = Field(
        (), description="folders searched first for the run's code (relative: to the architecture file's folder)"
    )
    allow_nonfinite: bool = Field(
        False, description="let NaN and infinite actuator commands and plant states through (default: an error at the instant)"
    )

    def task(self, name: str) -> Task:
        """The first task named ``name`` (``StopIteration`` if there is none)."""
        return next(t for t in self.tasks if t.name == name)

    def cpu(self, name: str) -> Cpu:
        """The first CPU named ``name`` (``StopIteration`` if there is none)."""
        return next(c for c in self.cpus if c.name == name)
