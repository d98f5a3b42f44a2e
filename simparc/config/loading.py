"""The front door: YAML text or a file becomes a validated ``Architecture``, or a ``ConfigError``
listing every problem as ``file:line: path.to.key: message``."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from ..collector import paused
from ..errors import ConfigError, Issue
from ..yamlio import Lines, parse_yaml, read_yaml
from .checks import check_references
from .issues import pydantic_issues
from .paths import apply_overrides
from .schema import Architecture
from .types import safe_file_name

__all__ = ["load", "load_data", "loads"]


def load(path: str | Path, overrides: Sequence[str] = (), data_files: list[Path] | None = None) -> Architecture:
    """Read, override, validate: the one way an architecture file becomes a model. The data
    files the model reads by name (samples files) are appended to ``data_files`` when given."""
    data, lines = read_yaml(path)
    return load_data(data, lines, overrides, data_files)


def loads(text: str, name: str = "<string>", overrides: Sequence[str] = ()) -> Architecture:
    """Like ``load`` for YAML text (``name`` appears in error messages)."""
    data, lines = parse_yaml(text, name)
    return load_data(data, lines, overrides)


def load_data(data: Any, lines: Lines, overrides: Sequence[str] = (), data_files: list[Path] | None = None) -> Architecture:
    """Validate already-parsed data (``lines`` locates errors); see ``load`` for ``data_files``.
    The cyclic collector is paused meanwhile (``collector.paused``)."""
    with paused():
        return _validate(data, lines, overrides, data_files)


def _validate(data: Any, lines: Lines, overrides: Sequence[str], data_files: list[Path] | None) -> Architecture:
    if not isinstance(data, dict):
        raise ConfigError([Issue(lines.file, lines.line(()), "", "expected a mapping of sections (duration, cpus, tasks, ...)")])
    apply_overrides(data, lines, overrides)
    if "name" not in data:
        stem = Path(lines.file).stem
        data = {"name": safe_file_name(stem) if stem and not stem.startswith("<") else "model", **data}
    source = Path(lines.file)
    base_dir = source.resolve().parent if source.is_file() else Path.cwd()
    try:
        context: dict[str, Any] = {"base_dir": base_dir}
        if data_files is not None:
            context["data_files"] = data_files
        model = Architecture.model_validate(data, context=context)
    except ValidationError as exc:
        raise ConfigError(pydantic_issues(exc, data, lines)) from None
    issues = check_references(model, data, lines)
    if issues:
        raise ConfigError(issues)
    return model
