"""The continuous plant: reading its quantities, instantiating the model and its sensors, and
checking the ``plant`` section and the devices coupled to it."""

from __future__ import annotations

from typing import Any

from pydantic import ValidationError

from ..errors import Issue
from ..units import DIMENSIONS, parse_quantity
from ..yamlio import Lines, locate
from .code import CodeLoader, model_loader, resolve_code
from .issues import suggest
from .schema import FMU_MODEL, Architecture, PlantSpec, SignalMetric

__all__ = ["build_plant", "check_plant", "plant_quantity"]


#: the most timeseries rows a run may record (duration / plant.record)
MAX_ROWS = 20_000_000


def plant_quantity(value: Any, dimension: str) -> float:
    """The quantity reader handed to plant models: units as everywhere else, SI floats out
    (``dimension`` ``number``: a plain number)."""
    if dimension not in DIMENSIONS and dimension != "number":
        kinds = ", ".join(dict.fromkeys(["number", *DIMENSIONS]))
        raise ValueError(f"unknown quantity kind {dimension!r} (the model asks for it; one of: {kinds})")
    if dimension == "number":
        if isinstance(value, str):  # YAML 1.1 reads 1e-3 (no dot) as a string
            v = parse_quantity(value, "number")
            return float(v)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError("expected a number")
        return float(value)
    v = parse_quantity(value, dimension)
    return float(v) / 1e9 if dimension == "duration" else float(v)


def _string_numbers(params: Any) -> str:
    """A hint naming the top-level parameters written as numbers that YAML read as strings
    (``1e-3`` without a dot is text in YAML 1.1), for a model that failed on them; else ''."""
    keys = []
    for k, v in params.items() if isinstance(params, dict) else ():
        if isinstance(v, str):
            try:
                float(v)
            except ValueError:
                continue
            keys.append(f"{k}: {v!r}")
    if not keys:
        return ""
    return f" (YAML read {', '.join(keys)} as text, not a number: write it with a dot, such as 1.0e-3, or read it with the quantity reader)"


def _trial(model: Any, ref: str, params: Any) -> None:
    """The model's state and derivatives have one value per ``STATE`` name, at the initial state
    with zero inputs (``ValueError(("model",), ...)`` otherwise; a failure names the ``params``
    YAML read as text)."""
    n = len(model.STATE)
    try:
        x0 = list(model.initial_state())
    except Exception as exc:  # the model's code
        raise ValueError(("model",), f"{ref}: initial_state() raised {type(exc).__name__}: {exc}{_string_numbers(params)}") from None
    if len(x0) != n:
        raise ValueError(("model",), f"{ref}: initial_state() gives {len(x0)} values for the {n} states {', '.join(model.STATE)}")
    try:
        dx = list(model.derivatives(0.0, x0, [0.0] * len(model.INPUTS)))
    except Exception as exc:  # the model's code
        raise ValueError(
            ("model",),
            f"{ref}: derivatives(t, s, u) raised {type(exc).__name__}: {exc} at the initial state, inputs 0{_string_numbers(params)}",
        ) from None
    if len(dx) != n:
        raise ValueError(("model",), f"{ref}: derivatives(t, s, u) gives {len(dx)} values for the {n} states {', '.join(model.STATE)}")


def build_plant(spec: PlantSpec, loader: CodeLoader | None = None) -> tuple[Any, dict[str, Any]]:
    """Instantiate the plant model and its sensor functions (``ValueError((path), msg)`` on a
    bad parameter, the path relative to ``plant``); ``loader`` imports its code (``model_loader(model)``)."""
    if spec.fmu is not None:
        return _build_fmu_plant(spec)
    cls = resolve_code(spec.model) if loader is None else loader.resolve(spec.model)

    def quantity(value: Any, dimension: str) -> float:
        """``plant_quantity``, its error located at the parameter that holds ``value``."""
        try:
            return plant_quantity(value, dimension)
        except ValueError as exc:
            keys = [k for k, v in spec.params.items() if v is value]
            if len(keys) == 1 and (dimension in DIMENSIONS or dimension == "number"):  # the value's fault, not the model's
                raise ValueError((keys[0],), str(exc)) from None
            raise

    try:
        model = cls.from_config(spec.params, spec.initial, quantity)
    except ValueError as exc:
        path, msg = exc.args if len(exc.args) == 2 and isinstance(exc.args[0], tuple) else ((), str(exc))
        if not path or path[0] != "initial":
            path = ("params", *path)
        raise ValueError(path, msg) from None
    except Exception as exc:  # the model's own code failed on these parameters: still the user's to fix
        raise ValueError(
            ("params",), f"{spec.model} rejects its parameters: {type(exc).__name__}: {exc}{_string_numbers(spec.params)}"
        ) from None
    _trial(model, spec.model, spec.params)
    sensors = {}
    for name, sspec in spec.sensors.items():
        if not hasattr(model, "sensor"):
            raise ValueError(
                ("sensors", name),
                f"{spec.model} has no sensor(spec, quantity) method: a model needs one for its plant sensors (simparc.plant_contracts.PlantSensors)",
            )
        try:
            sensors[name] = model.sensor(sspec, plant_quantity)
        except ValueError as exc:
            path, msg = exc.args if len(exc.args) == 2 and isinstance(exc.args[0], tuple) else ((), str(exc))
            raise ValueError(("sensors", name, *path), msg) from None
        except Exception as exc:  # the model's own code
            raise ValueError(("sensors", name), f"{spec.model} rejects this sensor: {type(exc).__name__}: {exc}") from None
    return model, sensors


