"""Empirical execution times: inline lists (each distinct literal converted once, items located)
and text files of numbers (one per line), exactly as the kernel draws them."""

from __future__ import annotations

import numpy as np
import pytest

import simparc

BASE = """
duration: 100 ms
cpus: [{name: c, scheduler: fixed_priority}]
tasks:
  - name: t
    cpu: c
    period: 10 ms
    wcet: 1 ms
    execution_time:
      distribution: empirical
      samples: SAMPLES
"""


def load(samples: str, tmp_path=None):
    text = BASE.replace("SAMPLES", samples)
    if tmp_path is None:
        return simparc.loads(text, "emp.yaml")
    f = tmp_path / "emp.yaml"
    f.write_text(text)
    return simparc.load(f)


def test_a_file_of_samples_reads_as_the_same_list_inline(tmp_path):
    values = [100, 250, 999, 400, 250]
    (tmp_path / "t.csv").write_text("# measured on the bench\nexec_us\n" + "\n".join(map(str, values)) + "\n")
    from_file = load("{file: t.csv, unit: us}", tmp_path)
    inline = load("[" + ", ".join(f"{v} us" for v in values) + "]")
    assert from_file.task("t").execution_time.samples == tuple(v * 1000 for v in values)
    assert from_file.task("t").execution_time.samples == inline.task("t").execution_time.samples
    a, b = simparc.simulate(from_file), simparc.simulate(inline)
    assert np.array_equal(a.jobs["finish"], b.jobs["finish"])  # the same draws


def test_a_column_of_a_csv_file_in_seconds(tmp_path):
    (tmp_path / "t.csv").write_text("run,exec\n1,0.0005\n2,0.00025\n")
    m = load("{file: t.csv, column: 1}", tmp_path)
    assert m.task("t").execution_time.samples == (500_000, 250_000)


@pytest.mark.parametrize(
    "content, spec, message",
    [
        (None, "{file: nope.csv, unit: us}", "no such file"),
        ("1\n-2\n", "{file: t.csv, unit: us}", "value -2.0 (number 2) is not a positive duration"),
        ("1\n2\n", "{file: t.csv, unit: parsec}", "unit: 'parsec' is not one of"),
        ("1\nabc\n3\n", "{file: t.csv}", "t.csv"),
        ("1\n", "{file: t.csv, unit: us, colour: red}", "unknown key 'colour'"),
    ],
)
def test_bad_sample_files_are_located_errors(tmp_path, content, spec, message):
    if content is not None:
        (tmp_path / "t.csv").write_text(content)
    with pytest.raises(simparc.ConfigError) as e:
        load(spec, tmp_path)
    (issue,) = e.value.issues
    assert issue.path == "tasks.t.execution_time.samples" and issue.line == 11 and message in issue.message, issue


def test_a_byte_order_mark_is_not_a_header(tmp_path):
    """Excel's "CSV UTF-8" starts the file with a BOM: the first value is still a value."""
    (tmp_path / "t.csv").write_bytes(b"\xef\xbb\xbf100\n200\n300\n")
    assert load("{file: t.csv, unit: us}", tmp_path).task("t").execution_time.samples == (100_000, 200_000, 300_000)
    (tmp_path / "t.csv").write_bytes(b"\xef\xbb\xbfexec_us\n100\n")
    assert load("{file: t.csv, unit: us}", tmp_path).task("t").execution_time.samples == (100_000,)


def test_a_file_of_a_header_only_is_one_located_error_and_no_warning(tmp_path, recwarn):
    (tmp_path / "t.csv").write_text("time_us\n")
    with pytest.raises(simparc.ConfigError) as e:
        load("{file: t.csv, unit: us}", tmp_path)
    (issue,) = e.value.issues
    assert issue.line == 11 and "holds no numbers" in issue.message
    assert not [w for w in recwarn if "loadtxt" in str(w.message)]


def test_an_inline_item_error_names_its_index_and_every_sample_above_the_wcet_is_counted():
    many = ", ".join(["100 us"] * 100 + ["7 parsec"])
    with pytest.raises(simparc.ConfigError) as e:
        load(f"[{many}]")
    assert "item 100:" in e.value.issues[0].message
    over = ", ".join(["100 us"] * 10 + ["2 ms"] * 3)
    with pytest.raises(simparc.ConfigError) as e:
        load(f"[{over}]")
    (issue,) = e.value.issues
    assert "item 10 exceeds the task's wcet (and 2 more)" in issue.message


def test_items_of_a_long_block_list_keep_their_lines():
    from simparc.yamlio import parse_yaml

    text = "xs:\n" + "".join(f"  - {i}\n" for i in range(200))
    data, lines = parse_yaml(text, "l.yaml")
    assert data["xs"] == list(range(200))
    assert lines.line(("xs", 0)) == 2 and lines.line(("xs", 150)) == 152
