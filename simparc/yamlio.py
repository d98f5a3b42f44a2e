"""YAML reading that remembers where every value came from.

Errors must name the file and line of the offending key, so the loader returns the plain data
and a map from each value's path (keys and list indices, as pydantic reports ``loc``) to its line.

Hostile documents are refused before they are expanded: nesting deeper than ``MAX_DEPTH`` and
documents whose aliases expand to more than ``MAX_VALUES`` values (a "billion laughs") are
located errors. Every read has its own constructor: nothing is kept between reads.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from .errors import ConfigError, Issue

__all__ = ["MAX_DEPTH", "MAX_VALUES", "Lines", "display_path", "locate", "parse_yaml", "read_yaml"]

Path_ = tuple[str | int, ...]

#: deepest nesting of mappings and lists accepted
MAX_DEPTH = 64
#: most values (scalars, mappings and lists, aliases counted as expanded) in one document
MAX_VALUES = 2_000_000
#: a text longer than this (characters) has its values counted on the event stream first, so a
#: huge document is refused before its node tree is built
_PRECOUNT = 1_000_000
#: longest literal read as a number (a longer one is an error, not a number)
_MAX_NUMBER = 64
_DEFAULT_TAGS = ("tag:yaml.org,2002:map", "tag:yaml.org,2002:seq")
_NUMBER_TAGS = ("tag:yaml.org,2002:int", "tag:yaml.org,2002:float")

_BaseLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class _Loader(_BaseLoader):  # type: ignore[misc, valid-type]
    """The safe loader with its tag resolution memoised per read: ``resolve`` is a pure
    function of its arguments (the safe resolver has no path resolvers), and long lists repeat
    their literals."""

    def __init__(self, stream: Any):
        super().__init__(stream)
        self._resolved: dict[tuple[Any, str, Any], str] = {}

    def resolve(self, kind: Any, value: str, implicit: Any) -> str:
        key = (kind, value, implicit)
        tag = self._resolved.get(key)
        if tag is None:
            tag = self._resolved[key] = super().resolve(kind, value, implicit)
        return tag


#: a scalar list longer than this keeps its items' lines in one list, not one entry each
_LONG = 64
_STR_TAG = "tag:yaml.org,2002:str"
_INT_TAG = "tag:yaml.org,2002:int"


class Lines:
    """Line numbers (1-based) of the values of a YAML document, by path."""

    def __init__(self, file: str):
        self.file = file
        self.by_path: dict[Path_, int] = {}
        #: the items' lines of long lists of scalars, by the list's path
        self.items: dict[Path_, list[int]] = {}
        #: paths whose value came from a ``--set`` override rather than the file
        self.overridden: set[Path_] = set()

    def origin(self, path: Path_) -> tuple[str, int | None]:
        """File and line that ``path``'s value came from (``--set`` for an override)."""
        path = tuple(path)
        for n in range(len(path), 0, -1):
            if path[:n] in self.overridden:
                return "--set", None
        return self.file, self.line(path)

    def line(self, path: Path_) -> int | None:
        """Line of ``path``, or of its nearest ancestor that exists."""
        path = tuple(path)
        while path:
            if path in self.by_path:
                return self.by_path[path]
            items = self.items.get(path[:-1])
            if items is not None and isinstance(path[-1], int) and 0 <= path[-1] < len(items):
                return items[path[-1]]
            path = path[:-1]
        return self.by_path.get(())


def _expanded_size(node: yaml.Node, file: str, memo: dict[int, int], depth: int = 0) -> int:
    """Values ``node`` expands to (an alias counts as its whole target), checking the depth."""
    known = memo.get(id(node))
    if known is not None:
        return known
    if depth > MAX_DEPTH:
        raise ConfigError([Issue(file, node.start_mark.line + 1, "", f"nesting deeper than {MAX_DEPTH} levels")])
    n = 1
    if isinstance(node, yaml.SequenceNode) and all(type(v) is yaml.ScalarNode for v in node.value):
        n += len(node.value)
    elif isinstance(node, yaml.MappingNode):
        for k, v in node.value:
            n += 1 if type(k) is yaml.ScalarNode else _expanded_size(k, file, memo, depth + 1)
            n += 1 if type(v) is yaml.ScalarNode else _expanded_size(v, file, memo, depth + 1)
    elif isinstance(node, yaml.SequenceNode):
        for v in node.value:
            n += _expanded_size(v, file, memo, depth + 1)
    memo[id(node)] = n
    return n


