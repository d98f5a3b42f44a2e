"""Field types of the architecture file: quantities with units, names, code references, and the
base model every section derives from."""

from __future__ import annotations

import os
import re
from fractions import Fraction
from pathlib import Path
from typing import Annotated

from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field, ValidationInfo, WithJsonSchema

from ..units import MAX_SIZE_BITS, duration_ns, parse_quantity

__all__ = [
    "REMOTE_CODE",
    "CodeDir",
    "CodeRef",
    "Duration",
    "FileName",
    "Model",
    "Name",
    "NonNegativeDuration",
    "PositiveDuration",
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
