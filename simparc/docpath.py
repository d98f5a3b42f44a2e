"""Dotted paths into a run's summary document (``control.theta.overshoot``): the one reading
of a metric name, shared by studies, margin and the terminal tables.

A key may itself hold dots: a metric of the task signal ``control.u`` is the summary's
``control["control.u"]``, named ``control.control.u.iae``. At each level the longest run of
the path's parts that is a key is tried first, then shorter ones.
"""

from __future__ import annotations

from typing import Any

__all__ = ["MISSING", "at_path", "value_at"]

#: what ``at_path`` returns for a path the document does not have
MISSING: Any = object()


def at_path(doc: Any, dotted: str) -> Any:
    """The entry of ``doc`` at ``dotted``, or ``MISSING``."""
    return _walk(doc, dotted.split("."))


def value_at(doc: Any, dotted: str) -> Any:
    """The entry of ``doc`` at ``dotted``, or ``None`` for a path it does not have."""
    v = at_path(doc, dotted)
    return None if v is MISSING else v


def _walk(doc: Any, parts: list[str]) -> Any:
    if not parts:
        return doc
    if not isinstance(doc, dict):
        return MISSING
    for n in range(len(parts), 0, -1):
        key = ".".join(parts[:n])
        if key in doc:
            found = _walk(doc[key], parts[n:])
            if found is not MISSING:
                return found
    return MISSING
