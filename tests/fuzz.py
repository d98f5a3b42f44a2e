"""A structured mutator of architecture files, for the property-based test in ``test_fuzz.py``
and for a campaign that prints its outcome table (``python -m tests.fuzz -n 2000``).

A mutant starts from a shipped file, applies a few data-level operations (delete, duplicate or
retype a key, extreme or malformed quantities, dangling names) to the parsed document, and then
text-level operations (aliases, tags, deep nesting, tabs, a BOM, CRLF line ends, truncation,
stray bytes) to its YAML text.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import copy
import io
import json
import random
import re
import resource
import signal
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = sorted(p for p in (ROOT / "architecture").rglob("*.yaml") if p.parent.name != "studies")
STUDIES = sorted((ROOT / "architecture" / "studies").glob("*.yaml"))

ODD_VALUES: list[Any] = [
    None,
    True,
    0,
    -1,
    1.5,
    10**30,
    "",
    "abc",
    [],
    {},
    [1, 2],
    {"x": 1},
    "7 kg",
    "1e400 s",
    "1e400",
    "-5 ms",
    "0 ns",
    "1e-30 s",
    "9e18 ns",
    "4e18 ns",
    "\uff17 ms",
    "5 \u03bcs",
    "1e999999999",
    float("inf"),
    float("nan"),
    1e308,
    -0.0,
    "nosuch",
    "1 bit",
    "1e-9",
    "x" * 300,
    "../victim",
    "a/b",
]


def _paths(doc: Any, prefix: tuple = ()) -> Iterator[tuple]:
    """Every path to a value in a document of dicts and lists."""
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield (*prefix, k)
            yield from _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield (*prefix, i)
            yield from _paths(v, (*prefix, i))


def _parent(doc: Any, path: tuple) -> Any:
    for seg in path[:-1]:
        doc = doc[seg]
    return doc


def _names(doc: Any) -> list[str]:
    return [v for p in _paths(doc) if p[-1] == "name" and isinstance(v := _parent(doc, p)[p[-1]], str)]


def op_delete(doc: Any, rnd: random.Random) -> None:
    paths = list(_paths(doc))
    if paths:
        p = rnd.choice(paths)
        parent = _parent(doc, p)
        del parent[p[-1]]


def op_retype(doc: Any, rnd: random.Random) -> None:
    paths = list(_paths(doc))
    if paths:
        p = rnd.choice(paths)
        _parent(doc, p)[p[-1]] = copy.deepcopy(rnd.choice(ODD_VALUES))


def op_dangle(doc: Any, rnd: random.Random) -> None:
    """Rename one item, leaving every reference to it dangling (or point a reference nowhere)."""
    paths = [p for p in _paths(doc) if isinstance(_parent(doc, p)[p[-1]], str)]
    if paths:
        p = rnd.choice(paths)
        _parent(doc, p)[p[-1]] = rnd.choice(["nosuch", *_names(doc)]) if _names(doc) else "nosuch"


def op_duplicate_item(doc: Any, rnd: random.Random) -> None:
    lists = [p for p in _paths(doc) if isinstance(_parent(doc, p)[p[-1]], list) and _parent(doc, p)[p[-1]]]
    if lists:
        seq = _parent(doc, p := rnd.choice(lists))[p[-1]]
        seq.append(copy.deepcopy(seq[rnd.randrange(len(seq))]))


def op_add_key(doc: Any, rnd: random.Random) -> None:
    maps = [()] + [p for p in _paths(doc) if isinstance(_parent(doc, p)[p[-1]], dict)]
    p = rnd.choice(maps)
    target = doc if p == () else _parent(doc, p)[p[-1]]
    target[rnd.choice(["perod", "extra", "name", "period", "seed", "duration", "wcet"])] = copy.deepcopy(rnd.choice(ODD_VALUES))


def op_huge_list(doc: Any, rnd: random.Random) -> None:
    paths = list(_paths(doc))
    if paths:
        p = rnd.choice(paths)
        _parent(doc, p)[p[-1]] = [rnd.choice([1, "1 ms", None])] * rnd.choice([100, 20_000])


_NUMBER = re.compile(r"^\s*([-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?)(.*)$")


def op_scale(doc: Any, rnd: random.Random) -> None:
    """Scale a number, or the number of a quantity, keeping its unit: plausible-looking values
    at the edges (zero, negative, tiny, huge)."""
    paths = [
        p
        for p in _paths(doc)
        if (isinstance(v := _parent(doc, p)[p[-1]], (int, float)) and not isinstance(v, bool)) or (isinstance(v, str) and _NUMBER.match(v))
    ]
    if not paths:
        return
    p = rnd.choice(paths)
    v = _parent(doc, p)[p[-1]]
    factor = rnd.choice([0, -1, 1e-12, 1e-6, 1e-3, 0.5, 2, 10, 1e3, 1e6, 1e12, 1e20])
    if isinstance(v, str):
        m = _NUMBER.match(v)
        assert m is not None
        _parent(doc, p)[p[-1]] = f"{float(m.group(1)) * factor:g}{m.group(2)}"
    else:
        _parent(doc, p)[p[-1]] = v * factor


DATA_OPS: dict[str, Callable[[Any, random.Random], None]] = {
    "scale": op_scale,
    "scale2": op_scale,
    "delete": op_delete,
    "retype": op_retype,
    "dangle": op_dangle,
    "duplicate_item": op_duplicate_item,
    "add_key": op_add_key,
    "huge_list": op_huge_list,
}


def t_duplicate_line(text: str, rnd: random.Random) -> str:
    lines = text.splitlines(keepends=True)
    i = rnd.randrange(len(lines))
    return "".join(lines[: i + 1] + [lines[i]] + lines[i + 1 :])


def t_alias_bomb(text: str, rnd: random.Random) -> str:
    levels = rnd.choice([3, 9])
    out = ['z0: &z0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n']
    for k in range(1, levels):
        out.append(f"z{k}: &z{k} [" + ",".join([f"*z{k - 1}"] * 9) + "]\n")
    return "".join(out) + text


def t_tag(text: str, rnd: random.Random) -> str:
    tag = rnd.choice(
        ["!!python/object/apply:os.system ['true']", "!custom 3", "!!binary aGVsbG8=", "!!timestamp 2001-12-14", "!!set {a, b}"]
    )
    return text + f"\nextra_tagged: {tag}\n"


def t_deep(text: str, rnd: random.Random) -> str:
    n = rnd.choice([70, 2000, 50_000])
    return text + "\ndeep: " + "[" * n + "]" * n + "\n"


def t_tabs(text: str, rnd: random.Random) -> str:
    return re.sub(r"^  ", "\t", text, count=rnd.randint(1, 5), flags=re.M)


def t_bom(text: str, rnd: random.Random) -> str:
    return "\ufeff" + text


def t_crlf(text: str, rnd: random.Random) -> str:
    return text.replace("\n", "\r\n")


def t_truncate(text: str, rnd: random.Random) -> str:
    return text[: rnd.randrange(len(text) + 1)]


def t_stray(text: str, rnd: random.Random) -> str:
    i = rnd.randrange(len(text) + 1)
    return text[:i] + rnd.choice(["\x00", "\x1b", "\ufffd", "{", "]", ":", "&a", "*a", "'", '"', "%", "@", "\u00a0"]) + text[i:]


def t_anchor_reuse(text: str, rnd: random.Random) -> str:
    return text + "\nx1: &shared {name: t9, cpu: cpu0}\nx2: *shared\n"


TEXT_OPS: dict[str, Callable[[str, random.Random], str]] = {
    "duplicate_line": t_duplicate_line,
    "alias_bomb": t_alias_bomb,
    "tag": t_tag,
    "deep": t_deep,
    "tabs": t_tabs,
    "bom": t_bom,
    "crlf": t_crlf,
    "truncate": t_truncate,
    "stray": t_stray,
    "anchor": t_anchor_reuse,
}


def mutate(source: Path, rnd: random.Random, n_data: int, n_text: int) -> tuple[bytes, list[str]]:
    """A mutant of ``source`` and the names of the operations applied."""
    doc = yaml.safe_load(source.read_text(encoding="utf-8"))
    done = []
    for _ in range(n_data):
        name = rnd.choice(sorted(DATA_OPS))
        DATA_OPS[name](doc, rnd)
        done.append(name)
    text = yaml.safe_dump(doc, sort_keys=False, allow_unicode=True) if n_data else source.read_text(encoding="utf-8")
    for _ in range(n_text):
        name = rnd.choice(sorted(TEXT_OPS))
        text = TEXT_OPS[name](text, rnd) if text else text
        done.append(name)
    return text.encode("utf-8", errors="surrogatepass"), done


class Timeout(Exception):
    """An example ran longer than its time bound."""


@contextlib.contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    """Raise ``Timeout`` in the main thread after ``seconds``."""

    def on_alarm(_sig: int, _frame: Any) -> None:
        raise Timeout(f"over {seconds} s")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def cli_in_process(*args: str) -> tuple[int, str, str]:
    """Run the ``simparc`` command line in this process: exit status, stdout, stderr.

    An exception escaping the command (a traceback for a user) propagates.
    """
    from simparc.cli import main

    out, err = io.StringIO(), io.StringIO()
    code: Any = 0
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main.main(list(args), prog_name="simparc", standalone_mode=True)
        except SystemExit as exc:
            code = exc.code
    if code is None:
        code = 0
    return (code if isinstance(code, int) else 1), out.getvalue(), err.getvalue()


def _tree(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


def check_mutant(data: bytes, name: str, time_bound: float = 30.0) -> str:
    """Validate and run a mutant; the outcome (``error`` or ``ok``), or raise ``AssertionError``
    naming what broke a rule: an exit status other than 0 or 2, a traceback, a hang, a file
    written outside the output folder, an output folder after exit 2 that is not marked incomplete."""
    with tempfile.TemporaryDirectory() as d:
        work = Path(d)
        f = work / f"{name}.yaml"
        f.write_bytes(data)
        out = work / "out_dir"
        with time_limit(time_bound):
            code, _, err = cli_in_process("validate", str(f))
        assert code in (0, 2), f"validate exit {code}: {err[-2000:]}"
        assert "Traceback" not in err, err[-2000:]
        if code == 2:
            assert err.strip(), "exit 2 with no message"
            located = re.compile(rf"^({re.escape(str(f))}:\d+: |--set: )")
            unlocated = [ln for ln in err.splitlines() if ln.strip() and not located.match(ln)]
            if unlocated:
                raise Unlocated(unlocated[0][:300])
        before = _tree(work)
        with time_limit(time_bound):
            rcode, _, rerr = cli_in_process("run", str(f), "-o", str(out), "--no-plots", "--set", "duration=20ms")
        assert rcode in (0, 2), f"run exit {rcode}: {rerr[-2000:]}"
        assert "Traceback" not in rerr, rerr[-2000:]
        after = _tree(work)
        outside = {p for p in after - before if not p.startswith("out_dir")}
        assert not outside, f"files written outside the output folder: {sorted(outside)[:5]}"
        if rcode == 2 and out.exists():  # only a run stopped by a fault at run time keeps its outputs
            summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
            assert summary.get("complete") is False, "a complete-looking output folder after exit 2"
        return "error" if code == 2 or rcode == 2 else "ok"


def check_study_mutant(data: bytes, name: str, time_bound: float = 30.0) -> str:
    """Load a mutant study file (beside a copy of the shipped architecture files, so that its
    relative ``architecture:`` path resolves): ``ok``, or ``error`` for a ``ConfigError`` whose
    every issue names a line; anything else raises (a traceback, ``Unlocated``, ``Timeout``)."""
    import shutil

    from simparc.errors import ConfigError
    from simparc.study import load_study

    with tempfile.TemporaryDirectory() as d:
        arch = Path(d) / "architecture"
        shutil.copytree(ROOT / "architecture", arch, ignore=shutil.ignore_patterns("*.fmu", "build"))
        f = arch / "studies" / f"{name}.yaml"
        f.write_bytes(data)
        try:
            with time_limit(time_bound):
                load_study(f)
        except ConfigError as exc:
            for issue in exc.issues:
                if issue.line is None and issue.file == str(f):
                    raise Unlocated(str(issue)[:300]) from None
            return "error"
        return "ok"


class Unlocated(Exception):
    """A validation error without the file and line it is about."""


def max_rss_mb() -> float:
    """Peak resident memory of this process, MB."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def campaign(n: int, seed: int, memory_mb: float = 1000.0) -> int:
    """Run ``n`` mutants and print the outcome table; the number of rule violations."""
    rnd = random.Random(seed)
    table: collections.Counter[str] = collections.Counter()
    broken = []
    t0 = time.monotonic()
    for i in range(n):
        study = i % 10 == 9 and bool(STUDIES)  # one mutant in ten is a study file
        src = rnd.choice(STUDIES if study else SHIPPED)
        data, ops = mutate(src, rnd, rnd.randint(0, 3), rnd.randint(0, 2))
        rss0 = max_rss_mb()
        try:
            table[(check_study_mutant if study else check_mutant)(data, src.stem)] += 1
            if max_rss_mb() - rss0 > memory_mb:
                table["memory blowup"] += 1
                broken.append((i, src.name, ops, f"peak RSS grew by {max_rss_mb() - rss0:.0f} MB"))
        except Timeout as exc:
            table["hang"] += 1
            broken.append((i, src.name, ops, str(exc)))
        except Unlocated as exc:
            table["unlocated"] += 1
            broken.append((i, src.name, ops, f"unlocated: {exc}"))
        except AssertionError as exc:
            table["rule broken"] += 1
            broken.append((i, src.name, ops, str(exc).splitlines()[-1][:300] if str(exc) else "assertion"))
        except Exception as exc:  # a traceback a user would have seen
            table["traceback"] += 1
            broken.append((i, src.name, ops, f"{type(exc).__name__}: {exc}"[:300]))
    print(
        f"{n} mutants of {len(SHIPPED)} shipped architecture files and {len(STUDIES)} study files (one in ten), seed {seed}, {time.monotonic() - t0:.0f} s, peak RSS {max_rss_mb():.0f} MB"
    )
    print("| outcome | count |\n|---|---|")
    for k in ("error", "ok", "traceback", "hang", "memory blowup", "unlocated", "rule broken"):
        print(f"| {k} | {table[k]} |")
    for b in broken[:50]:
        print("  ", *b)
    return len(broken)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=500)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    sys.exit(1 if campaign(a.n, a.seed) else 0)
