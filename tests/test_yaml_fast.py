"""Long flow lists cut from the text before parsing (``yamlio._cut_long_lists``) give the data,
lines and errors of the ordinary parse of the same text."""

from __future__ import annotations

import random

import pytest

from simparc import yamlio
from simparc.errors import ConfigError

#: literals of every kind the resolver tells apart (YAML 1.1: ints in bases, sexagesimal,
#: floats, booleans, nulls, timestamps, plain strings)
LITERALS = [
    "523 us",
    "1 ms",
    "12",
    "0",
    "017",
    "0x1F",
    "0o17",
    "1_000",
    "-3",
    "+4",
    "1.5",
    ".5",
    "-.inf",
    ".nan",
    "1e5",
    "1.0e+3",
    "true",
    "no",
    "On",
    "null",
    "~",
    "2001-12-14",
    "2001-12-14t21-59",
    "abc def",
    "5 Mbit/s",
    "10%",
    "a-b_c.d",
]


def ordinary(text: str, name: str = "f.yaml"):
    """The reference: the ordinary parse of the whole text, nothing cut."""
    try:
        data, lines = yamlio._build(yamlio._compose(text, name), name, None)
    except ConfigError as exc:
        return "error", [(i.file, i.line, i.path, i.message) for i in exc.issues]
    return data, lines.by_path, lines.items


def fast(text: str, name: str = "f.yaml"):
    try:
        data, lines = yamlio.parse_yaml(text, name)
    except ConfigError as exc:
        return "error", [(i.file, i.line, i.path, i.message) for i in exc.issues]
    return data, lines.by_path, lines.items


def same(text: str) -> None:
    got, want = fast(text), ordinary(text)
    assert got == want
    # the values' types too (1 == 1.0 == True)
    if got[0] != "error":
        assert repr(got[0]) == repr(want[0])


def items(rnd: random.Random, n: int, pool: list[str]) -> list[str]:
    return [rnd.choice(pool) for _ in range(n)]


def flow(its: list[str], rnd: random.Random, indent: int, lines: bool) -> str:
    if not lines:
        return "[" + ", ".join(its) + "]"
    out, row = [], []
    for x in its:
        row.append(x)
        if rnd.random() < 0.01:
            out.append(", ".join(row))
            row = []
    if row:
        out.append(", ".join(row))
    sep = "," + " " * rnd.randint(0, 2) + "\n" + " " * indent
    return "[" + sep.join(out) + "]"


def test_a_long_list_is_cut_and_read_as_the_ordinary_parse_reads_it():
    text = "a: 1\nsamples: [" + ", ".join(["523 us"] * 1500) + "]\nb: [x, y]\n"
    cut, cuts = yamlio._cut_long_lists(text)
    assert len(cuts) == 1 and len(cut) < 100
    assert cut.count("\n") == text.count("\n")
    data, lines = yamlio.parse_yaml(text, "f.yaml")
    assert data["samples"] == ["523 us"] * 1500 and data["b"] == ["x", "y"]
    assert lines.line(("samples", 1499)) == 2 and lines.line(("b",)) == 3
    same(text)


@pytest.mark.parametrize("seed", range(12))
def test_random_documents_match_the_ordinary_parse(seed):
    rnd = random.Random(seed)
    pool = rnd.sample(LITERALS, rnd.randint(1, len(LITERALS)))
    its = items(rnd, rnd.randint(1000, 3000), pool)
    multi = rnd.random() < 0.5
    body = flow(its, rnd, rnd.randint(1, 8), multi)
    layout = rnd.choice(["block", "flow_map", "nested", "anchor", "root", "seq_item"])
    if layout == "block":
        text = f"duration: 1 s\ntasks:\n  - name: t\n    samples: {body}\n    after: 3\n"
    elif layout == "flow_map":
        text = f"x: {{name: t, samples: {body}, tail: [1, 2]}}\ny: 2\n"
    elif layout == "nested":
        text = f"x: [[1, 2], {body}, [3]]\n"
    elif layout == "anchor":
        text = f"a: &s {body}\nb: *s\n"
    elif layout == "root":
        text = body + "\n"
    else:
        text = f"list:\n  - {body}\n  - other\n"
    cut, cuts = yamlio._cut_long_lists(text)
    assert len(cuts) == 1  # the fast path is taken
    assert yamlio._placeholders(yamlio._compose(cut, "f.yaml"), cuts) is not None
    same(text)