def _build_fmu_plant(spec: PlantSpec) -> tuple[Any, dict[str, Any]]:
    """The FMU plant of ``plant.fmu`` (``simparc.fmu``), instantiated and initialized, and its
    sensor functions."""
    from ..fmu import open_fmu_plant

    model = open_fmu_plant(
        spec.fmu,
        interface=spec.interface,
        inputs=spec.inputs,
        outputs=spec.outputs,
        parameters=spec.parameters,
        initial=spec.initial,
        max_step=spec.integrator.step / 1e9,
    )
    sensors = {}
    for name, sspec in spec.sensors.items():
        try:
            sensors[name] = model.sensor(sspec, plant_quantity)
        except ValueError as exc:
            model.close()
            path, msg = exc.args if len(exc.args) == 2 and isinstance(exc.args[0], tuple) else ((), str(exc))
            raise ValueError(("sensors", name, *path), msg) from None
    return model, sensors


def _plant_kind_key(spec: PlantSpec) -> tuple[str, str] | None:
    """A key that does not suit the plant's kind (FMU keys without ``fmu``, a model's with it):
    the key and the message."""
    if spec.fmu is None:
        for key in ("interface", "inputs", "outputs", "parameters"):
            if getattr(spec, key):
                return key, f"{key!r} is a key of an FMU plant (plant.fmu); a model class takes params and initial"
        return None
    if spec.model != FMU_MODEL:
        return "model", "give either a model class (model) or an FMU (fmu), not both"
    if spec.params:
        return "params", "an FMU plant takes 'parameters' (FMU variables -> values), not params"
    return None


def check_plant(m: Architecture, data: Any, lines: Lines, loader: CodeLoader | None = None) -> list[Issue]:
    """The plant section against its model, and devices against the plant (its code imported
    by ``loader``, by default the model's own)."""
    issues: list[Issue] = []

    def bad(path: tuple[str | int, ...], msg: str) -> None:
        issues.append(locate(lines, data, path, msg))

    plant_inputs: tuple[str, ...] = ()
    outputs: list[str] = []
    sensors: dict[str, Any] = {}
    if m.plant is not None:
        wrong = _plant_kind_key(m.plant)
        if wrong is not None:
            bad(("plant", wrong[0]), wrong[1])
            return issues
        try:
            loader = loader or model_loader(m)
            cls = loader.resolve(m.plant.model)
        except Exception as exc:
            bad(("plant", "model"), f"cannot import {m.plant.model!r}: {type(exc).__name__}: {exc}")
            return issues
        for attr in ("from_config", "derivatives", "initial_state", "STATE", "INPUTS"):
            if not hasattr(cls, attr):
                bad(("plant", "model"), f"{m.plant.model!r} is not a plant model (it has no {attr!r})")
                return issues
        plant_inputs = tuple(cls.INPUTS)
        rows = m.duration // m.plant.record
        if rows > MAX_ROWS:
            bad(
                ("plant", "record"),
                f"would record {rows:,} timeseries rows (duration / record); at most {MAX_ROWS:,}: use a coarser record",
            )
        try:
            model, sensors = build_plant(m.plant, loader)
            outputs = _output_names(model)
            if m.plant.fmu is not None:  # an FMU's states and inputs are its instance's
                cls, plant_inputs = model, tuple(model.INPUTS)
                model.close()
            if m.plant.model_metrics and not hasattr(cls, "check_metrics"):
                first = next(iter(m.plant.model_metrics))
                raise ValueError(
                    ("metrics", first),
                    f"this plant's metrics take no settings ({', '.join(m.plant.model_metrics)}); list the signals to judge instead "
                    "(plant.metrics: [{signal, kind, reference}])",
                )
            if hasattr(cls, "check_metrics") and m.plant.model_metrics:
                try:
                    cls.check_metrics(m.plant.model_metrics, plant_quantity)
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
                bad(("devices", i, "sensor"), f"no plant sensor named {dev.sensor!r}" + suggest(dev.sensor, sensors))
        for j, inp in enumerate(dev.inputs):
            if m.plant is None:
                bad(("devices", i, "inputs"), "there is no plant to drive (add a 'plant' section)")
                break
            if inp not in plant_inputs:
                bad(
                    ("devices", i, "inputs", j),
                    f"the plant has no input {inp!r}; "
                    + (f"its inputs are {', '.join(plant_inputs)}" if plant_inputs else "it has no inputs"),
                )
    if m.plant is not None:
        _check_columns(m, cls, outputs, bad)
        _check_signal_metrics(m, [*cls.STATE, *cls.INPUTS, *outputs], bad)
    return issues


