"""The architecture file: validated, immutable models of CPUs, buses, devices, interrupts, tasks,
messages and chains, with units, cross-references and located errors.

``load(path)`` is the front door: it reads the YAML, applies ``--set`` overrides, validates every
field (pydantic 2) and every reference between sections, and raises ``ConfigError`` naming
``file:line: path.to.key`` for each problem found.
"""

from __future__ import annotations

import difflib
import importlib
from collections.abc import Iterable, Sequence
from fractions import Fraction
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    WithJsonSchema,
)

from .errors import ConfigError, Issue
from .units import MAX_DURATION_NS, MAX_SIZE_BITS, duration_ns, parse_quantity
from .yamlio import Lines, display_path, locate, parse_yaml, read_yaml

__all__ = [
    "Architecture",
    "Bus",
    "Chain",
    "Cpu",
    "Device",
    "Interrupt",
    "Message",
    "PlantSpec",
    "Task",
    "apply_overrides",
    "build_plant",
    "load",
    "load_data",
    "plant_quantity",
    "resolve_code",
    "warnings_for",
]

# --------------------------------------------------------------------------- quantities


def _positive(v: int) -> int:
    if v <= 0:
        raise ValueError("must be positive")
    return v


def _non_negative(v: int) -> int:
    if v < 0:
        raise ValueError("must not be negative")
    return v


def _schema(dim: str, example: str) -> WithJsonSchema:
    return WithJsonSchema(
        {
            "anyOf": [{"type": "number"}, {"type": "string", "pattern": r"^\s*[-+]?[0-9.]+([eE][-+]?[0-9]+)?\s*\S*\s*$"}],
            "description": f"a {dim}: a number in SI base units or a string with a unit, e.g. {example}",
        }
    )


def _size_bits(v: object) -> int:
    bits = parse_quantity(v, "size") * 8
    if bits.denominator != 1:
        raise ValueError(f"size {v!r} is not a whole number of bits")
    if abs(bits) > MAX_SIZE_BITS:
        raise ValueError(f"size {v!r} is out of range (at most 2^62 - 1 bits)")
    return int(bits)


def _rate(v: object) -> Fraction:
    r = parse_quantity(v, "rate")
    if r <= 0:
        raise ValueError("must be positive")
    return r


Duration = Annotated[int, BeforeValidator(duration_ns), _schema("duration", "'7 ms'")]
"""A duration, stored as integer nanoseconds."""
PositiveDuration = Annotated[Duration, AfterValidator(_positive)]
NonNegativeDuration = Annotated[Duration, AfterValidator(_non_negative)]
SizeBits = Annotated[int, BeforeValidator(_size_bits), AfterValidator(_non_negative), _schema("size", "'64 B'")]
"""A size, stored as integer bits (``64 B`` -> 512)."""
Rate = Annotated[Fraction, BeforeValidator(_rate), _schema("rate", "'1 Mbit/s'")]
"""A data rate in bit/s, stored exactly."""
Priority = Annotated[int, Field(ge=-(2**62), le=2**62)]
"""A priority (lower is more urgent), within the recorders' 64-bit integers."""

_NAME = r"^[A-Za-z_][A-Za-z0-9_\-]*$"
#: a name that is also a safe file name: no path separator, not empty, no '..', not hidden
_FILE_NAME = r"^[A-Za-z0-9_][A-Za-z0-9_.\-]{0,127}$"


def _file_name(v: str) -> str:
    if ".." in v:
        raise ValueError(f"{v!r} is not a safe folder name: '..' is not allowed")
    return v


FileName = Annotated[
    str,
    Field(pattern=_FILE_NAME, description="a safe folder name: letters, digits, '_', '-' and '.', not starting with '.'"),
    AfterValidator(_file_name),
]


def safe_file_name(text: str, default: str = "model") -> str:
    """``text`` made into a ``FileName`` (the default name of a run from its file's stem)."""
    import re

    out = re.sub(r"[^A-Za-z0-9_.\-]", "_", text).replace("..", "_").lstrip(".")[:128]
    return out or default
