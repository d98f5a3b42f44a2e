"""YAML reading that remembers where every value came from.

Errors must name the file and line of the offending key, so the loader returns the plain data
and a map from each value's path (keys and list indices, as pydantic reports ``loc``) to its line.

Hostile documents are refused before they are expanded: nesting deeper than ``MAX_DEPTH`` and
documents whose aliases expand to more than ``MAX_VALUES`` values (a "billion laughs") are
located errors. Every read has its own constructor: nothing is kept between reads.

Long flow lists of plain scalars (``samples: [412 us, 388 us, ...]``: thousands of items) are
split off the text before it is parsed (``_cut_long_lists``): each becomes an empty list in the
text given to the parser, every line break and indentation kept, and its items are resolved and
built once per distinct literal by the same resolver and constructor. Only items of a strict
plain-scalar form qualify; a list that does not land on a list node of the parsed text, or any
error while parsing the cut text, falls back to parsing the text as it is, so the data, lines
and errors are those of the ordinary parse.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from .collector import paused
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
            if kind is yaml.ScalarNode and implicit[0] and value and value[0] in _LETTERS:
                # a plain scalar led by a letter: only YAML 1.1's bool and null words are not
                # strings (the safe resolver's other patterns start with a digit, sign, dot,
                # '<', '=' or '~'): no regular expression to try
                tag = _WORD_TAGS.get(value, _STR_TAG)
            else:
                tag = super().resolve(kind, value, implicit)
            self._resolved[key] = tag
        return tag


_LETTERS = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ")
#: the plain words the safe resolver reads as something other than a string
_WORD_TAGS = {
    **dict.fromkeys("yes Yes YES no No NO true True TRUE false False FALSE on On ON off Off OFF".split(), "tag:yaml.org,2002:bool"),
    **dict.fromkeys("null Null NULL".split(), "tag:yaml.org,2002:null"),
}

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


#: a flow list of at least this many items is parsed by ``_cut_long_lists``
_FAST_ITEMS = 1000
#: an item of such a list: a plain scalar of letters, digits and ``_.+~/%-``, single words
#: separated by spaces, not starting with an indicator (a ``-`` only before a word character)
_FAST_ITEM = re.compile(r"(?:-(?=[0-9A-Za-z_.]))?[0-9A-Za-z_.+~][0-9A-Za-z_.+~/%-]*(?: +[0-9A-Za-z_.+~/%-]+)*")
_FAST_SEP = re.compile(r" *, *")


class _FastList:
    """A long flow list cut from the text: its items' literals and lines (1-based)."""

    __slots__ = ("built", "items", "lines")

    def __init__(self, items: list[str], lines: list[int]):
        self.items = items
        self.lines = lines
        self.built: list[Any] | None = None


def _split_items(s: str) -> list[str] | None:
    """The comma-separated items of one line of a flow list, if every one is of the strict form."""
    match = _FAST_ITEM.fullmatch
    items = s.split(", ")  # the usual spelling, fast; else any spaces around the commas
    if all(match(x) for x in dict.fromkeys(items)):
        return items
    items = _FAST_SEP.split(s)
    if all(match(x) for x in dict.fromkeys(items)):
        return items
    return None


def _fast_items(content: str, line: int) -> tuple[list[str], list[int], str] | None:
    """The items of a flow list's ``content`` (between its brackets, first line ``line``),
    their lines and the text that replaces the content (its line breaks and indentations); None
    when an item is not of the strict form (the list is then parsed as it is)."""
    if "\n" not in content:
        items = _split_items(content.strip(" "))
        return None if items is None else (items, [line] * len(items), "")
    parts = content.split("\n")
    items, lines, keep = [], [], []
    last = len(parts) - 1
    for k, seg in enumerate(parts):
        s = seg.strip(" ")
        if k:
            if not seg.startswith(" "):
                return None  # a line of the list must be indented
            keep.append("\n" + seg[: len(seg) - len(seg.lstrip(" "))])
        if k < last:
            if not s.endswith(","):
                return None  # a line break only after a comma
            s = s[:-1].rstrip(" ")
        got = _split_items(s) if s else None
        if got is None:
            return None
        items += got
        lines += [line + k] * len(got)
    return items, lines, "".join(keep)


