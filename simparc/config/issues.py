"""Pydantic's validation errors as located ``Issue``s: each error's ``loc`` mapped back to the
data (and so to a file line), its message rewritten for a YAML author, unknown keys answered
with the allowed ones and a did-you-mean."""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Sequence
from typing import Any

from pydantic import ValidationError

from ..errors import Issue
from ..yamlio import Lines, locate
from .schema import Architecture, Bus, Chain, Cpu, Device, Integrator, Interrupt, Mailbox, Message, PlantSpec, Slot, Task
from .types import Model

__all__ = ["allowed_keys", "pydantic_issues", "suggest"]


def pydantic_issues(exc: ValidationError, data: Any, lines: Lines) -> list[Issue]:
    """One located ``Issue`` per error of ``exc`` raised while validating ``data``."""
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
            msg = f"unknown key {key!r}" + suggest(str(key), allowed_keys(loc[:-1], data))
        elif err["type"] == "missing":
            msg = "required key is missing"
        elif err["type"] == "literal_error":
            msg = f"{_short(err.get('input'))} is not allowed; " + msg.replace("Input should be", "expected")
        elif err["type"] == "union_tag_invalid":
            ctx = err.get("ctx") if isinstance(err.get("ctx"), dict) else {}
            key = str(ctx.get("discriminator", "")).strip("'")
            tag = ctx.get("tag", err.get("input"))
            tags = [t.strip().strip("'") for t in str(ctx.get("expected_tags", "")).split(",") if t.strip()]
            if key and isinstance(err.get("input"), dict) and key in err["input"]:
                loc = (*loc, key)  # the line of the value itself
            msg = f"unknown {key or 'kind'} {tag!r}" + suggest(str(tag), tags) + "; expected one of " + ", ".join(map(repr, tags))
        elif err["type"] == "string_type" and (err.get("input") is None or isinstance(err.get("input"), (bool, int, float))):
            v = err.get("input")
            if v is None:
                msg = "expected a string, not an empty value (or null)"
            elif isinstance(v, bool):
                msg = f"expected a string, not {v!r}: YAML reads a bare yes, no, on, off, true or false as a boolean; quote it (e.g. 'no')"
            else:
                msg = f"expected a string, not the number {v!r}"
        elif err["type"] == "union_tag_not_found":
            ctx = err.get("ctx") if isinstance(err.get("ctx"), dict) else {}
            msg = f"required key {str(ctx.get('discriminator', 'kind')).strip(chr(39))!r} is missing"
        elif err["type"] in ("too_short", "too_long") and isinstance(err.get("ctx"), dict):
            ctx = err["ctx"]
            n = ctx.get("min_length") if err["type"] == "too_short" else ctx.get("max_length")
            got = ctx.get("actual_length")
            msg = f"expected {'at least' if err['type'] == 'too_short' else 'at most'} {n} item{'s' if n != 1 else ''}" + (
                f", not {got}" if got is not None else ""
            )
        elif err["type"] in ("tuple_type", "list_type"):
            msg = f"expected a list, not {_short(err.get('input'))}"
        elif err["type"] == "int_parsing":
            msg = f"expected a whole number, not {_short(err.get('input'))}"
        elif err["type"] == "string_pattern_mismatch":
            msg = f"{_short(err.get('input'))} is not a valid " + (
                "'module:Name' or 'path/to/file.py:Name' reference (or 'zenoh://<key>' for remote task code)"
                if loc and loc[-1] in ("code", "model")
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

_SECTION_MODEL: dict[str, type[Model]] = {
    "cpus": Cpu,
    "buses": Bus,
    "devices": Device,
    "interrupts": Interrupt,
    "tasks": Task,
    "messages": Message,
    "chains": Chain,
}


def allowed_keys(path: Sequence[str | int], data: Any) -> list[str]:
    """The keys an architecture file allows at data path ``path`` (empty when unknown)."""
    model: type[Model] | None = Architecture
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


def suggest(word: str, choices: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``choices`` to ``word``, or nothing."""
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""