Name = Annotated[str, Field(pattern=_NAME, description="an identifier: letters, digits, '_' and '-'")]
CodeRef = Annotated[str, Field(pattern=r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$", description="a Python object as 'module:Name'")]
#: a task's code served by a co-simulation node: ``zenoh://<key>`` (see docs/cosim-protocol.md)
REMOTE_CODE = "zenoh://"
TaskCodeRef = Annotated[
    str,
    Field(
        pattern=r"^([A-Za-z_][\w.]*:[A-Za-z_]\w*|zenoh://[A-Za-z0-9_\-]+(/[A-Za-z0-9_\-]+)*)$",
        description="a Python object as 'module:Name', or remote code as 'zenoh://<key>'",
    ),
]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True, arbitrary_types_allowed=True, allow_inf_nan=False)


# --------------------------------------------------------------------------- hardware


class Cpu(_Model):
    """A processor with its own ready queue (tasks are partitioned)."""

    name: Name
    scheduler: Literal["fixed_priority", "fixed_priority_np", "edf", "round_robin"]
    speed: Annotated[float, Field(ge=1e-6, le=1e6, description="execution times are divided by this factor (1e-6 to 1e6)")] = 1.0
    context_switch: NonNegativeDuration = Field(0, description="charged on every dispatch of a job other than the last one run")
    quantum: PositiveDuration | None = Field(None, description="time slice of round_robin")
    interrupt_nesting: bool = Field(True, description="a more urgent ISR preempts a running ISR")


class Slot(_Model):
    """One slot of a TDMA table: the CPU allowed to transmit, and for how long."""

    owner: str
    length: PositiveDuration


class Bus(_Model):
    """A communication medium between CPUs."""

    name: Name
    kind: Literal["shared", "can", "switched", "tdma"]
    bandwidth: Rate
    overhead: NonNegativeDuration = Field(0, description="per-frame time added to size/bandwidth")
    propagation: NonNegativeDuration = 0
    arbitration: Literal["priority", "fifo"] = "priority"
    frame_payload: SizeBits | None = Field(None, description="shared/tdma: largest payload of one frame (default: whole message)")
    id_format: Literal["standard", "extended"] = "standard"
    slots: tuple[Slot, ...] = ()
    switch_delay: NonNegativeDuration = 0
    loss: Annotated[float, Field(ge=0, lt=1, description="probability that a message is lost")] = 0.0


class Device(_Model):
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


class Interrupt(_Model):
    """An interrupt line: a timer (``period``), or raised by a device or a message delivery."""

    name: Name
    cpu: str
    handler: PositiveDuration
    priority: Priority = Field(0, description="among ISRs of the CPU; lower number is more urgent")
    period: PositiveDuration | None = None
    offset: NonNegativeDuration = 0
    activates: tuple[str, ...] = ()


# --------------------------------------------------------------------------- software


class ExecFixed(_Model):
    distribution: Literal["fixed"]


class ExecUniform(_Model):
    distribution: Literal["uniform"]
    min: PositiveDuration
    max: PositiveDuration


class ExecNormal(_Model):
    distribution: Literal["normal"]
    mean: PositiveDuration
    std: NonNegativeDuration
    min: PositiveDuration = Field(1, description="truncation below (BCET)")
    max: PositiveDuration | None = Field(None, description="truncation above (default: wcet)")


class ExecEmpirical(_Model):
    distribution: Literal["empirical"]
    samples: Annotated[tuple[PositiveDuration, ...], Field(min_length=1)]


class ExecCode(_Model):
    """The task's code returns ``(outputs, execution_time_seconds)``; capped at wcet."""

    distribution: Literal["code"]


ExecutionTime = Annotated[ExecFixed | ExecUniform | ExecNormal | ExecEmpirical | ExecCode, Field(discriminator="distribution")]


class Task(_Model):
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


class Mailbox(_Model):
    kind: Literal["latest", "fifo"] = "latest"
    capacity: Annotated[int, Field(ge=1, le=2**31)] = 1


class Message(_Model):
    """Data sent by a task's job when it writes its outputs, delivered to another task's mailbox."""

    name: Name
    from_: str = Field(alias="from")
    to: str
    bus: str | None = Field(None, description="none: delivered instantly (shared memory)")
    size: SizeBits = 0
    priority: Priority | None = Field(None, description="arbitration priority / CAN identifier; lower wins (default: declaration order)")
    mailbox: Mailbox = Mailbox()
    irq: str | None = Field(None, description="interrupt raised at the receiver on delivery")
    deadline: PositiveDuration | None = Field(None, description="latency the message must meet, from its queuing (analysis verdict)")


class Chain(_Model):
    """A cause-effect chain whose end-to-end latency is measured (data age)."""

    name: Name
    tasks: Annotated[tuple[str, ...], Field(min_length=2)]


class Integrator(_Model):
    """How the plant is integrated between I/O instants (inputs held constant)."""

    method: Literal["rk4", "solve_ivp"] = Field(
        "rk4", description="rk4: fixed-step Runge-Kutta 4 (fast); solve_ivp: scipy's adaptive RK45 (reference)"
    )
    step: PositiveDuration = Field(10_000_000, description="rk4: largest sub-step")
    rtol: Annotated[float, Field(gt=0)] = 1e-9
    atol: Annotated[float, Field(gt=0)] = 1e-9


class PlantSpec(_Model):
    """A continuous plant coupled to the devices, integrated lazily between I/O instants."""

    model: CodeRef
    params: dict[str, Any] = Field(default_factory=dict, description="the model's parameters (its own schema)")
    initial: dict[str, Any] = Field(default_factory=dict, description="the model's initial values (its own schema)")
    sensors: dict[str, dict[str, Any]] = Field(default_factory=dict, description="named sensors: {kind: ..., model-specific keys}")
    integrator: Integrator = Integrator()
    record: PositiveDuration = Field(100_000_000, description="period of timeseries.csv rows")
    metrics: dict[str, Any] = Field(default_factory=dict, description="settings of the model's control metrics")


class Architecture(_Model):
    """A whole architecture file."""

    name: FileName = Field("model", description="names the default output folder out/<name>")
    duration: PositiveDuration
    seed: Annotated[int, Field(ge=0, le=2**63 - 1, description="the run seed: a non-negative integer")] = 0
    cpus: Annotated[tuple[Cpu, ...], Field(min_length=1)]
    buses: tuple[Bus, ...] = ()
    devices: tuple[Device, ...] = ()
    interrupts: tuple[Interrupt, ...] = ()
    tasks: tuple[Task, ...] = ()
    messages: tuple[Message, ...] = ()
    chains: tuple[Chain, ...] = ()
    plant: PlantSpec | None = None
    allow_nonfinite: bool = Field(
        False, description="let NaN and infinite actuator commands and plant states through (default: an error at the instant)"
    )

    def task(self, name: str) -> Task:
        return next(t for t in self.tasks if t.name == name)

    def cpu(self, name: str) -> Cpu:
        return next(c for c in self.cpus if c.name == name)


# --------------------------------------------------------------------------- loading


def resolve_code(ref: str) -> Any:
    """Import ``module:Name``; ``ImportError``/``AttributeError`` with a short message on failure."""
    module_name, _, attr = ref.partition(":")
    module = importlib.import_module(module_name)
    return getattr(module, attr)


def _pydantic_issues(exc: ValidationError, data: Any, lines: Lines) -> list[Issue]:
    issues = []
    errors = exc.errors(include_url=False)
    locs = [tuple(e["loc"]) for e in errors]
    for err in errors:
        loc0 = tuple(err["loc"])
        if err["type"] == "too_short" and any(o[: len(loc0)] == loc0 and o != loc0 for o in locs):
            continue  # a list emptied by its own failing items: the items' errors say it all
        loc = _data_loc(err["loc"], data)
        msg = err["msg"]
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, ") :]
        if err["type"] == "extra_forbidden":
            key = loc[-1]
            parent = _get(data, loc[:-1])
            msg = f"unknown key {key!r}" + _suggest(str(key), _allowed_keys(loc[:-1], data))
            _ = parent
        elif err["type"] == "missing":
            msg = "required key is missing"
        elif err["type"] == "literal_error":
            msg = f"{_short(err.get('input'))} is not allowed; " + msg.replace("Input should be", "expected")
        elif err["type"] == "union_tag_invalid":
            msg = f"unknown distribution {err.get('input')!r}; " + msg.split("expected tags: ")[-1].join(["expected one of ", ""])
        elif err["type"] == "string_pattern_mismatch":
            msg = f"{_short(err.get('input'))} is not a valid " + (
                "'module:Name' reference (or 'zenoh://<key>' for remote task code)"
                if loc and loc[-1] == "code"
                else "folder name (letters, digits, '_', '-', '.'; not empty, no '/', not starting with '.')"
                if loc == ("name",)
                else "name (letters, digits, '_' and '-', starting with a letter or '_')"
            )
        issues.append(locate(lines, data, loc, msg))
    return issues


def _short(v: Any) -> str:
    s = repr(v)
    return s if len(s) < 40 else s[:37] + "..."


def _data_loc(loc: Sequence[str | int], data: Any) -> tuple[str | int, ...]:
    """Pydantic's ``loc`` with the segments that are not in the data (union tags) dropped."""
    out: list[str | int] = []
    node = data
    for seg in loc:
        if isinstance(node, dict) and seg in node:
            out.append(seg)
            node = node[seg]
        elif isinstance(node, list) and isinstance(seg, int) and 0 <= seg < len(node):
            out.append(seg)
            node = node[seg]
        elif isinstance(node, dict) and seg == "from_" and "from" in node:
            out.append("from")
            node = node["from"]
        elif isinstance(node, (dict, list)):
            if isinstance(seg, str) and not seg[:1].isupper() and seg not in _TAGS:
                out.append(seg)  # a missing key: report it under its parent's line
                node = None
        else:
            break
    return tuple(out)


_TAGS = {"fixed", "uniform", "normal", "empirical", "code", "function-after", "function-before"}


def _get(data: Any, path: Sequence[str | int]) -> Any:
    for seg in path:
        data = data[seg]
    return data


_SECTION_MODEL: dict[str, type[_Model]] = {
    "cpus": Cpu,
    "buses": Bus,
    "devices": Device,
    "interrupts": Interrupt,
    "tasks": Task,
    "messages": Message,
    "chains": Chain,
}


def _allowed_keys(path: Sequence[str | int], data: Any) -> list[str]:
    model: type[_Model] | None = Architecture
    for seg in path:
        if isinstance(seg, int):
            continue
        if model is Architecture and seg in _SECTION_MODEL:
            model = _SECTION_MODEL[seg]
        elif model is Task and seg == "execution_time":
            return ["distribution", "min", "max", "mean", "std", "samples"]
        elif model is Message and seg == "mailbox":
            model = Mailbox
        elif model is Bus and seg == "slots":
            model = Slot
        elif model is Architecture and seg == "plant":
            model = PlantSpec
        elif model is PlantSpec and seg == "integrator":
            model = Integrator
        else:
            return []
    assert model is not None
    return [f.alias or n for n, f in model.model_fields.items()]


def _suggest(word: str, choices: Iterable[str]) -> str:
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def apply_overrides(data: Any, lines: Lines, overrides: Sequence[str]) -> None:
    """Apply ``path.to.key=value`` overrides in place; list items are addressed by name or index."""
    for item in overrides:
        if "=" not in item:
            raise ConfigError([Issue("--set", None, item, "expected path.to.key=value")])
        dotted, _, raw = item.partition("=")
        dotted = dotted.strip()
        try:
            value = yaml.safe_load(raw) if raw.strip() else ""
        except yaml.YAMLError:
            value = raw
        path = resolve_path(data, dotted)
        parent = _get(data, path[:-1])
        parent[path[-1]] = value
        lines.overridden.add(path)


def resolve_path(data: Any, dotted: str) -> tuple[str | int, ...]:
    """The data path of a dotted path (``tasks.t1.period`` -> ``('tasks', 0, 'period')``).

    The last key may be absent (it is then added); every container before it must exist.
    """
    parts = [p for p in dotted.split(".")]
    if not dotted or any(not p for p in parts):
        raise ConfigError([Issue("--set", None, dotted, "empty path segment")])
    node = data
    path: list[str | int] = []
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, dict):
            if part not in node and not last:
                raise ConfigError(
                    [
                        Issue(
                            "--set",
                            None,
                            dotted,
                            f"no key {part!r} at {display_path(tuple(path), data) or 'top level'}" + _suggest(part, node),
                        )
                    ]
                )
            path.append(part)
            node = node.get(part)
        elif isinstance(node, list):
            names = [x.get("name") for x in node if isinstance(x, dict)]
            if part in names:
                idx = names.index(part)
            elif part.isdigit() and int(part) < len(node):
                idx = int(part)
            else:
                where = display_path(tuple(path), data)
                raise ConfigError(
                    [Issue("--set", None, dotted, f"no item named {part!r} in {where}" + _suggest(part, [n for n in names if n]))]
                )
            path.append(idx)
            node = node[idx]
        else:
            raise ConfigError([Issue("--set", None, dotted, f"{display_path(tuple(path), data)} is a value, not a section")])
    return tuple(path)


