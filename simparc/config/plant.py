"""The continuous plant: reading its quantities, instantiating the model and its sensors, and
checking the ``plant`` section and the devices coupled to it."""

from __future__ import annotations

from typing import Any

from ..errors import Issue
from ..units import parse_quantity
from ..yamlio import Lines, locate
from .code import CodeLoader, model_loader, resolve_code
from .issues import suggest
from .schema import Architecture, PlantSpec

__all__ = ["build_plant", "check_plant", "plant_quantity"]


#: the most timeseries rows a run may record (duration / plant.record)
MAX_ROWS = 20_000_000


def plant_quantity(value: Any, dimension: str) -> float:
    """The quantity reader handed to plant models: units as everywhere else, SI floats out
    (``dimension`` ``number``: a plain number)."""
    if dimension == "number":
        if isinstance(value, str):  # YAML 1.1 reads 1e-3 (no dot) as a string
            v = parse_quantity(value, "number")
            return float(v)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError("expected a number")
        return float(value)
    v = parse_quantity(value, dimension)
    return float(v) / 1e9 if dimension == "duration" else float(v)


def build_plant(spec: PlantSpec, loader: CodeLoader | None = None) -> tuple[Any, dict[str, Any]]:
    """Instantiate the plant model and its sensor functions (``ValueError((path), msg)`` on a
    bad parameter, the path relative to ``plant``); ``loader`` imports its code (``model_loader(model)``)."""
    cls = resolve_code(spec.model) if loader is None else loader.resolve(spec.model)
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
            loader = model_loader(m)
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
            _, sensors = build_plant(m.plant, loader)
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
                bad(("devices", i, "sensor"), f"no plant sensor named {dev.sensor!r}" + suggest(dev.sensor, sensors))
        for j, inp in enumerate(dev.inputs):
            if m.plant is None:
                bad(("devices", i, "inputs"), "there is no plant to drive (add a 'plant' section)")
                break
            if inp not in plant_inputs:
                bad(("devices", i, "inputs", j), f"the plant has no input {inp!r}; its inputs are {', '.join(plant_inputs)}")
    return issues
