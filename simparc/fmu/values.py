"""YAML values as FMU values: the variable's type, its array shape and its unit.

A plain number is in the unit the FMU declares for the variable. A string carries a unit
(``"5 deg"``, ``"10 ms"``): the FMU's own unit, one of its display units, or a unit simparc
knows (``simparc.units``) whose SI dimension matches the FMU's; it is converted to the FMU's
unit. A variable without a declared unit takes plain numbers only.
"""

from __future__ import annotations

import math
import re
from typing import Any

from ..units import DIMENSIONS, parse_quantity
from .description import Description, Element

__all__ = ["convert_unit", "start_values", "unit_factor"]

_QUANTITY = re.compile(r"^\s*([-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?)\s*(\S.*?)?\s*$")
#: SI base-unit exponents, in the order of FMI's BaseUnit attributes
_BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
#: the SI dimension of simparc's physical dimensions (sizes and rates have none)
_SIMPARC_BASE: dict[str, dict[str, int]] = {
    "duration": {"s": 1},
    "length": {"m": 1},
    "angle": {"rad": 1},
    "speed": {"m": 1, "s": -1},
    "frequency": {"s": -1},
}
_INT_RANGE = {
    "Int8": (-(2**7), 2**7 - 1),
    "UInt8": (0, 2**8 - 1),
    "Int16": (-(2**15), 2**15 - 1),
    "UInt16": (0, 2**16 - 1),
    "Int32": (-(2**31), 2**31 - 1),
    "UInt32": (0, 2**32 - 1),
    "Int64": (-(2**63), 2**63 - 1),
    "UInt64": (0, 2**64 - 1),
    "Integer": (-(2**31), 2**31 - 1),
    "Enumeration": (-(2**63), 2**63 - 1),
}

#: an SI conversion: (base exponents, factor, offset): SI value = factor * value + offset
_Si = tuple[tuple[int, ...], float, float]


def _vector(exps: dict[str, int]) -> tuple[int, ...]:
    return tuple(exps.get(b, 0) for b in _BASE)


def _simparc_si(unit: str) -> _Si | None:
    for dim, units in DIMENSIONS.items():
        if unit in units and dim in _SIMPARC_BASE:
            factor = float(units[unit]) / (1e9 if dim == "duration" else 1.0)
            return _vector(_SIMPARC_BASE[dim]), factor, 0.0
    return None


def _declared_si(desc: Description, unit: str) -> _Si | None:
    """The SI conversion of a unit of the FMU: from its ``UnitDefinitions``, else by its name."""
    d = desc.unit_definition(unit)
    if d is not None and d.baseUnit is not None:
        b = d.baseUnit
        return _vector({k: int(getattr(b, k) or 0) for k in _BASE}), float(b.factor), float(b.offset)
    return _simparc_si(unit)


def unit_factor(unit: str, var: Any, desc: Description) -> tuple[float, float]:
    """``(factor, offset)`` with FMU value = factor * value + offset, for a value written in
    ``unit`` for the variable ``var`` (``ValueError`` when ``unit`` is not a unit of the FMU's)."""
    declared = desc.unit(var)
    if unit == declared:
        return 1.0, 0.0
    if declared is None:
        raise ValueError(f"the FMU declares no unit for {var.name!r}: write a plain number, or nothing after it")
    d = desc.unit_definition(declared)
    if d is not None:
        for du in d.displayUnits:
            if du.name == unit:  # display value = factor * value + offset
                return 1.0 / float(du.factor), -float(du.offset) / float(du.factor)
    user = _simparc_si(unit) or _declared_si(desc, unit)
    if user is None:
        raise ValueError(f"unknown unit {unit!r} (the FMU's unit of {var.name!r} is {declared!r})")
    target = _declared_si(desc, declared)
    if target is None:
        raise ValueError(
            f"the FMU's unit of {var.name!r} is {declared!r}, which its model description does not define: write the value in {declared}"
        )
    if user[0] != target[0]:
        raise ValueError(f"{unit!r} is not a unit of {var.name!r}, which the FMU declares in {declared!r}")
    # SI = fu * value + ou = ft * fmu + ot
    return user[1] / target[1], (user[2] - target[2]) / target[1]


