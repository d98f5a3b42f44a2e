"""Field types of the architecture file: quantities with units, names, code references, and the
base model every section derives from."""

from __future__ import annotations

import os
import re
import warnings
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path
from typing import Annotated, Any

from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field, ValidationInfo, WithJsonSchema

from ..units import MAX_DURATION_NS, MAX_SIZE_BITS, duration_ns, parse_quantity

__all__ = [
    "REMOTE_CODE",
    "CodeDir",
    "CodeRef",
    "Duration",
    "DurationSamples",
    "FileName",
    "Model",
    "Name",
    "NonNegativeDuration",
    "PositiveDuration",
    "PositiveSizeBits",
    "Priority",
    "Rate",
    "SizeBits",
    "TaskCodeRef",
    "safe_file_name",
]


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


#: the nanoseconds of one unit of a samples file's values
_UNIT_NS = {"s": 10**9, "ms": 10**6, "us": 10**3, "µs": 10**3, "ns": 1}


def _header_lines(path: Path, column: int) -> int:
    """The lines to skip before the numbers: comments and blank lines, and the first other line
    when its ``column`` is not a number (a header)."""
    with path.open(encoding="utf-8-sig") as f:  # a BOM (Excel's "CSV UTF-8") is not text
        for n, line in enumerate(f):
            text = line.split("#", 1)[0].strip()
            if not text:
                continue
            fields = text.split(",")
            try:
                float(fields[column])
            except (ValueError, IndexError):
                return n + 1
            return n
    return 0


def _first_bad_line(path: Path, column: int, skip: int) -> str | None:
    """Where the numbers of a samples file stop being numbers: ``line N: ...`` (1-based file
    lines, comments and blank lines counted), or None."""
    with path.open(encoding="utf-8-sig") as f:  # a BOM (Excel's "CSV UTF-8") is not text
        for n, line in enumerate(f):
            text = line.split("#", 1)[0].strip()
            if n < skip or not text:
                continue
            fields = text.split(",")
            if column >= len(fields):
                return f"line {n + 1} has no column {column}"
            try:
                float(fields[column])
            except ValueError:
                return f"line {n + 1}: {fields[column].strip()[:40]!r} is not a number"
    return None


