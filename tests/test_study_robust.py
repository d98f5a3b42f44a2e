"""Studies and margins under a user's own model: respelled values keep their runs, worker counts
are capped, a dead worker fails only its runs, categorical parameters are plotted, metrics must
name values, duplicate points are refused, failed runs give exit status 1, a second Ctrl-C stops
the workers at once; margin with a null metric or a threshold with a unit."""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from simparc.errors import ConfigError
from simparc.margin import parse_criterion
from simparc.study import MAX_WORKERS_PER_CORE, WORKER_DIED, load_study, metric_problems, worker_count

from .conftest import ROOT
from .test_study_trust import _restart_line, _rows

ARCH = """\
name: loop
duration: {duration}
cpus:
  - {{name: cpu, scheduler: fixed_priority}}
devices:
  - {{name: sensor, kind: sensor, sensor: x, period: 100 ms}}
  - {{name: drive, kind: actuator, inputs: [u]}}
tasks:
  - {{name: controller, cpu: cpu, period: 100 ms, wcet: 20 ms, reads: [sensor], writes: [drive],
     code: "{module}:Law", params: {{gain: 5.0, mode: ok}}}}
plant:
  model: plant.reference:Integrator
  initial: {{x: 1.0}}
  sensors:
    x: {{kind: state, signal: x}}
  record: 100 ms
"""

# a controller that misbehaves on demand: params.mode
CODE = """\
import os


class Law:
    def __init__(self, gain=1.0, mode="ok"):
        self.gain, self.mode = gain, mode

    def step(self, t, inputs):
        if self.mode == "osexit" and t > 0.5:
            os._exit(0)  # the worker process dies
        if self.mode == "raise" and t > 0.5:
            raise RuntimeError("broken on purpose")
        y = inputs.get("sensor")
        return {"drive": None if y is None else -self.gain * float(y)}
"""


def _setup(tmp_path: Path, name: str, vary: str, metrics: str = "[control.growth]", duration: str = "3 s", extra: str = "") -> Path:
    (tmp_path / f"{name}.py").write_text(CODE, encoding="utf-8")
    (tmp_path / "arch.yaml").write_text(ARCH.format(duration=duration, module=name), encoding="utf-8")
    study = tmp_path / "study.yaml"
    study.write_text(f"architecture: arch.yaml\nvary:\n{vary}{extra}metrics: {metrics}\n", encoding="utf-8")
    return study


def _env(tmp_path: Path) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)])}


def _sweep(tmp_path: Path, study: Path, *extra: str, jobs: str = "2") -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "simparc.cli", "sweep", str(study), "-o", str(tmp_path / "o"), "-j", jobs, *extra],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=_env(tmp_path),
    )


def _margin(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "simparc.cli", "margin", str(tmp_path / "arch.yaml"), *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=_env(tmp_path),
    )