def load(path: str | Path, overrides: Sequence[str] = ()) -> Architecture:
    """Read, override, validate: the one way an architecture file becomes a model."""
    data, lines = read_yaml(path)
    return load_data(data, lines, overrides)


def loads(text: str, name: str = "<string>", overrides: Sequence[str] = ()) -> Architecture:
    """Like ``load`` for YAML text (``name`` appears in error messages)."""
    data, lines = parse_yaml(text, name)
    return load_data(data, lines, overrides)


def load_data(data: Any, lines: Lines, overrides: Sequence[str] = ()) -> Architecture:
    """Validate already-parsed data (``lines`` locates errors)."""
    if not isinstance(data, dict):
        raise ConfigError([Issue(lines.file, lines.line(()), "", "expected a mapping of sections (duration, cpus, tasks, ...)")])
    apply_overrides(data, lines, overrides)
    if "name" not in data:
        stem = Path(lines.file).stem
        data = {"name": safe_file_name(stem) if stem and not stem.startswith("<") else "model", **data}
    try:
        model = Architecture.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_pydantic_issues(exc, data, lines)) from None
    issues = check_references(model, data, lines)
    if issues:
        raise ConfigError(issues)
    return model


# --------------------------------------------------------------------------- cross-references

_SECTIONS = ("cpus", "buses", "devices", "interrupts", "tasks", "messages", "chains")