def _cut_long_lists(text: str) -> tuple[str, dict[tuple[int, int], _FastList]]:
    """``text`` with each long flow list of plain scalars emptied (see the module's docstring),
    and those lists by the (line, column), 0-based, where their ``]`` ends in the new text."""
    found: list[tuple[int, _FastList]] = []  # (offset of the ']' in the new text, list)
    out: list[str] = []
    size = 0  # characters in ``out``
    at = 0  # text before this offset is in ``out``
    i = text.find("[")
    while i >= 0:
        j = text.find("]", i + 1)
        if j < 0:
            break
        inner = text.find("[", i + 1, j)
        if inner >= 0:
            i = inner  # nested: the inner one may be a long list
            continue
        content = text[i + 1 : j]
        if content.count(",") + 1 >= _FAST_ITEMS:
            got = _fast_items(content, text.count("\n", 0, i) + 1)
            if got is not None:
                items, lines, keep = got
                for piece in (text[at : i + 1], keep):
                    out.append(piece)
                    size += len(piece)
                found.append((size, _FastList(items, lines)))
                at = j
        i = text.find("[", j + 1)
    if not found:
        return text, {}
    out.append(text[at:])
    cut = "".join(out)
    cuts = {}
    for pos, fl in found:
        cuts[(cut.count("\n", 0, pos), pos + 1 - (cut.rfind("\n", 0, pos) + 1))] = fl
    return cut, cuts


def _placeholders(root: yaml.Node, cuts: dict[tuple[int, int], _FastList]) -> dict[int, _FastList] | None:
    """The parsed text's empty flow lists that stand for the cut lists, by node id; None when a
    cut list is not such a node or is a mapping key (the text is then parsed as it is)."""
    found: dict[int, _FastList] = {}
    seen: set[int] = set()
    stack = [root]
    while stack:
        node = stack.pop()
        if id(node) in seen:
            continue
        seen.add(id(node))
        if isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                if isinstance(k, yaml.SequenceNode) and (k.end_mark.line, k.end_mark.column) in cuts:
                    return None
                stack.append(k)
                stack.append(v)
        elif isinstance(node, yaml.SequenceNode):
            cut = cuts.get((node.end_mark.line, node.end_mark.column))
            if cut is not None and node.flow_style and not node.value:
                found[id(node)] = cut
            stack.extend(node.value)
    if len({id(c) for c in found.values()}) != len(cuts):
        return None
    return found


def _build_fast(cut: _FastList, scalar: Any, file: str) -> list[Any]:
    """The values of a cut list's items: each distinct literal resolved and built once, in the
    order of first occurrence (so the first item that fails is the one reported, at its line)."""
    if cut.built is not None:
        return list(cut.built)
    resolve = yaml.resolver.Resolver().resolve
    values: dict[str, Any] = {}
    items = cut.items
    first = yaml.Mark(file, 0, cut.lines[0] - 1, 0, None, None)
    for literal in dict.fromkeys(items):
        tag = resolve(yaml.ScalarNode, literal, (True, False))
        try:
            values[literal] = scalar(yaml.ScalarNode(tag, literal, first, first))
        except Exception:
            # again at the line of its first occurrence, for the error to name it
            mark = yaml.Mark(file, 0, cut.lines[items.index(literal)] - 1, 0, None, None)
            values[literal] = scalar(yaml.ScalarNode(tag, literal, mark, mark))
    cut.built = list(map(values.__getitem__, items))
    return list(cut.built)


def _expanded_size(node: yaml.Node, file: str, memo: dict[int, int], depth: int = 0, fast: dict[int, _FastList] | None = None) -> int:
    """Values ``node`` expands to (an alias counts as its whole target), checking the depth."""
    known = memo.get(id(node))
    if known is not None:
        return known
    if depth > MAX_DEPTH:
        raise ConfigError([Issue(file, node.start_mark.line + 1, "", f"nesting deeper than {MAX_DEPTH} levels")])
    n = 1
    cut = fast.get(id(node)) if fast else None
    if cut is not None:
        n += len(cut.items)
    elif isinstance(node, yaml.SequenceNode) and all(type(v) is yaml.ScalarNode for v in node.value):
        n += len(node.value)
    elif isinstance(node, yaml.MappingNode):
        for k, v in node.value:
            n += 1 if type(k) is yaml.ScalarNode else _expanded_size(k, file, memo, depth + 1, fast)
            n += 1 if type(v) is yaml.ScalarNode else _expanded_size(v, file, memo, depth + 1, fast)
    elif isinstance(node, yaml.SequenceNode):
        for v in node.value:
            n += _expanded_size(v, file, memo, depth + 1, fast)
    memo[id(node)] = n
    return n


