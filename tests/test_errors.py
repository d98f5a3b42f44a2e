"""Every kind of bad input gives a located one-line error, exit status 2, no traceback and no
output folder."""

from __future__ import annotations

import re

import pytest

import simparc

from .conftest import cli

GOOD = """\
duration: 1 s
cpus:
  - {name: cpu0, scheduler: fixed_priority}
devices:
  - {name: s, kind: sensor, period: 10 ms, irq: rx}
interrupts:
  - {name: rx, cpu: cpu0, handler: 10 us}
buses:
  - {name: b, kind: shared, bandwidth: 1 Mbit/s}
tasks:
  - {name: t1, cpu: cpu0, period: 7 ms, wcet: 1 ms, priority: 1}
  - {name: t2, cpu: cpu0, period: 12 ms, wcet: 3 ms, priority: 2}
messages:
  - {name: m, from: t1, to: t2, bus: b, size: 8 B}
"""


CASES = [
    # (what, replace this, by this, expected line, expected path, message pattern)
    (
        "yaml syntax",
        "  - {name: t1, cpu: cpu0, period: 7 ms, wcet: 1 ms, priority: 1}",
        "  - {name: t1, cpu: cpu0, period: [7 ms}",
        11,
        "",
        r"YAML syntax error",
    ),
    (
        "unclosed flow mapping: the line it opened on is named too",
        "  - {name: t1, cpu: cpu0, period: 7 ms, wcet: 1 ms, priority: 1}",
        "  - {name: t1, cpu: cpu0, period: 7 ms, wcet: 1 ms, priority: 1",
        12,
        "",
        r"YAML syntax error: did not find expected ',' or '}' \(while parsing a flow mapping at line 11\)",
    ),
    ("unknown key", "period: 7 ms, wcet", "perod: 7 ms, wcet", 11, "tasks.t1.perod", r"unknown key 'perod' \(did you mean 'period'\?\)"),
    ("a bare no as a name", "{name: t2,", "{name: no,", 12, "tasks[1].name", r"expected a string, not False: YAML reads a bare yes, no"),
    (
        "an empty name",
        "{name: t2,",
        "{name: ,",
        12,
        "tasks[1].name",
        r"tasks\[1\].name: expected a string, not an empty value \(or null\)$",
    ),
    (
        "a distribution without its kind",
        "wcet: 3 ms, priority: 2}",
        "wcet: 3 ms, priority: 2, execution_time: {min: 1 ms, max: 3 ms}}",
        12,
        "tasks.t2.execution_time",
        r"execution_time: required key 'distribution' is missing$",
    ),
    (
        "misspelled distribution",
        "wcet: 3 ms, priority: 2}",
        "wcet: 3 ms, priority: 2, execution_time: {distribution: unifrom, min: 1 ms, max: 3 ms}}",
        12,
        "tasks.t2.execution_time.distribution",
        r"unknown distribution 'unifrom' \(did you mean 'uniform'\?\); expected one of 'fixed', 'uniform'",
    ),
    ("unknown top-level key", "duration: 1 s", "duration: 1 s\nduraton: 2 s", 2, "duraton", r"unknown key 'duraton'"),
    ("wrong unit", "period: 7 ms", "period: 7 kg", 11, "tasks.t1.period", r"unit 'kg' is not a duration unit"),
    ("unit of another dimension", "period: 7 ms", "period: 7 B", 11, "tasks.t1.period", r"'B' is a size"),
    ("malformed quantity", "wcet: 1 ms, priority: 1", "wcet: fast, priority: 1", 11, "tasks.t1.wcet", r"malformed duration 'fast'"),
    ("wrong type", "priority: 1}", "priority: high}", 11, "tasks.t1.priority", r"expected a whole number, not .high."),
    (
        "unknown scheduler",
        "scheduler: fixed_priority}",
        "scheduler: rate_monotonic}",
        3,
        "cpus.cpu0.scheduler",
        r"'rate_monotonic' is not allowed",
    ),
    ("dangling cpu", "{name: t2, cpu: cpu0", "{name: t2, cpu: cpu1", 12, "tasks.t2.cpu", r"no cpu named 'cpu1' \(did you mean 'cpu0'\?\)"),
    ("dangling bus", "bus: b, size", "bus: vme, size", 14, "messages.m.bus", r"no bus named 'vme'"),
    (
        "tdma frame longer than its slot",
        "{name: b, kind: shared, bandwidth: 1 Mbit/s}",
        "{name: b, kind: tdma, bandwidth: 1 Mbit/s, overhead: 64 us, slots: [{owner: cpu0, length: 100 us}]}",
        14,
        "messages.m.size",
        # 64 bits at 1 Mbit/s and 64 us of overhead
        r"a frame takes 128 us, longer than the sender's longest slot on 'b' \(100 us\); lower frame_payload",
    ),
    ("dangling task", "from: t1, to: t2", "from: t1, to: t3", 14, "messages.m.to", r"no task named 't3'"),
    ("dangling interrupt", "irq: rx}", "irq: ready}", 5, "devices.s.irq", r"no interrupt named 'ready'"),
    (
        "dangling device",
        "wcet: 3 ms, priority: 2}",
        "wcet: 3 ms, priority: 2, reads: [sonar]}",
        12,
        "tasks.t2.reads[0]",
        r"no device or message named 'sonar'",
    ),
    (
        "dangling trigger",
        "{name: t2, cpu: cpu0, period: 12 ms,",
        "{name: t2, cpu: cpu0, trigger: nothing,",
        12,
        "tasks.t2.trigger",
        r"no interrupt, message or task named 'nothing'",
    ),
    ("duplicate name", "{name: t2, cpu: cpu0", "{name: t1, cpu: cpu0", 12, "tasks.t1.name", r"duplicate name 't1'"),
    ("zero period", "period: 7 ms", "period: 0 ms", 11, "tasks.t1.period", r"must be positive"),
    ("negative period", "period: 7 ms", "period: -7 ms", 11, "tasks.t1.period", r"must be positive"),
    ("zero duration", "duration: 1 s", "duration: 0 s", 1, "duration", r"must be positive"),
    ("missing required key", ", wcet: 1 ms, priority: 1}", ", priority: 1}", 11, "tasks.t1.wcet", r"required key is missing"),
    (
        "execution time above wcet",
        "wcet: 3 ms, priority: 2}",
        "wcet: 3 ms, priority: 2, execution_time: {distribution: uniform, min: 1 ms, max: 4 ms}}",
        12,
        "tasks.t2.execution_time.max",
        r"exceeds the task's wcet",
    ),
    (
        "unknown distribution",
        "wcet: 3 ms, priority: 2}",
        "wcet: 3 ms, priority: 2, execution_time: {distribution: gamma}}",
        12,
        "tasks.t2.execution_time.distribution",
        r"unknown distribution 'gamma'; expected one of",
    ),
    ("round robin without quantum", "scheduler: fixed_priority}", "scheduler: round_robin}", 3, "cpus.cpu0.scheduler", r"needs a quantum"),
    ("period and trigger", "period: 12 ms,", "period: 12 ms, trigger: rx,", 12, "tasks.t2.trigger", r"either a period or a trigger"),
    (
        "bad code reference",
        "wcet: 3 ms, priority: 2}",
        "wcet: 3 ms, priority: 2, code: 'nosuchmodule:Thing'}",
        12,
        "tasks.t2.code",
        r"cannot import 'nosuchmodule:Thing'",
    ),
]