@pytest.mark.parametrize(
    "text",
    [
        # not a list node: inside quotes, a comment, a block scalar, a plain scalar
        'a: "[' + ", ".join(["1"] * 1200) + ']"\n',
        "a: 1 # [" + ", ".join(["1"] * 1200) + "]\n",
        "a: |\n  [" + ", ".join(["1"] * 1200) + "]\nb: 2\n",
        "a: see [" + ", ".join(["1"] * 1200) + "]\n",
        # a key (too long for an implicit key; a complex key)
        "[" + ", ".join(["1"] * 1200) + "]: v\n",
        "? [" + ", ".join(["1"] * 1200) + "]\n: v\n",
        # a syntax error before, inside and after the list
        "a: [1\nb: [" + ", ".join(["2"] * 1200) + "]\n",
        "a: [" + ", ".join(["2"] * 600 + ["{"] + ["3"] * 600) + "]\n",
        "a: [" + ", ".join(["2"] * 1200) + "]\nb: : :\n",
        "a: [" + ", ".join(["2"] * 1200) + "] x\n",
        # a number literal too long, an impossible date: at the item's line
        "a: [" + ",\n  ".join(["2"] * 1100 + ["1" * 70] + ["3"]) + "]\n",
        "a: [" + ", ".join(["2"] * 1100 + ["2001-13-45"]) + "]\n",
        # items with a colon (sexagesimal numbers, times) are left to the ordinary parse
        "a: [" + ", ".join(["12:30", "2001-12-14t21:59:43.10-05:00", "1"] * 400) + "]\n",
        # a tag on the list, a tab, an unindented line, a trailing comma, an empty item
        "a: !!seq [" + ", ".join(["2"] * 1200) + "]\n",
        "a: !x [" + ", ".join(["2"] * 1200) + "]\n",
        "a: [" + ",\t".join(["2"] * 1200) + "]\n",
        "a:\n  b: [" + ",\n".join(["2"] * 1200) + "]\n",
        "a: [" + ", ".join(["2"] * 1200) + ",]\n",
        "a: [" + ", ".join(["2"] * 600 + [""] + ["3"] * 600) + "]\n",
        # a character YAML cannot hold after the list (its offset is reported)
        "a: [" + ", ".join(["2"] * 1200) + "]\nb: \x07\n",
        # deeper than the nesting limit
        "a: " + "[" * 70 + ", ".join(["2"] * 1200) + "]" * 70 + "\n",
    ],
)
def test_edge_cases_match_the_ordinary_parse(text):
    same(text)


def test_too_many_values_are_refused_where_the_ordinary_parse_refuses_them(monkeypatch):
    monkeypatch.setattr(yamlio, "MAX_VALUES", 5000)
    monkeypatch.setattr(yamlio, "_PRECOUNT", 100)
    text = "a: [" + ", ".join(["2"] * 3000) + "]\nb: [" + ",\n  ".join(["3"] * 3000) + "]\n"
    got = fast(text)
    assert got[0] == "error" and got == ordinary(text)
    # values: the mapping, a, its list and 3,000 items, b, its list (value 3,005), then item j
    # of b (value 3,006 + j) on line 2 + j
    assert got[1][0][1] == 2 + (5001 - 3006)  # the line of the 5,001st value


def test_plain_words_resolve_as_the_safe_resolver_resolves_them():
    import random

    import yaml

    from simparc.yamlio import _Loader

    words = "yes Yes YES y n no NO on ON off true True TRUE false False null Null NULL nUll tRue oFF task_1 edf Infinity e10 ms".split()
    rnd = random.Random(1)
    for _ in range(5000):
        words.append(
            rnd.choice("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ")
            + "".join(rnd.choices("aelnorstuyEFLNORSTUY0123456789_-. :", k=rnd.randint(0, 6)))
        )
    ours, safe = _Loader(""), yaml.SafeLoader("")
    for implicit in ((True, False), (False, True)):
        assert [ours.resolve(yaml.ScalarNode, w, implicit) for w in words] == [safe.resolve(yaml.ScalarNode, w, implicit) for w in words]