def _samples_file(spec: dict[str, Any], info: ValidationInfo) -> tuple[int, ...]:
    """The durations of a text file, one number per line (``#`` comments, a header line
    skipped), in ``unit``, rounded to the nanosecond."""
    import numpy as np

    unknown = set(spec) - {"file", "unit", "column"}
    if unknown:
        raise ValueError(f"unknown key {sorted(unknown)[0]!r}; a samples file takes file, unit, column")
    file, unit, column = spec.get("file"), spec.get("unit", "s"), spec.get("column", 0)
    if not isinstance(file, str) or not file:
        raise ValueError("file: expected the path of a text file of numbers, one per line")
    if unit not in _UNIT_NS:
        raise ValueError(f"unit: {unit!r} is not one of {', '.join(_UNIT_NS)}")
    if not isinstance(column, int) or isinstance(column, bool) or not 0 <= column < 10_000:
        raise ValueError("column: expected a column index (0 is the first)")
    path = Path(file).expanduser()
    base = (info.context or {}).get("base_dir")
    if not path.is_absolute() and base is not None:
        path = Path(base) / path
    if not path.exists():
        raise ValueError(f"file: no such file: {path}")
    if not path.is_file():
        raise ValueError(f"file: {path} is not a regular file")
    read = (info.context or {}).get("data_files")
    if read is not None:
        read.append(path)
    skip = 0
    try:
        skip = _header_lines(path, column)
        with warnings.catch_warnings():  # a file without numbers is said below, in one line
            warnings.simplefilter("ignore", UserWarning)
            values = np.loadtxt(
                path, dtype=np.float64, comments="#", delimiter=",", usecols=column, ndmin=1, skiprows=skip, encoding="utf-8-sig"
            )
    except (ValueError, IndexError) as exc:
        try:
            problem = _first_bad_line(path, column, skip)
        except (OSError, UnicodeDecodeError):
            problem = None
        if problem is None:
            problem = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(f"file: {path}: {problem}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"file: cannot read {path}: {exc}") from None
    if values.size == 0:
        raise ValueError(f"file: {path} holds no numbers")
    ns = np.rint(values * _UNIT_NS[unit])
    bad = np.nonzero(~np.isfinite(ns) | (ns <= 0) | (ns > MAX_DURATION_NS))[0]
    if bad.size:
        raise ValueError(
            f"file: {path}: value {float(values[bad[0]])!r} (number {bad[0] + 1}) is not a positive duration within the clock's range"
        )
    return tuple(ns.astype(np.int64).tolist())


def _duration_samples(v: object, info: ValidationInfo) -> tuple[int, ...]:
    """Positive durations from a list (each distinct literal converted once) or from a file
    (``{file, unit, column}``)."""
    if isinstance(v, dict):
        return _samples_file(v, info)
    if not isinstance(v, (list, tuple)):
        raise ValueError("expected a list of durations, or {file: ..., unit: ...}")
    if not v:
        raise ValueError("expected at least one sample")
    kinds = set(map(type, v))
    if len(kinds) == 1 and kinds <= {str, int, float}:
        return _same_type_samples(v)
    seen: dict[tuple[type, object], int] = {}
    out = []
    for i, x in enumerate(v):
        key = (type(x), x)
        ns = seen.get(key) if not isinstance(x, (list, dict)) else None
        if ns is None:
            ns = _sample_ns(x, lambda i=i: i)
            if not isinstance(x, (list, dict)):
                seen[key] = ns
        out.append(ns)
    return tuple(out)


def _sample_ns(x: object, item: Callable[[], int]) -> int:
    """A sample of a list as a positive duration in ns; a bad one names its item (``item()``,
    asked only then)."""
    try:
        ns = duration_ns(x)
    except ValueError as exc:
        raise ValueError(f"item {item()}: {exc}") from None
    if ns <= 0:
        raise ValueError(f"item {item()}: must be positive")
    return ns


def _same_type_samples(v: list[Any] | tuple[Any, ...]) -> tuple[int, ...]:
    """``_duration_samples`` of a list whose items are all of one type (strings, integers or
    floats): each distinct literal converted once, then the list mapped through them; the
    first item that fails is the one reported, as in the item-by-item loop."""
    ns_of = {x: _sample_ns(x, lambda x=x: v.index(x)) for x in dict.fromkeys(v)}
    return tuple(map(ns_of.__getitem__, v))


#: positive durations: a list, or a text file of numbers ``{file: times.csv, unit: us}``
DurationSamples = Annotated[
    tuple[int, ...],
    BeforeValidator(_duration_samples),
    WithJsonSchema({"description": "a list of durations, or {file: path, unit: s|ms|us|ns, column: 0}"}),
]


def _rate(v: object) -> Fraction:
    r = parse_quantity(v, "rate")
    if r <= 0:
        raise ValueError("must be positive")
    return r


Duration = Annotated[int, BeforeValidator(duration_ns), _schema("duration", "'7 ms'")]
"""A duration, stored as integer nanoseconds."""
PositiveDuration = Annotated[Duration, AfterValidator(_positive)]
"""A duration greater than zero."""
NonNegativeDuration = Annotated[Duration, AfterValidator(_non_negative)]
"""A duration of zero or more."""
SizeBits = Annotated[int, BeforeValidator(_size_bits), AfterValidator(_non_negative), _schema("size", "'64 B'")]
"""A size, stored as integer bits (``64 B`` -> 512)."""
PositiveSizeBits = Annotated[int, BeforeValidator(_size_bits), AfterValidator(_positive), _schema("size", "'64 B'")]
"""A size greater than zero."""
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
"""A name that is also a safe folder name (the default output folder)."""


def safe_file_name(text: str, default: str = "model") -> str:
    """``text`` made into a ``FileName`` (the default name of a run from its file's stem)."""
    out = re.sub(r"[^A-Za-z0-9_.\-]", "_", text).replace("..", "_").lstrip(".-")[:128]
    return out or default


Name = Annotated[str, Field(pattern=_NAME, description="an identifier: letters, digits, '_' and '-'")]
"""The name of a CPU, bus, device, interrupt, task, message or chain."""
#: a task's code served by a co-simulation node: ``zenoh://<key>`` (see docs/cosim-protocol.md)
REMOTE_CODE = "zenoh://"
#: a Python object: ``module:Name`` (a module on the import path) or ``path/to/file.py:Name`` (a
#: file; a relative path is anchored at the architecture file's folder when the file is loaded)
_CODE = r"(?:[A-Za-z_][\w.]*|[^:\s][^:]*\.py):[A-Za-z_]\w*"


def _anchored(value: str, info: ValidationInfo) -> str:
    """A ``file.py:Name`` reference made absolute against the loading context's ``base_dir`` (the
    architecture file's folder); module references and remote code are left as they are."""
    file, sep, attr = value.rpartition(":")
    if not sep or not file.endswith(".py") or value.startswith(REMOTE_CODE):
        return value
    base = (info.context or {}).get("base_dir")
    path = Path(file).expanduser()
    if not path.is_absolute() and base is not None:
        path = Path(base) / path
    return f"{os.path.normpath(path)}:{attr}"


CodeRef = Annotated[
    str,
    Field(pattern=rf"^{_CODE}$", description="a Python object as 'module:Name' or 'path/to/file.py:Name'"),
    AfterValidator(_anchored),
]
"""A Python object as ``module:Name`` or ``path/to/file.py:Name``."""
TaskCodeRef = Annotated[
    str,
    Field(
        pattern=rf"^({_CODE}|zenoh://[A-Za-z0-9_\-]+(/[A-Za-z0-9_\-]+)*)$",
        description="a Python object as 'module:Name' or 'path/to/file.py:Name', or remote code as 'zenoh://<key>'",
    ),
    AfterValidator(_anchored),
]
"""A task's code: ``module:Name``, ``path/to/file.py:Name``, or ``zenoh://<key>`` for code served
by a co-simulation node."""


def _anchored_dir(value: str, info: ValidationInfo) -> str:
    """A ``python_path`` entry made absolute against the loading context's ``base_dir``."""
    base = (info.context or {}).get("base_dir")
    path = Path(value).expanduser()
    if not path.is_absolute() and base is not None:
        path = Path(base) / path
    return os.path.normpath(path)


#: a folder added to the import path of the run's code (relative: to the architecture file's folder)
CodeDir = Annotated[str, Field(min_length=1, max_length=4096), AfterValidator(_anchored_dir)]


class Model(BaseModel):
    """The base of every section: unknown keys refused, instances immutable, no NaN or infinity."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True, arbitrary_types_allowed=True, allow_inf_nan=False)