def _check_columns(m: Architecture, cls: Any, outputs: list[str], bad: Any) -> None:
    """A sensor device's readings are recorded in ``timeseries.csv`` under its name, beside the
    time, the plant's states, outputs and applied inputs: a device named like one of them would
    overwrite that column."""
    taken = {"t": "the time"}
    for kind, names in (("an applied input", cls.INPUTS), ("an output", outputs), ("a state", cls.STATE)):
        taken.update({str(n): f"{kind} of the plant" for n in names})
    for i, dev in enumerate(m.devices):
        if dev.kind == "sensor" and dev.name in taken:
            bad(
                ("devices", i, "name"),
                f"sensor {dev.name!r}: its readings are recorded as the timeseries column {dev.name!r}, which is {taken[dev.name]}: "
                "rename the device",
            )


def _output_names(model: Any) -> list[str]:
    """The names of the signals a plant model's ``outputs`` records (none if it cannot say)."""
    fn = getattr(model, "outputs", None)
    if fn is None:
        return []
    try:
        return [str(k) for k in fn(model.initial_state())]
    except Exception:  # the model's own code: it may need a running state; the run will tell
        return []


def _check_signal_metrics(m: Architecture, recorded: list[str], bad: Any) -> None:
    """The ``plant.metrics`` of named signals: valid entries naming a recorded signal (the plant's
    states, inputs and outputs, a sensor device; a dotted name, a task's signal, is checked when
    the run has recorded it)."""
    assert m.plant is not None
    raw = m.plant.metrics
    base: tuple[str | int, ...] = ("plant", "metrics")
    if isinstance(raw, dict) and "signals" in raw:
        base += ("signals",)
        items = raw["signals"]
        if not isinstance(items, (list, tuple)):
            bad(base, "expected a list of {signal, kind, reference, ...}")
            return
        specs = []
        for i, item in enumerate(items):
            try:
                specs.append(SignalMetric.model_validate(item))
            except ValidationError as exc:
                err = exc.errors()[0]
                bad((*base, i, *err["loc"]), err["msg"].removeprefix("Value error, "))
    else:
        specs = list(m.plant.signal_metrics)
    known = [*recorded, *(d.name for d in m.devices if d.kind == "sensor")]
    tasks = [t.name for t in m.tasks]

    def unknown(sig: str) -> str | None:
        """Why ``sig`` cannot be a recorded signal (a task's ``task.key`` is checked by task)."""
        if "." in sig:
            task = sig.partition(".")[0]
            return None if task in tasks else f"{sig!r} names a signal of task {task!r}, and there is none" + suggest(task, tasks)
        if sig not in known:
            return f"no signal {sig!r} is recorded (the plant's signals and sensors: {', '.join(known)})" + suggest(sig, known)
        return None

    for i, sig in enumerate(m.plant.plot):
        if (why := unknown(sig)) is not None:
            bad(("plant", "plot", i), why)
    names: set[str] = set()
    for i, spec in enumerate(specs):
        for key in ("signal", "reference"):
            sig = getattr(spec, key)
            if isinstance(sig, str) and (why := unknown(sig)) is not None:
                bad((*base, i, key), why)
        if spec.start >= m.duration:
            bad((*base, i, "start"), f"the step instant {spec.start / 1e9:g} s is not before the end of the run ({m.duration / 1e9:g} s)")
        name = spec.name or spec.signal
        if name in names:
            bad((*base, i, "name"), f"two metrics are named {name!r}: give one a 'name'")
        names.add(name)