def _construct(node: yaml.Node, path: Path_, lines: Lines, file: str, scalar: Any) -> Any:
    lines.by_path.setdefault(path, node.start_mark.line + 1)
    if not isinstance(node, yaml.ScalarNode) and node.tag not in _DEFAULT_TAGS:
        raise ConfigError(
            [Issue(file, node.start_mark.line + 1, display_path(path, None), f"YAML tag {_tag(node.tag)!r} is not supported")]
        )
    if isinstance(node, yaml.MappingNode):
        out: dict[Any, Any] = {}
        for key_node, value_node in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                raise ConfigError([Issue(file, key_node.start_mark.line + 1, "", "YAML merge keys ('<<') are not supported")])
            if not isinstance(key_node, yaml.ScalarNode):
                raise ConfigError([Issue(file, key_node.start_mark.line + 1, display_path(path, None), "a key must be a plain value")])
            key = scalar(key_node)
            if not isinstance(key, str):
                key = str(key)
            if key in out:
                raise ConfigError([Issue(file, key_node.start_mark.line + 1, display_path(path + (key,), None), "duplicate key")])
            lines.by_path[path + (key,)] = key_node.start_mark.line + 1
            if type(value_node) is yaml.ScalarNode:  # the common case, without a call of its own
                out[key] = scalar(value_node)
            else:
                out[key] = _construct(value_node, path + (key,), lines, file, scalar)
        return out
    if isinstance(node, yaml.SequenceNode):
        items = node.value
        if len(items) > _LONG and all(type(v) is yaml.ScalarNode for v in items):
            lines.items[path] = [v.start_mark.line + 1 for v in items]
            return [scalar(v) for v in items]
        return [_construct(item, path + (i,), lines, file, scalar) for i, item in enumerate(items)]
    return scalar(node)


def _scalar_reader(file: str) -> Any:
    """A fresh scalar constructor (YAML 1.1 safe tags), for one read only."""
    constructor = yaml.constructor.SafeConstructor()

    def scalar(node: yaml.ScalarNode) -> Any:
        tag, value = node.tag, node.value
        if tag == _STR_TAG:
            return value  # what SafeConstructor.construct_yaml_str returns
        if tag == _INT_TAG and value.isascii() and value.isdigit() and (value[0] != "0" or value == "0") and len(value) <= _MAX_NUMBER:
            return int(value)  # a plain decimal (a leading 0 is YAML 1.1 octal: left to the constructor)
        if node.tag in _NUMBER_TAGS and len(node.value) > _MAX_NUMBER:
            raise ConfigError(
                [
                    Issue(
                        file, node.start_mark.line + 1, "", f"number literal too long ({len(node.value)} characters; at most {_MAX_NUMBER})"
                    )
                ]
            )
        try:
            return constructor.construct_object(node)
        finally:
            constructor.constructed_objects.clear()

    return scalar


def _codepoint(c: Any) -> str:
    code = c if isinstance(c, int) else ord(c) if isinstance(c, str) and len(c) == 1 else None
    return f"U+{code:04X}" if code is not None else repr(c)


def _tag(tag: str) -> str:
    return "!!" + tag[len("tag:yaml.org,2002:") :] if tag.startswith("tag:yaml.org,2002:") else tag


def _precount(text: str, name: str) -> None:
    """Refuse a long document with more than ``MAX_VALUES`` values from its event stream (no
    node tree is built; aliases are counted once here and in full later)."""
    n = 0
    for ev in yaml.parse(text, Loader=_Loader):
        if isinstance(ev, (yaml.ScalarEvent, yaml.CollectionStartEvent, yaml.AliasEvent)):
            n += 1
            if n > MAX_VALUES:
                raise ConfigError([Issue(name, ev.start_mark.line + 1, "", f"the document holds more than {MAX_VALUES:,} values")])


