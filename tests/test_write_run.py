"""write_run writes trace.json in a worker thread beside the other outputs: the same bytes as
the writers called one after the other; an error on either side is raised and leaves neither the
folder nor its temporary folder behind, and the worker is never left running."""

from __future__ import annotations

import threading
from pathlib import Path

import pytest

import simparc
from simparc.output import files
from simparc.output.files import write_jobs_csv, write_messages_csv, write_run
from simparc.output.trace import Cancelled, trace_size, trace_size_bound, write_chrome_trace

from .conftest import ROOT

MINIMAL = ROOT / "architecture" / "timing" / "minimal.yaml"


@pytest.fixture(scope="module")
def run() -> simparc.Result:
    return simparc.simulate(simparc.load(MINIMAL, ["duration=2 s"]))


def _workers() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name == "simparc-writer"]


def test_the_outputs_are_those_of_the_writers_one_after_the_other(run, tmp_path: Path) -> None:
    write_run(run, tmp_path / "o", plots=False)
    one = tmp_path / "one"
    one.mkdir()
    write_jobs_csv(run, one / "jobs.csv")
    write_messages_csv(run, one / "messages.csv")
    write_chrome_trace(run, one / "trace.json")
    for name in ("jobs.csv", "messages.csv", "trace.json"):
        assert (tmp_path / "o" / name).read_bytes() == (one / name).read_bytes(), name
    assert not _workers()


def test_an_error_writing_the_trace_is_raised_and_leaves_nothing(run, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(r, path, cancel=None, **kwargs):
        path.write_bytes(b'{"traceEvents":[')
        raise OSError("no space left on device")

    monkeypatch.setattr(files, "write_chrome_trace", broken)
    with pytest.raises(OSError, match="no space left"):
        write_run(run, tmp_path / "o", plots=False)
    assert list(tmp_path.iterdir()) == []
    assert not _workers()


def test_an_error_beside_the_trace_stops_it_and_leaves_nothing(run, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    started, stopped = threading.Event(), threading.Event()

    def slow_trace(r, path, cancel=None, **kwargs):
        started.set()
        assert cancel is not None and cancel.wait(30), "the worker was never asked to stop"
        stopped.set()
        raise Cancelled("trace.json: stopped")

    def broken_jobs(r, path):
        assert started.wait(30)
        raise OSError("no space left on device")

    monkeypatch.setattr(files, "write_chrome_trace", slow_trace)
    monkeypatch.setattr(files, "write_jobs_csv", broken_jobs)
    with pytest.raises(OSError, match="no space left"):  # the writer's error, not the stopped worker's
        write_run(run, tmp_path / "o", plots=False)
    assert stopped.is_set()
    assert list(tmp_path.iterdir()) == []
    assert not _workers()


def test_a_cancelled_trace_stops_at_its_next_chunk(run, tmp_path: Path) -> None:
    cancel = threading.Event()
    cancel.set()
    with pytest.raises(Cancelled):
        write_chrome_trace(run, tmp_path / "trace.json", cancel=cancel)


@pytest.mark.parametrize("name, duration", [("minimal.yaml", "2 s"), ("vortex_2cpu.yaml", "2 s"), ("can_davis2007.yaml", "1 s")])
def test_the_cheap_bound_is_above_the_trace_size_and_the_file(name: str, duration: str, tmp_path: Path) -> None:
    r = simparc.simulate(simparc.load(ROOT / "architecture" / "timing" / name, [f"duration={duration}"]))
    write_chrome_trace(r, tmp_path / "trace.json")
    bound = trace_size_bound(r)
    assert bound >= trace_size(r) >= (tmp_path / "trace.json").stat().st_size
    assert bound < 2 * trace_size(r)  # a bound, not a guess: close enough to skip the estimate