def test_respelled_values_keep_their_runs_and_stray_files_are_counted(tmp_path, monkeypatch):
    study = _setup(tmp_path, "spell_code", "  tasks.controller.wcet: [20 ms, 30 ms]\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    keys = [r.key for r in load_study(study).runs]
    study.write_text(study.read_text().replace("[20 ms, 30 ms]", "[0.02, 30000 us]"), encoding="utf-8")
    assert [r.key for r in load_study(study).runs] == keys  # the run's identity is its validated values
    study.write_text(study.read_text().replace("[0.02, 30000 us]", "[20 ms, 30 ms]"), encoding="utf-8")
    assert _sweep(tmp_path, study).returncode == 0
    runs = tmp_path / "o" / "runs"
    before = {f.name: f.stat().st_mtime_ns for f in runs.glob("*.json")}
    study.write_text(study.read_text().replace("[20 ms, 30 ms]", "[0.02, 0.03]"), encoding="utf-8")
    p = _sweep(tmp_path, study)
    assert p.returncode == 0, p.stderr
    assert _restart_line(p) == "restart: 2 kept, 0 redone, 0 retried after a failure, 0 new"
    assert {f.name: f.stat().st_mtime_ns for f in runs.glob("*.json")} == before
    assert [r["tasks.controller.wcet"] for r in _rows(tmp_path / "o")] == ["0.02", "0.03"]  # the current spelling
    # a value replaced: its old run file stays, is counted, and is not in the table
    study.write_text(study.read_text().replace("[0.02, 0.03]", "[0.02, 0.04]"), encoding="utf-8")
    p = _sweep(tmp_path, study)
    assert p.returncode == 0, p.stderr
    assert _restart_line(p) == (
        "restart: 1 kept, 0 redone, 0 retried after a failure, 1 new; "
        "1 run file is not part of this grid (left in runs/, not in results.csv)"
    )
    assert len(list(runs.glob("*.json"))) == 3 and len(_rows(tmp_path / "o")) == 2


def test_duplicate_grid_points_are_an_error(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    study = _setup(tmp_path, "dup_code", "  seed: [3, 3]\n")
    with pytest.raises(ConfigError) as e:
        load_study(study)
    assert str(e.value) == f"{study}:3: vary.seed[1]: duplicate grid point seed = 3: points 1 and 2 are the same run; remove one"
    study = _setup(tmp_path, "dup_code", "  tasks.controller.wcet: [20 ms, 30 ms, 0.02]\n  tasks.controller.params.gain: [1, 2]\n")
    with pytest.raises(ConfigError, match=r"study.yaml:3: vary.tasks.controller.wcet\[2\]: duplicate grid point .*points 1 and 5"):
        load_study(study)
    p = _sweep(tmp_path, study)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and not (tmp_path / "o").exists()
    # numbers that compare equal are one run (a report would give both one label)
    study = _setup(tmp_path, "dup_code", "  tasks.controller.params.gain: [15, 2, 15.0]\n")
    with pytest.raises(
        ConfigError, match=r"vary.tasks.controller.params.gain\[2\]: duplicate grid point .*points 1 and 3 are the same run"
    ):
        load_study(study)


def test_worker_count_is_capped_and_must_be_positive(tmp_path):
    assert worker_count(100000, 2, cores=8) == 2
    assert worker_count(100000, 1000, cores=8) == MAX_WORKERS_PER_CORE * 8
    assert worker_count(None, 1000, cores=3) == 3
    for bad in (0, -1):
        with pytest.raises(ValueError, match="at least 1"):
            worker_count(bad, 2)
    study = _setup(tmp_path, "jobs_code", "  tasks.controller.params.gain: [4.0, 5.0]\n")
    for bad in ("0", "-1"):
        p = _sweep(tmp_path, study, jobs=bad)
        assert p.returncode == 2 and p.stderr.strip() == f"error: -j/--jobs must be at least 1, not {bad}", p.stderr
    assert not (tmp_path / "o").exists()
    t = time.monotonic()
    p = _sweep(tmp_path, study, jobs="100000")
    assert p.returncode == 0, p.stderr
    assert time.monotonic() - t < 30


def test_a_dead_worker_fails_its_run_and_the_study_goes_on(tmp_path):
    study = _setup(tmp_path, "die_code", "  tasks.controller.params.mode: [ok, osexit, raise, fine]\n")
    p = _sweep(tmp_path, study, jobs="1")  # one worker: only the dying run is in flight
    assert p.returncode == 1 and "Traceback" not in p.stderr, p.stderr
    assert "4 runs, 2 failed" in p.stdout
    rows = _rows(tmp_path / "o")
    assert [r["tasks.controller.params.mode"] for r in rows] == ["ok", "osexit", "raise", "fine"]
    assert rows[1]["error"] == WORKER_DIED and "broken on purpose" in rows[2]["error"]
    assert rows[0]["error"] == rows[3]["error"] == "" and float(rows[3]["control.growth"]) < 1  # after the pool was renewed
    report = (tmp_path / "o" / "report.md").read_text()
    assert "| ok |" in report and "| fine |" in report  # a categorical parameter in the table
    assert (tmp_path / "o" / "control_growth__vs__tasks_controller_params_mode.png").stat().st_size > 0
    # with two workers the other run in flight fails too; the rest go on
    p = _sweep(tmp_path, study)
    assert p.returncode == 1, p.stderr
    assert _rows(tmp_path / "o")[1]["error"] == WORKER_DIED and "Traceback" not in p.stderr


def test_categorical_parameters_beside_numeric_ones_are_plotted(tmp_path):
    study = _setup(
        tmp_path, "cat_code", "  tasks.controller.code: [cat_code:Law, cat_code2:Law]\n  tasks.controller.params.gain: [4.0, 6.0]\n"
    )
    (tmp_path / "cat_code2.py").write_text(CODE, encoding="utf-8")
    p = _sweep(tmp_path, study)
    assert p.returncode == 0, p.stderr
    out = tmp_path / "o"
    assert (out / "control_growth__vs__tasks_controller_code.png").exists()
    assert (out / "control_growth__heatmap.png").exists()
    assert "| cat_code2:Law | 6 |" in (out / "report.md").read_text()


def test_a_metric_must_name_a_value(tmp_path):
    summary = {"tasks": {"pid": {"cpu": "ctl", "jobs": 3, "response_time": {"min": 0.1, "max": 0.2}}}, "control": {"t": None}}
    problems = metric_problems(summary, ["tasks.pid", "tasks.pid.cpu", "tasks.pid.jobs", "control.t"])
    assert problems == {
        "tasks.pid": "'tasks.pid' is a section, not a value; did you mean 'tasks.pid.response_time.max'? "
        "(values under it: jobs, response_time.min, response_time.max)",
        "tasks.pid.cpu": "'tasks.pid.cpu' is text (\"ctl\"), not a number; a metric must name a number, a boolean or null",
    }
    study = _setup(tmp_path, "section_code", "  tasks.controller.params.gain: [4.0, 5.0]\n", metrics="[tasks.controller]")
    p = _sweep(tmp_path, study)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert p.stderr.strip().startswith(
        f"{study}:4: metrics[0]: 'tasks.controller' is a section, not a value; did you mean 'tasks.controller.response_time.max'?"
    )
    assert not (tmp_path / "o" / "results.csv").exists()
    p = _margin(tmp_path, "--vary", "tasks.controller.wcet", "--metric", "tasks.controller", "--lo", "10 ms", "--hi", "95 ms")
    assert p.returncode == 2 and "Traceback" not in p.stderr and "'tasks.controller' is a section" in p.stderr


def test_margin_null_metric_and_threshold_with_a_unit(tmp_path):
    _setup(tmp_path, "margin_code", "  seed: [1]\n")
    p = _margin(tmp_path, "--vary", "tasks.controller.wcet", "--metric", "control.collision_time", "--lo", "10 ms", "--hi", "95 ms")
    assert p.returncode == 2 and "Traceback" not in p.stderr and "already fails" not in p.stderr
    assert "control.collision_time is null (no value) in the run with tasks.controller.wcet = 10000000 ns" in p.stderr
    assert "cannot be evaluated" in p.stderr
    # the response time is the execution time: it exceeds 30 ms from 30 ms on
    p = _margin(
        tmp_path, "--vary", "tasks.controller.wcet", "--metric", "tasks.controller.response_time.max", "--until", "> 30 ms",
        "--lo", "10 ms", "--hi", "95 ms", "--tolerance", "0.02", "--json",
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout)
    assert r["criterion"] == "tasks.controller.response_time.max > 30 ms"
    assert int(r["passing"].split()[0]) <= 30_000_000 < int(r["failing"].split()[0])
    assert parse_criterion("m", "> 5 ms").threshold == pytest.approx(0.005)
    assert parse_criterion("m", "<= 2").threshold == 2.0 and parse_criterion("m", "== true").threshold is True
    with pytest.raises(ValueError, match="give a size as a plain number"):
        parse_criterion("m", "> 5 kB")
    with pytest.raises(ValueError, match="is not a number, true, false or a duration"):
        parse_criterion("m", "> fast")


def test_a_second_ctrl_c_stops_the_workers_at_once_and_keeps_the_finished_runs(tmp_path):
    # runs of a few seconds on 2 workers: the first Ctrl-C waits for the running runs, the second
    # one kills them
    study = _setup(tmp_path, "twice_code", "  tasks.controller.params.gain: [1, 2, 3, 4, 5, 6, 7, 8]\n", duration="4000 s")
    out = tmp_path / "o"
    proc = subprocess.Popen(
        [sys.executable, "-m", "simparc.cli", "sweep", str(study), "-o", str(out), "-j", "2"],
        cwd=ROOT,
        env=_env(tmp_path),
        start_new_session=True,
        stderr=subprocess.PIPE,
        text=True,
    )
    runs = out / "runs"
    deadline = time.monotonic() + 90
    started = time.monotonic()
    while time.monotonic() < deadline and len(list(runs.glob("*.json")) if runs.exists() else []) < 2:
        time.sleep(0.02)
    per_run = time.monotonic() - started  # two runs side by side: about one run's time (imports included)
    finished = {f.name for f in runs.glob("*.json")}
    os.killpg(proc.pid, signal.SIGINT)
    time.sleep(0.3)
    t = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)
    err = _stderr_of(proc)
    assert proc.returncode == 130, err
    assert time.monotonic() - t < min(3, per_run / 2), (err, per_run)  # not a run's time
    assert "interrupted:" in err and "Traceback" not in err
    assert re.search(r"stopping: [12] run\(s\) still running are finished and kept; Ctrl-C again stops them now\n", err), err
    files = {f.name for f in runs.glob("*.json")}
    assert finished <= files and len(files) < 8  # every finished run kept
    assert all(json.loads((runs / f).read_text())["error"] is None for f in files)
    assert not (out / "results.csv").exists()
    with pytest.raises(ProcessLookupError):  # no worker left behind
        os.killpg(proc.pid, 0)


def test_margin_takes_each_end_as_the_file_would_and_bisects_whole_numbers(tmp_path):
    from simparc.margin import find_margin

    f = tmp_path / "prio.yaml"
    f.write_text(
        "duration: 20 ms\ncpus: [{name: c, scheduler: fixed_priority}]\ntasks:\n"
        "  - {name: a, cpu: c, period: 10 ms, wcet: 1 ms, priority: 3}\n"
        "  - {name: b, cpu: c, period: 10 ms, wcet: 2 ms, priority: 7}\n"
    )
    crit = parse_criterion("tasks.a.response_time.max", "> 2 ms")
    # a size for a duration, a dangling item, a value out of range, the seed: one line, no run
    for path, lo, hi, why in (
        ("tasks.a.wcet", "10 kB", "20 kB", "--vary tasks.a.wcet: --lo 10 kB: unit 'kB' is not a duration unit"),
        ("tasks.z.wcet", "1 ms", "2 ms", "--vary tasks.z.wcet: --lo 1 ms: no item named 'z' in tasks"),
        ("tasks.a.wcet", "-1 ms", "2 ms", "--vary tasks.a.wcet: --lo -1 ms: must be positive"),
        ("seed", "1", "5", "--vary seed: the seeds of each value are --seeds"),
    ):
        with pytest.raises(ValueError) as e:
            find_margin(f, path, crit, lo, hi, 0.01)
        assert str(e.value).startswith(why), str(e.value)
    # b above a (priority below 3; equal priorities go by declaration order, a first) makes a's
    # response 3 ms: the boundary lies between the whole numbers 2 and 3, tried as integers
    r = find_margin(f, "tasks.b.priority", crit, "9", "0", 0.01)
    assert (r.passing, r.failing) == (3, 2)
    assert all(isinstance(v, int) for v, _ in r.runs)


def _children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (Linux /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _running_sweep(tmp_path: Path, name: str, stderr: Any) -> subprocess.Popen:
    """A sweep of four long runs on two workers, in its own process group, once both workers
    run their first runs."""
    study = _setup(tmp_path, name, "  tasks.controller.params.gain: [1, 2, 3, 4]\n", duration="4000 s")
    proc = subprocess.Popen(
        [sys.executable, "-m", "simparc.cli", "sweep", str(study), "-o", str(tmp_path / "o"), "-j", "2"],
        cwd=ROOT,
        env=_env(tmp_path),
        start_new_session=True,
        stderr=stderr,
        text=True,
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(_children(proc.pid)) < 2:
        time.sleep(0.05)
    time.sleep(0.5)
    assert len(_children(proc.pid)) >= 2
    return proc


def _stderr_of(proc: subprocess.Popen) -> str:
    """The stderr of a sweep once it has ended (killed with its workers if it takes a minute)."""
    try:
        return proc.communicate(timeout=60)[1]
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        raise


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the test finds the workers in /proc")
def test_workers_end_when_the_sweep_is_killed_outright(tmp_path):
    proc = _running_sweep(tmp_path, "orphan_code", subprocess.DEVNULL)
    proc.kill()  # SIGKILL: no handler runs in the sweep
    proc.wait(timeout=10)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break  # every worker has ended
        time.sleep(0.05)
    else:
        os.killpg(proc.pid, signal.SIGKILL)
        raise AssertionError("workers outlived the killed sweep")


@pytest.mark.parametrize(
    "body, message",
    [
        (
            'vary: {tasks.b.wcet: [1 ms, 2 ms], "tasks.b.wcet, tasks.b.deadline": [3 ms, 4 ms]}\nmetrics: [tasks.a.jobs]\n',
            ":2: vary.tasks.b.wcet, tasks.b.deadline: 'tasks.b.wcet' is varied twice: give each parameter one entry",
        ),
        (
            "vary: {tasks.b.wcet: [1 ms, 2 ms], tasks.1.wcet: [3 ms]}\nmetrics: [tasks.a.jobs]\n",
            ":2: vary.tasks.1.wcet: 'tasks.1.wcet' is varied twice (as 'tasks.b.wcet'): give each parameter one entry",
        ),
        (
            "set: {tasks.b.wcet: 5 us}\nvary: {tasks.b.wcet: [1 ms]}\nmetrics: [tasks.a.jobs]\n",
            ":2: set.tasks.b.wcet: 'tasks.b.wcet' is both set and varied: the varied values would win; keep one",
        ),
        ("vary: {tasks.b.wcet: [1 ms]}\nmetrics: [tasks.a.jobs, tasks.a.jobs]\n", ":3: metrics[1]: metric 'tasks.a.jobs' is listed twice"),
    ],
)
def test_a_parameter_varied_twice_or_also_set_and_a_metric_listed_twice_are_errors(tmp_path, body, message):
    (tmp_path / "arch.yaml").write_text(
        "duration: 10 ms\ncpus: [{name: c, scheduler: fixed_priority}]\ntasks:\n"
        "  - {name: a, cpu: c, period: 1 ms, wcet: 10 us}\n  - {name: b, cpu: c, period: 2 ms, wcet: 10 us}\n"
    )
    study = tmp_path / "s.yaml"
    study.write_text("architecture: arch.yaml\n" + body)
    with pytest.raises(ConfigError) as e:
        load_study(study)
    assert str(e.value) == f"{study}{message}"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the test finds the workers in /proc")
def test_sigterm_to_a_sweep_says_terminated_and_exits_143(tmp_path):
    proc = _running_sweep(tmp_path, "term_code", subprocess.PIPE)
    os.killpg(proc.pid, signal.SIGTERM)  # as a batch system stops a job: the whole group
    err = _stderr_of(proc)
    assert proc.returncode == 143, err
    assert err.strip().splitlines()[-1].startswith("terminated: "), err
    assert "Traceback" not in err


def test_metrics_without_a_value_are_counted_and_a_loop_at_rest_does_not_grow(tmp_path, monkeypatch):
    """A metric null in a successful run (a non-finite number written as null) is counted for
    the sweep's note; the reference plant's growth of a loop that stays at 0 is 0, not inf."""
    from plant.reference import Integrator
    from simparc.study import empty_metrics

    monkeypatch.syspath_prepend(str(tmp_path))
    study = load_study(_setup(tmp_path, "empty_code", "  plant.initial.x: [0.0, 1.0]\n", metrics="[control.growth, control.final]"))
    records = [
        {"error": None, "metrics": {"control.growth": None, "control.final": 0.0}},
        {"error": None, "metrics": {"control.growth": 0.5, "control.final": None}},
        {"error": None, "metrics": {"control.growth": None, "control.final": 1.0}},
        {"error": "RuntimeError: broken", "metrics": {"control.growth": None, "control.final": None}},
    ]
    assert empty_metrics(study, records) == {"control.growth": 2, "control.final": 1}
    ts = {"x": np.zeros(100)}
    assert Integrator.control_metrics(Integrator, ts, {}, None, 0.1)["growth"] == 0.0
    ts["x"][60:] = 1.0
    assert Integrator.control_metrics(Integrator, ts, {}, None, 0.1)["growth"] == math.inf


def test_a_large_grid_says_it_is_being_checked(tmp_path, monkeypatch):
    """Checking a grid takes a few ms a point: above 1,000 points the sweep says so first."""
    monkeypatch.syspath_prepend(str(tmp_path))
    vary = "  tasks.controller.params.gain: {from: 1.0, to: 2.0, num: 500}\n  tasks.controller.wcet: [20 ms, 0 ms]\n"
    p = _sweep(tmp_path, _setup(tmp_path, "big_code", vary))
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and lines[0] == "checking 1,000 grid points..." and "must be positive" in lines[1], p.stderr
    assert len(lines) == 2 and not (tmp_path / "o").exists()