def read_yaml(path: str | Path) -> tuple[Any, Lines]:
    """Parse a YAML file into plain data and its line map; ``ConfigError`` on any problem."""
    name = str(path)
    try:
        raw = Path(path).read_bytes()
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise ConfigError([Issue(name, line, "", f"not UTF-8 text: byte 0x{raw[exc.start]:02x} at offset {exc.start}")]) from None
    except FileNotFoundError:
        raise ConfigError([Issue(name, None, "", "no such file")]) from None
    except IsADirectoryError:
        raise ConfigError([Issue(name, None, "", "is a directory, not a YAML file")]) from None
    except OSError as exc:
        raise ConfigError([Issue(name, None, "", f"cannot read: {exc.strerror or exc}")]) from None
    return parse_yaml(text, name)


def parse_yaml(text: str, name: str) -> tuple[Any, Lines]:
    """Parse YAML text (``name`` is used in error messages)."""
    lines = Lines(name)
    try:
        if len(text) > _PRECOUNT:
            _precount(text, name)
        node = yaml.compose(text, Loader=_Loader)
    except RecursionError:
        raise ConfigError([Issue(name, None, "", f"nesting deeper than {MAX_DEPTH} levels")]) from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark else None
        what = exc.problem or "invalid YAML"
        raise ConfigError([Issue(name, line, "", f"YAML syntax error: {what}")]) from None
    except yaml.reader.ReaderError as exc:
        line = text.count("\n", 0, exc.position) + 1 if isinstance(exc.position, int) else None
        raise ConfigError(
            [Issue(name, line, "", f"YAML cannot hold the character {_codepoint(exc.character)} (at offset {exc.position})")]
        ) from None
    except yaml.YAMLError as exc:
        raise ConfigError([Issue(name, None, "", f"YAML syntax error: {' '.join(str(exc).split())}")]) from None
    if node is None:
        raise ConfigError([Issue(name, 1, "", "the file is empty")])
    size = _expanded_size(node, name, {})
    if size > MAX_VALUES:
        raise ConfigError([Issue(name, 1, "", f"the document expands to {size:,} values (aliases?); at most {MAX_VALUES:,}")])
    try:
        data = _construct(node, (), lines, name, _scalar_reader(name))
    except yaml.constructor.ConstructorError as exc:
        mark = exc.problem_mark
        raise ConfigError([Issue(name, mark.line + 1 if mark else None, "", f"YAML error: {exc.problem}")]) from None
    except ValueError as exc:  # a value the constructor cannot build
        line = node.start_mark.line + 1
        raise ConfigError([Issue(name, line, "", f"YAML error: {' '.join(str(exc).split())[:200]}")]) from None
    return data, lines


def display_path(path: Path_, data: Any) -> str:
    """A dotted path for users: list items named by their ``name`` when they have one.

    ``('tasks', 1, 'period')`` reads ``tasks.t2.period`` (the spelling ``--set`` accepts) or
    ``tasks[1].period`` when the item has no name.
    """
    parts: list[str] = []
    node = data
    for seg in path:
        if isinstance(seg, int):
            item = node[seg] if isinstance(node, list) and 0 <= seg < len(node) else None
            name = item.get("name") if isinstance(item, dict) else None
            if isinstance(name, str) and name:
                parts.append(f".{name}" if parts else name)
            else:
                parts.append(f"[{seg}]")
            node = item
        else:
            parts.append(f".{seg}" if parts else str(seg))
            node = node.get(seg) if isinstance(node, dict) else None
    return "".join(parts)


def locate(lines: Lines, data: Any, path: Path_, message: str) -> Issue:
    """An ``Issue`` at ``path`` in the document ``data`` read with ``lines``."""
    file, line = lines.origin(path)
    return Issue(file, line, display_path(path, data), message)