@pytest.mark.parametrize("what, old, new, line, path, pattern", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_located(tmp_path, what, old, new, line, path, pattern):
    assert old in GOOD, what
    f = tmp_path / "arch.yaml"
    f.write_text(GOOD.replace(old, new, 1), encoding="utf-8")
    out = tmp_path / "out"
    p = cli("run", str(f), "-o", str(out), "--no-plots")
    assert p.returncode == 2, p.stderr
    assert "Traceback" not in p.stderr
    first = p.stderr.splitlines()[0]
    prefix = f"{f}:{line}: " + (f"{path}: " if path else "")
    assert first.startswith(prefix), first
    assert re.search(pattern, first), first
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [f]  # nothing half-written beside it either


def test_good_file_validates(tmp_path):
    f = tmp_path / "arch.yaml"
    f.write_text(GOOD, encoding="utf-8")
    p = cli("validate", str(f))
    assert p.returncode == 0 and "ok" in p.stdout, p.stderr


def test_missing_file(tmp_path):
    p = cli("run", str(tmp_path / "nope.yaml"))
    assert p.returncode == 2 and p.stderr.strip() == f"{tmp_path / 'nope.yaml'}: no such file"


def test_empty_file(tmp_path):
    f = tmp_path / "empty.yaml"
    f.write_text("# nothing here\n", encoding="utf-8")
    p = cli("validate", str(f))
    assert p.returncode == 2 and p.stderr.strip() == f"{f}:1: the file is empty"


def test_bad_override_names_the_path(tmp_path):
    f = tmp_path / "arch.yaml"
    f.write_text(GOOD, encoding="utf-8")
    p = cli("run", str(f), "--set", "tasks.t9.period=5ms", "-o", str(tmp_path / "o"))
    assert p.returncode == 2 and p.stderr.startswith("--set: tasks.t9.period: no item named 't9' in tasks"), p.stderr
    p = cli("analyze", str(f), "--set", "tasks.t1.period=5 kg")
    assert p.returncode == 2 and p.stderr.startswith("--set: tasks.t1.period: unit 'kg' is not a duration unit"), p.stderr
    # items by index: GOOD has two tasks
    from simparc.config import load

    assert load(f, ["tasks.1.period=5ms"]).tasks[1].period == 5_000_000
    p = cli("validate", str(f), "--set", "tasks.7.period=5ms")
    assert (
        p.returncode == 2
        and p.stderr.strip() == "--set: tasks.7.period: no item named '7' in tasks (items are addressed by name, or by index 0 to 1)"
    )


def test_override_applies(tmp_path):
    f = tmp_path / "arch.yaml"
    f.write_text(GOOD, encoding="utf-8")
    p = cli("run", str(f), "--set", "tasks.t2.wcet=2ms", "--json", "--no-plots", "-o", str(tmp_path / "o"))
    assert p.returncode == 0, p.stderr
    import json

    # R2 = 2 + ceil(R2 / 7) * 1 + ceil(R2 / 10) * 0.01 (the sensor's ISR) = 3.01 ms
    assert json.loads(p.stdout)["tasks"]["t2"]["response_time"]["max"] == 0.00301


def test_bad_window(tmp_path):
    f = tmp_path / "arch.yaml"
    f.write_text(GOOD, encoding="utf-8")
    p = cli("run", str(f), "--window", "5ms:1ms", "-o", str(tmp_path / "o"))
    assert p.returncode == 2 and "--window" in p.stderr and not (tmp_path / "o").exists()


def test_overload_is_a_warning_not_an_error(tmp_path):
    f = tmp_path / "arch.yaml"
    f.write_text(GOOD.replace("wcet: 3 ms, priority: 2", "wcet: 11 ms, priority: 2"), encoding="utf-8")
    p = cli("validate", str(f))
    assert p.returncode == 0 and "overloaded" in p.stderr


def test_an_empty_output_folder_name_is_an_error(tmp_path):
    f = tmp_path / "arch.yaml"
    f.write_text(GOOD, encoding="utf-8")
    p = cli("run", str(f), "-o", "", "--no-plots")
    assert p.returncode == 2 and p.stderr.strip() == "error: -o: an empty folder name (leave -o out for the default, out/<name>)"


def test_a_repeated_name_is_one_error_naming_the_first_by_line():
    """References resolve to the first of two same-named tasks (the one the error names): the
    second, on a CPU off the message's bus, used to make the message an error too."""
    text = (
        "duration: 100 ms\ncpus:\n  - {name: a, scheduler: fixed_priority}\n  - {name: b, scheduler: fixed_priority}\n"
        "  - {name: c, scheduler: fixed_priority}\n"
        "buses: [{name: can0, kind: can, bandwidth: 1 Mbit/s, cpus: [a, b]}]\ntasks:\n"
        "  - {name: t0, cpu: a, period: 10 ms, wcet: 1 ms}\n  - {name: t1, cpu: b, period: 10 ms, wcet: 1 ms}\n"
        "  - {name: t0, cpu: c, period: 10 ms, wcet: 1 ms}\n"
        "messages: [{name: m0, from: t0, to: t1, bus: can0, size: 8 B}]\n"
    )
    with pytest.raises(simparc.ConfigError) as e:
        simparc.loads(text, "dup.yaml")
    (issue,) = e.value.issues
    assert (issue.line, issue.path) == (10, "tasks.t0.name") and issue.message == "duplicate name 't0' (also tasks[0], line 8)"