def check_references(m: Architecture, data: Any, lines: Lines) -> list[Issue]:
    """Every check that needs more than one field: names, references, consistency."""
    issues: list[Issue] = []

    def bad(path: tuple[str | int, ...], msg: str) -> None:
        issues.append(locate(lines, data, path, msg))

    names: dict[str, dict[str, int]] = {}
    for section in _SECTIONS:
        seen: dict[str, int] = {}
        for i, item in enumerate(getattr(m, section)):
            if item.name in seen:
                bad((section, i, "name"), f"duplicate name {item.name!r} (also {section}[{seen[item.name]}])")
            else:
                seen[item.name] = i
        names[section] = seen

    # triggers name an interrupt, a message or a task: those names must not collide
    owner: dict[str, str] = {}
    for section in ("interrupts", "messages", "tasks"):
        for n, i in names[section].items():
            if n in owner:
                bad((section, i, "name"), f"name {n!r} is used by both {owner[n]} and {section}; triggers could not tell them apart")
            owner.setdefault(n, section)

    def ref(path: tuple[str | int, ...], value: str | None, section: str) -> bool:
        if value is None:
            return True
        if value not in names[section]:
            what = section[:-1] if section != "buses" else "bus"
            bad(path, f"no {what} named {value!r}" + _suggest(value, names[section]))
            return False
        return True

    activated: set[str] = set()
    for i, irq in enumerate(m.interrupts):
        ref(("interrupts", i, "cpu"), irq.cpu, "cpus")
        for j, t in enumerate(irq.activates):
            if ref(("interrupts", i, "activates", j), t, "tasks"):
                activated.add(t)
    for i, dev in enumerate(m.devices):
        ref(("devices", i, "irq"), dev.irq, "interrupts")
        if dev.kind == "actuator" and (dev.period is not None or dev.irq is not None or dev.latency):
            key = "period" if dev.period is not None else ("irq" if dev.irq is not None else "latency")
            bad(("devices", i, key), "applies to sensors only")
        if dev.kind == "sensor" and dev.delay:
            bad(("devices", i, "delay"), "applies to actuators only (a sensor's answer time is 'latency')")
        if dev.kind == "sensor" and (dev.inputs or dev.lag or dev.saturation is not None):
            key = "inputs" if dev.inputs else "lag" if dev.lag else "saturation"
            bad(("devices", i, key), "applies to actuators only")
        if dev.kind == "actuator" and dev.sensor is not None:
            bad(("devices", i, "sensor"), "applies to sensors only")

    cpu_of: dict[str, str] = {}
    for i, t in enumerate(m.tasks):
        p = ("tasks", i)
        ref(p + ("cpu",), t.cpu, "cpus")
        cpu_of[t.name] = t.cpu
        if t.period is not None and t.trigger is not None:
            bad(p + ("trigger",), "a task has either a period or a trigger, not both")
        if t.trigger is not None and t.trigger not in owner:
            bad(p + ("trigger",), f"no interrupt, message or task named {t.trigger!r}" + _suggest(t.trigger, owner))
        if t.trigger == t.name:
            bad(p + ("trigger",), "a task cannot be triggered by its own completion")
        if t.period is None and t.trigger is None and t.name not in activated:
            bad(p, "task has no activation: give it a period or a trigger")
        if t.period is None and (t.offset or t.jitter or t.jitter_trace):
            bad(p + ("offset" if t.offset else "jitter" if t.jitter else "jitter_trace",), "applies to periodic tasks only")
        for j, v in enumerate(t.jitter_trace):
            if v > t.jitter:
                bad(p + ("jitter_trace", j), f"exceeds the task's jitter ({t.jitter} ns)")
                break
        et = t.execution_time
        if isinstance(et, ExecUniform):
            if et.min > et.max:
                bad(p + ("execution_time", "min"), "min exceeds max")
            if et.max > t.wcet:
                bad(p + ("execution_time", "max"), "exceeds the task's wcet")
        elif isinstance(et, ExecNormal):
            hi = et.max if et.max is not None else t.wcet
            if hi > t.wcet:
                bad(p + ("execution_time", "max"), "exceeds the task's wcet")
            if et.min > hi:
                bad(p + ("execution_time", "min"), "min exceeds max")
        elif isinstance(et, ExecEmpirical):
            for j, s in enumerate(et.samples):
                if s > t.wcet:
                    bad(p + ("execution_time", "samples", j), "exceeds the task's wcet")
                    break
        elif isinstance(et, ExecCode) and t.code is None:
            bad(p + ("execution_time",), "distribution 'code' needs the task to have code")
        cpu_speed = next((c.speed for c in m.cpus if c.name == t.cpu), 1.0)
        if t.wcet / cpu_speed > MAX_DURATION_NS:
            bad(p + ("wcet",), f"wcet / cpu speed ({cpu_speed:g}) is beyond the clock's range (about 146 years)")
        if t.relative_deadline is None and (t.io == "let" or t.miss_policy != "continue"):
            key = "io" if t.io == "let" else "miss_policy"
            bad(p + (key,), f"{key}={getattr(t, key)!r} needs a deadline")
        if t.code is not None and not t.code.startswith(REMOTE_CODE):
            try:
                obj = resolve_code(t.code)
            except Exception as exc:  # an import of user code can raise anything
                bad(p + ("code",), f"cannot import {t.code!r}: {type(exc).__name__}: {exc}")
            else:
                if isinstance(obj, type):
                    try:
                        obj(**t.params)  # the parameters must suit the code (a trial instance)
                    except Exception as exc:  # user code: anything
                        bad(p + ("params",), f"{t.code} rejects its params: {type(exc).__name__}: {exc}")
                elif not callable(obj):
                    bad(p + ("code",), f"{t.code!r} is neither a class nor a function")
        for key, end, verb in (("reads", "to", "addressed to"), ("writes", "from_", "sent by")):
            for j, ref_name in enumerate(getattr(t, key)):
                msg = next((x for x in m.messages if x.name == ref_name), None)
                if msg is not None:
                    if getattr(msg, end) != t.name:
                        bad(p + (key, j), f"message {ref_name!r} is {verb} {getattr(msg, end)!r}, not this task")
                elif not any(d.name == ref_name for d in m.devices):
                    bad(p + (key, j), f"no device or message named {ref_name!r}")
                elif key == "reads" and any(d.name == ref_name and d.kind == "actuator" for d in m.devices):
                    bad(p + (key, j), f"{ref_name!r} is an actuator: a task writes to it, it cannot read it")

    for i, t in enumerate(m.tasks):  # completion-trigger cycles
        seen_chain = [t.name]
        cur = t
        while cur.trigger is not None and cur.trigger in names["tasks"]:
            nxt = m.tasks[names["tasks"][cur.trigger]]
            if nxt.name in seen_chain:
                if nxt.name == t.name and t.trigger != t.name:
                    bad(("tasks", i, "trigger"), "completion triggers form a cycle: " + " <- ".join(seen_chain + [nxt.name]))
                break
            seen_chain.append(nxt.name)
            cur = nxt

    for c_i, cpu in enumerate(m.cpus):
        on = [(i, t) for i, t in enumerate(m.tasks) if t.cpu == cpu.name]
        if cpu.scheduler == "round_robin" and cpu.quantum is None:
            bad(("cpus", c_i, "scheduler"), "round_robin needs a quantum")
        if cpu.scheduler != "round_robin" and cpu.quantum is not None:
            bad(("cpus", c_i, "quantum"), "applies to round_robin only")
        if cpu.scheduler.startswith("fixed_priority"):
            given = [i for i, t in on if t.priority is not None]
            if given and len(given) != len(on):
                missing = next(i for i, t in on if t.priority is None)
                bad(("tasks", missing), f"give a priority to every task on cpu {cpu.name!r} or to none (deadline monotonic)")

    bus_by = {b.name: b for b in m.buses}
    for i, b in enumerate(m.buses):
        if b.kind == "tdma":
            if not b.slots:
                bad(("buses", i, "kind"), "a tdma bus needs a slot table ('slots')")
            for j, s in enumerate(b.slots):
                ref(("buses", i, "slots", j, "owner"), s.owner, "cpus")
        elif b.slots:
            bad(("buses", i, "slots"), "applies to tdma buses only")
        if b.arbitration != "priority" and b.kind != "shared":
            bad(("buses", i, "arbitration"), "applies to shared buses only")
    can_ids: dict[tuple[str, int], str] = {}
    for i, msg in enumerate(m.messages):
        p = ("messages", i)
        ok_from = ref(p + ("from",), msg.from_, "tasks")
        ok_to = ref(p + ("to",), msg.to, "tasks")
        ref(p + ("bus",), msg.bus, "buses")
        if msg.irq is not None and ref(p + ("irq",), msg.irq, "interrupts") and ok_to:
            irq_cpu = next(x.cpu for x in m.interrupts if x.name == msg.irq)
            if irq_cpu != cpu_of.get(msg.to):
                bad(p + ("irq",), f"interrupt {msg.irq!r} is on cpu {irq_cpu!r}, but the receiver runs on {cpu_of.get(msg.to)!r}")
        bus = bus_by.get(msg.bus) if msg.bus else None
        if bus is not None:
            if msg.size <= 0:
                bad(p + ("size",), "a message on a bus needs a positive size")
            elif (why := _frames_problem(bus, msg.size)) is not None:
                bad(p + ("size",), why)
                continue
            if bus.kind == "can":
                prio = msg.priority if msg.priority is not None else i
                other = can_ids.get((bus.name, prio))
                if other:
                    bad(p + ("priority",), f"CAN identifier {prio} is also used by message {other!r}")
                can_ids[(bus.name, prio)] = msg.name
            if bus.kind == "tdma" and ok_from:
                sender_cpu = cpu_of.get(msg.from_)
                own = [s.length for s in bus.slots if s.owner == sender_cpu]
                if not own:
                    bad(p + ("bus",), f"the sender's cpu {sender_cpu!r} has no slot on tdma bus {bus.name!r}")
                else:
                    from .kernel.bus import frame_bits, frame_time

                    longest = max(frame_time(bus, bits) for bits in frame_bits(bus, msg.size))
                    if longest > max(own):
                        bad(p + ("size",), f"a frame takes longer than the sender's longest slot on {bus.name!r}")
    for i, ch in enumerate(m.chains):
        for j, t in enumerate(ch.tasks):
            ref(("chains", i, "tasks", j), t, "tasks")
        for j in range(1, len(ch.tasks)):
            a, b = ch.tasks[j - 1], ch.tasks[j]
            if a not in names["tasks"] or b not in names["tasks"]:
                continue
            tb = m.tasks[names["tasks"][b]]
            linked = tb.trigger == a or any(x.from_ == a and x.to == b for x in m.messages)
            if not linked:
                bad(("chains", i, "tasks", j), f"{b!r} neither receives a message from {a!r} nor is triggered by it")
    issues.extend(check_plant(m, data, lines))
    return issues