def convert_unit(value: float, unit: str | None, var: Any, desc: Description) -> float:
    """``value`` written in ``unit`` (None: the FMU's own) as a value in the FMU's unit."""
    if unit is None:
        return value
    factor, offset = unit_factor(unit, var, desc)
    return factor * value + offset


def _real(value: Any, var: Any, desc: Description) -> float:
    if isinstance(value, bool):
        raise ValueError(f"{var.name!r} is a real variable: expected a number, got a boolean")
    if isinstance(value, (int, float)):
        x = float(value)
    elif isinstance(value, str):
        if len(value) > 200:
            raise ValueError(f"malformed number ({len(value)} characters)")
        m = _QUANTITY.match(value)
        if m is None:
            raise ValueError(f"expected a number with an optional unit (e.g. '5 deg'), got {value!r}")
        x = float(parse_quantity(m.group(1), "number"))
        x = convert_unit(x, m.group(2), var, desc)
    else:
        raise ValueError(f"{var.name!r} is a real variable: expected a number, got {type(value).__name__}")
    if not math.isfinite(x):
        raise ValueError("must be finite")
    return x


def _integer(value: Any, var: Any) -> int:
    if isinstance(value, bool):
        raise ValueError(f"{var.name!r} is an integer variable: expected an integer, got a boolean")
    if var.type == "Enumeration" and isinstance(value, str):
        items = var.declaredType.items if var.declaredType is not None else []
        for item in items:
            if item.name == value:
                return int(item.value)
        names = ", ".join(i.name for i in items)
        raise ValueError(f"{value!r} is not an item of {var.name!r}" + (f"; its items: {names}" if names else ""))
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, str) and re.fullmatch(r"\s*[-+]?\d{1,20}\s*", value):
        value = int(value)
    if not isinstance(value, int):
        raise ValueError(f"{var.name!r} is an integer variable ({var.type}): expected an integer, got {value!r}")
    lo, hi = _INT_RANGE.get(var.type, _INT_RANGE["Int64"])
    if not lo <= value <= hi:
        raise ValueError(f"{value} is out of range for {var.type} {var.name!r} ({lo} to {hi})")
    return value


def _scalar(value: Any, var: Any, desc: Description) -> Any:
    t = var.type
    if t in ("Real", "Float64", "Float32"):
        return _real(value, var, desc)
    if t == "Boolean":
        if not isinstance(value, bool):
            raise ValueError(f"{var.name!r} is a boolean variable: expected true or false, got {value!r}")
        return value
    if t == "String":
        if not isinstance(value, str):
            raise ValueError(f"{var.name!r} is a string variable: expected a string, got {value!r}")
        return value
    if t in _INT_RANGE:
        return _integer(value, var)
    raise ValueError(f"{var.name!r} is of type {t}, which simparc does not set")


def _flatten(value: Any) -> list[Any]:
    if isinstance(value, (list, tuple)):
        out: list[Any] = []
        for v in value:
            out.extend(_flatten(v))
        return out
    return [value]


def start_values(value: Any, elements: list[Element], desc: Description) -> list[Any]:
    """The values ``value`` gives the scalars ``elements`` (all of one variable, or one element
    of it): a scalar for one element, a list (nested lists read row by row) for an array."""
    var = elements[0].var
    if len(elements) == 1:
        if isinstance(value, (list, tuple)):
            raise ValueError(f"{elements[0].name!r} is a scalar: expected one value, got a list")
        return [_scalar(value, var, desc)]
    flat = _flatten(value)
    if not isinstance(value, (list, tuple)) or len(flat) != len(elements):
        got = f"{len(flat)} values" if isinstance(value, (list, tuple)) else "one value"
        raise ValueError(f"{var.name!r} has {len(elements)} elements: expected a list of {len(elements)} values, got {got}")
    out = []
    for i, v in enumerate(flat):
        try:
            out.append(_scalar(v, var, desc))
        except ValueError as exc:
            raise ValueError(f"{elements[i].name}: {exc}") from None
    return out