def _construct(node: yaml.Node, path: Path_, lines: Lines, file: str, scalar: Any, fast: dict[int, _FastList] | None = None) -> Any:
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
                out[key] = _construct(value_node, path + (key,), lines, file, scalar, fast)
        return out
    if isinstance(node, yaml.SequenceNode):
        cut = fast.get(id(node)) if fast else None
        if cut is not None:
            lines.items[path] = cut.lines
            return _build_fast(cut, scalar, file)
        items = node.value
        if len(items) > _LONG and all(type(v) is yaml.ScalarNode for v in items):
            lines.items[path] = [v.start_mark.line + 1 for v in items]
            return [scalar(v) for v in items]
        return [_construct(item, path + (i,), lines, file, scalar, fast) for i, item in enumerate(items)]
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


def _precount(text: str, name: str, cuts: dict[tuple[int, int], _FastList] | None = None) -> None:
    """Refuse a long document with more than ``MAX_VALUES`` values from its event stream (no
    node tree is built; aliases are counted once here and in full later). The items of the
    lists cut from the text (``cuts``) count where their list ends (nothing is between)."""
    n = 0
    for ev in yaml.parse(text, Loader=_Loader):
        if isinstance(ev, (yaml.ScalarEvent, yaml.CollectionStartEvent, yaml.AliasEvent)):
            n += 1
            if n > MAX_VALUES:
                raise ConfigError([Issue(name, ev.start_mark.line + 1, "", f"the document holds more than {MAX_VALUES:,} values")])
        elif cuts and isinstance(ev, yaml.SequenceEndEvent):
            cut = cuts.get((ev.end_mark.line, ev.end_mark.column))
            if cut is not None:
                if n + len(cut.items) > MAX_VALUES:
                    line = cut.lines[MAX_VALUES - n]
                    raise ConfigError([Issue(name, line, "", f"the document holds more than {MAX_VALUES:,} values")])
                n += len(cut.items)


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
    """Parse YAML text (``name`` is used in error messages); the cyclic collector is paused
    meanwhile (``collector.paused``: the nodes of a long document set off full collections)."""
    with paused():
        return _parse_yaml(text, name)


def _parse_yaml(text: str, name: str) -> tuple[Any, Lines]:
    fast = None
    cut_text, cuts = _cut_long_lists(text)
    if cuts:
        try:
            if len(text) > _PRECOUNT:
                _precount(cut_text, name, cuts)
            root = yaml.compose(cut_text, Loader=_Loader)
        except Exception:  # any problem: the ordinary parse below reports it as it reads
            root = None
        if root is not None:
            fast = _placeholders(root, cuts)
        if fast is not None:
            return _build(root, name, fast)
    return _build(_compose(text, name), name, None)


def _compose(text: str, name: str) -> yaml.Node:
    """The node tree of ``text``; ``ConfigError`` for what cannot be parsed."""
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
        ctx = exc.context_mark
        if exc.context and ctx is not None and exc.problem_mark is not None and ctx.line != exc.problem_mark.line:
            # the mistake is often where the construct began (a missing '}' shows on the next line)
            what += f" ({exc.context} at line {ctx.line + 1})"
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
    return node


def _build(node: yaml.Node, name: str, fast: dict[int, _FastList] | None) -> tuple[Any, Lines]:
    """The plain data of a node tree and its line map (``fast``: the cut lists' nodes)."""
    lines = Lines(name)
    size = _expanded_size(node, name, {}, 0, fast)
    if size > MAX_VALUES:
        raise ConfigError([Issue(name, 1, "", f"the document expands to {size:,} values (aliases?); at most {MAX_VALUES:,}")])
    try:
        data = _construct(node, (), lines, name, _scalar_reader(name), fast)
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
