"""The architecture file: validated, immutable models of CPUs, buses, devices, interrupts, tasks,
messages and chains, with units, cross-references and located errors.

``load(path)`` is the front door: it reads the YAML, applies ``--set`` overrides, validates every
field (pydantic 2) and every reference between sections, and raises ``ConfigError`` naming
``file:line: path.to.key`` for each problem found.

Modules: ``types`` (quantities, names, the base ``Model``), ``schema`` (the sections and
``Architecture``), ``issues`` (pydantic errors as located issues), ``paths`` (``--set``
overrides), ``checks`` (rules between fields and sections), ``framing`` (messages as bus
frames), ``code`` (importing task code), ``plant`` (the plant model and its check),
``warnings`` (suspicious designs), ``loading`` (``load``, ``loads``, ``load_data``).
``ConfigError`` and ``Issue`` (of ``simparc.errors``) are re-exported for convenience.
"""

from __future__ import annotations

from ..errors import ConfigError, Issue
from .code import CodeLoader, model_loader, resolve_code
from .loading import load, load_data, loads
from .paths import apply_overrides
from .plant import build_plant, plant_quantity
from .schema import (
    Architecture,
    Bus,
    Chain,
    Cpu,
    Device,
    ExecCode,
    ExecEmpirical,
    ExecNormal,
    ExecUniform,
    ExecutionTime,
    Interrupt,
    Memory,
    Message,
    PlantSpec,
    Task,
)
from .types import REMOTE_CODE, safe_file_name
from .warnings import warnings_for

__all__ = [
    "REMOTE_CODE",
    "Architecture",
    "Bus",
    "Chain",
    "CodeLoader",
    "ConfigError",
    "Cpu",
    "Device",
    "ExecCode",
    "ExecEmpirical",
    "ExecNormal",
    "ExecUniform",
    "ExecutionTime",
    "Interrupt",
    "Issue",
    "Memory",
    "Message",
    "PlantSpec",
    "Task",
    "apply_overrides",
    "build_plant",
    "load",
    "load_data",
    "loads",
    "model_loader",
    "plant_quantity",
    "resolve_code",
    "safe_file_name",
    "warnings_for",
]