#: the most frames one message may be split into
MAX_FRAMES = 1_000_000


def _frames_problem(bus: Bus, size_bits: int) -> str | None:
    """Why a message of ``size_bits`` cannot be sent on ``bus`` within the clock's range, if so."""
    from .kernel.bus import frame_time

    per = 64 if bus.kind == "can" else (bus.frame_payload or size_bits or 1)
    frames = -(-size_bits // per)
    if frames > MAX_FRAMES:
        return f"needs {frames} frames on bus {bus.name!r} (size / frame payload); at most {MAX_FRAMES:,}"
    total = frames * frame_time(bus, min(per, size_bits))
    if total > MAX_DURATION_NS:
        return (
            f"takes {total / 1e9 / 86400 / 365.25:.3g} years to send on bus {bus.name!r} at {float(bus.bandwidth):g} bit/s: "
            "beyond the clock's range (about 146 years)"
        )
    return None


def plant_quantity(value: Any, dimension: str) -> float:
    """The quantity reader handed to plant models: units as everywhere else, SI floats out
    (``dimension`` ``number``: a plain number)."""
    if dimension == "number":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError("expected a number")
        return float(value)
    v = parse_quantity(value, dimension)
    return float(v) / 1e9 if dimension == "duration" else float(v)


def build_plant(spec: PlantSpec) -> tuple[Any, dict[str, Any]]:
    """Instantiate the plant model and its sensor functions (``ValueError((path), msg)`` on a
    bad parameter, the path relative to ``plant``)."""
    cls = resolve_code(spec.model)
    try:
        model = cls.from_config(spec.params, spec.initial, plant_quantity)
    except ValueError as exc:
        path, msg = exc.args if len(exc.args) == 2 and isinstance(exc.args[0], tuple) else ((), str(exc))
        if not path or path[0] != "initial":
            path = ("params", *path)
        raise ValueError(path, msg) from None
    except Exception as exc:  # the model's own code failed on these parameters: still the user's to fix
        raise ValueError(("params",), f"{spec.model} rejects its parameters: {type(exc).__name__}: {exc}") from None
    sensors = {}
    for name, sspec in spec.sensors.items():
        try:
            sensors[name] = model.sensor(sspec, plant_quantity)
        except ValueError as exc:
            path, msg = exc.args if len(exc.args) == 2 and isinstance(exc.args[0], tuple) else ((), str(exc))
            raise ValueError(("sensors", name, *path), msg) from None
        except Exception as exc:  # the model's own code
            raise ValueError(("sensors", name), f"{spec.model} rejects this sensor: {type(exc).__name__}: {exc}") from None
    return model, sensors


def check_plant(m: Architecture, data: Any, lines: Lines) -> list[Issue]:
    """The plant section against its model, and devices against the plant."""
    issues: list[Issue] = []

    def bad(path: tuple[str | int, ...], msg: str) -> None:
        issues.append(locate(lines, data, path, msg))

    plant_inputs: tuple[str, ...] = ()
    sensors: dict[str, Any] = {}
    if m.plant is not None:
        try:
            cls = resolve_code(m.plant.model)
        except Exception as exc:
            bad(("plant", "model"), f"cannot import {m.plant.model!r}: {type(exc).__name__}: {exc}")
            return issues
        for attr in ("from_config", "derivatives", "initial_state", "STATE", "INPUTS"):
            if not hasattr(cls, attr):
                bad(("plant", "model"), f"{m.plant.model!r} is not a plant model (it has no {attr!r})")
                return issues
        plant_inputs = tuple(cls.INPUTS)
        try:
            _, sensors = build_plant(m.plant)
            if hasattr(cls, "check_metrics") and m.plant.metrics:
                try:
                    cls.check_metrics(m.plant.metrics, plant_quantity)
                except ValueError as exc:
                    path, msg = exc.args if len(exc.args) == 2 and isinstance(exc.args[0], tuple) else ((), str(exc))
                    raise ValueError(("metrics", *path), msg) from None
        except ValueError as exc:
            path, msg = exc.args
            bad(("plant", *path), str(msg))
            return issues
    for i, dev in enumerate(m.devices):
        if dev.sensor is not None:
            if m.plant is None:
                bad(("devices", i, "sensor"), "there is no plant to sense (add a 'plant' section)")
            elif dev.sensor not in sensors:
                bad(("devices", i, "sensor"), f"no plant sensor named {dev.sensor!r}" + _suggest(dev.sensor, sensors))
        for j, inp in enumerate(dev.inputs):
            if m.plant is None:
                bad(("devices", i, "inputs"), "there is no plant to drive (add a 'plant' section)")
                break
            if inp not in plant_inputs:
                bad(("devices", i, "inputs", j), f"the plant has no input {inp!r}; its inputs are {', '.join(plant_inputs)}")
    return issues


def warnings_for(m: Architecture) -> list[str]:
    """Legitimate but suspicious designs (overload is an experiment, not an error)."""
    out = []
    for cpu in m.cpus:
        u = Fraction(0)
        for t in m.tasks:
            if t.cpu == cpu.name and t.period is not None:
                u += Fraction(t.wcet, t.period)
        for irq in m.interrupts:
            if irq.cpu == cpu.name and irq.period is not None:
                u += Fraction(irq.handler, irq.period)
        u /= Fraction(cpu.speed)
        if u > 1:
            out.append(f"cpu {cpu.name!r}: periodic utilisation {float(u):.3f} > 1 (overloaded)")
    for t in m.tasks:
        d = t.relative_deadline
        if d is not None and t.wcet > d:
            out.append(f"task {t.name!r}: wcet exceeds its deadline")
    raised = {d.irq for d in m.devices} | {x.irq for x in m.messages}
    for irq in m.interrupts:
        if irq.period is None and irq.name not in raised:
            out.append(f"interrupt {irq.name!r} is never raised (no period, no device or message raises it)")
    return out
