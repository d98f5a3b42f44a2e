"""Edges reviewers found in the run's inputs and outputs: a plant sensor's device latency, numpy
and oversized task signals, the inputs an output folder must not hold, folders that cannot be
written, a window after the run, the memory estimate's timeseries columns, a Gantt chart of many
cores, stale temporary folders of other output names, one-line messages, size units, frame
payloads, plant parameters located at their key, bad lines of a samples file."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import simparc
from simparc.output.folder import MARKER, OutputFolderError, check_target

from .conftest import ROOT, cli

SENSE = """\
duration: 30 ms
cpus:
  - {name: ecu1, scheduler: fixed_priority}
devices:
  - {name: angle, kind: sensor, sensor: th, period: 10 ms, latency: 100 us, irq: adc}
interrupts:
  - {name: adc, cpu: ecu1, handler: 20 us, activates: [sense]}
tasks:
  - {name: sense, cpu: ecu1, trigger: adc, wcet: 300 us, deadline: 10 ms, reads: [angle]}
plant:
  model: plant.reference:Integrator
  sensors:
    th: {kind: state, signal: x}
  record: 1 ms
"""

SIGNALS = """\
duration: 5 ms
cpus: [{name: c0, scheduler: fixed_priority}]
devices: [{name: drv, kind: actuator, inputs: [u]}]
tasks: [{name: p, cpu: c0, period: 1 ms, wcet: 10 us, code: ./sig.py:CODE, writes: [drv]}]
plant: {model: plant.reference:Integrator, record: 1 ms}
"""

SIG_PY = """\
import numpy as np


class Numpy:
    def step(self, t, inputs):
        return {"drv": 0.0, "f32": np.float32(0.5), "i64": np.int64(7), "arr": np.array([1.0, 2.0]), "grid": np.zeros((2, 2))}


class Huge:
    def step(self, t, inputs):
        return {"drv": 0.0, "count": 10**400}
"""


def _write(folder: Path, name: str, text: str) -> Path:
    p = folder / name
    p.write_text(textwrap.dedent(text), encoding="utf-8")
    return p


def test_a_plant_sensors_device_latency_comes_after_the_plants_answer(tmp_path):
    # the plant's state sensor answers at once; the device's 100 us, then the 20 us ISR, release
    # the task: at k * 10 ms + 120 us (the same as the same device without a plant)
    f = _write(tmp_path, "sense.yaml", SENSE)
    r = simparc.simulate(simparc.load(f))
    releases = r.jobs["release"][r.jobs["task"] == r.task_names.index("sense")].tolist()
    assert releases == [k * 10_000_000 + 120_000 for k in range(3)]
    timing_only = SENSE.replace(" sensor: th,", "").split("plant:")[0]
    r0 = simparc.simulate(simparc.load(_write(tmp_path, "timing.yaml", timing_only)))
    assert r0.jobs["release"].tolist() == releases


def test_numpy_numbers_and_vectors_are_recorded_as_task_signals(tmp_path):
    (tmp_path / "sig.py").write_text(SIG_PY)
    f = _write(tmp_path, "s.yaml", SIGNALS.replace("CODE", "Numpy"))
    ts = simparc.simulate(simparc.load(f)).timeseries
    assert ts["p.f32"][-1] == 0.5 and ts["p.i64"][-1] == 7.0
    assert ts["p.arr[0]"][-1] == 1.0 and ts["p.arr[1]"][-1] == 2.0
    assert not any(k.startswith("p.grid") for k in ts)  # a matrix is not a signal


def test_a_task_signal_too_large_for_a_float_is_a_located_run_error(tmp_path):
    (tmp_path / "sig.py").write_text(SIG_PY)
    f = _write(tmp_path, "s.yaml", SIGNALS.replace("CODE", "Huge"))
    p = cli("run", str(f), "-o", str(tmp_path / "o"), "--no-plots")
    assert p.returncode == 2, p.stderr
    assert "Traceback" not in p.stderr
    assert "task 'p'" in p.stderr and "'count'" in p.stderr and "too large for a float" in p.stderr


def test_force_never_replaces_a_folder_holding_a_samples_file(tmp_path):
    a, b = tmp_path / "inA", tmp_path / "inB"
    a.mkdir()
    b.mkdir()
    (b / "times.txt").write_text("100\n200\n300\n")
    (b / "README").write_text("mine")
    f = _write(
        a,
        "emp.yaml",
        """\
        duration: 50 ms
        cpus: [{name: c, scheduler: fixed_priority}]
        tasks:
          - {name: t, cpu: c, period: 10 ms, wcet: 1 ms, execution_time: {distribution: empirical, samples: {file: ../inB/times.txt, unit: us}}}
        """,
    )
    p = cli("run", str(f), "-o", str(b), "--force", "--no-plots")
    assert p.returncode == 2 and "holds an input" in p.stderr and "times.txt" in p.stderr, p.stderr
    assert (b / "times.txt").read_text() == "100\n200\n300\n" and (b / "README").read_text() == "mine"


def test_folders_that_cannot_be_written_are_refused_before_the_run(tmp_path, monkeypatch):
    afile = tmp_path / "afile"
    afile.write_text("x")
    with pytest.raises(OutputFolderError, match="is not a folder"):
        check_target(afile / "sub")
    with pytest.raises(OutputFolderError, match="longer than the file system allows"):
        check_target(tmp_path / ("y" * 300))
    with pytest.raises(OutputFolderError, match="too long to write beside it"):
        check_target(tmp_path / ("y" * 240))
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda p, mode: False if Path(p) == tmp_path else real_access(p, mode))
    with pytest.raises(OutputFolderError, match="cannot be written"):
        check_target(tmp_path / "out")


def test_a_write_that_fails_midway_is_one_line_and_leaves_the_folder_as_it_was(tmp_path):
    out = tmp_path / "o"
    minimal = ROOT / "architecture" / "timing" / "minimal.yaml"
    assert cli("run", str(minimal), "-o", str(out), "--no-plots").returncode == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    # the disk fills while jobs.csv is written (in a child process: the writer is patched there)
    code = textwrap.dedent(
        f"""\
        import errno, sys
        import simparc.output.files as files
        def full(*a, **k):
            raise OSError(errno.ENOSPC, "No space left on device")
        files.write_jobs_csv = full
        from simparc.cli import main
        sys.argv = ["simparc", "run", {str(minimal)!r}, "-o", {str(out)!r}, "--no-plots", "--set", "duration=2s"]
        main()
        """
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 2, p.stderr
    assert "Traceback" not in p.stderr and "No space left on device" in p.stderr and "left as it was" in p.stderr
    assert len([x for x in p.stderr.splitlines() if x.startswith("error")]) == 1
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(x.name for x in tmp_path.iterdir()) == ["o"]  # no temporary folder left


def test_a_window_after_the_run_is_refused(tmp_path):
    p = cli(
        "run",
        str(ROOT / "architecture" / "timing" / "minimal.yaml"),
        "-o",
        str(tmp_path / "o"),
        "--set",
        "duration=100ms",
        "--window",
        "200ms:300ms",
    )
    assert p.returncode == 2 and "starts at or after the end of the run" in p.stderr, p.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("name", ["architecture/timing/integrator_loop.yaml", "architecture/auv_vortex.yaml"])
def test_the_memory_estimate_counts_the_timeseries_columns_closely(name):
    from simparc.budget import _columns

    m = simparc.load(ROOT / name, ["duration=1 s"])
    actual = len(simparc.simulate(m).timeseries)
    assert actual <= _columns(m) <= 3 * actual


def test_a_gantt_of_many_cores_stays_a_readable_size(tmp_path):
    from PIL import Image

    tasks = "\n".join(f"  - {{name: t{i}, cpu: g, period: 5 ms, wcet: 1 ms}}" for i in range(300))
    f = _write(tmp_path, "many.yaml", f"duration: 10 ms\ncpus: [{{name: g, scheduler: global_edf, cores: 200}}]\ntasks:\n{tasks}\n")
    p = cli("run", str(f), "-o", str(tmp_path / "o"))
    assert p.returncode == 0, p.stderr
    with Image.open(tmp_path / "o" / "gantt.png") as im:
        assert im.size[1] < 6000  # 48 rows drawn, not 200


def test_stale_temporary_folders_of_other_output_names_are_removed(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".other.tmp-{dead.pid}-abcd"
    stale.mkdir()
    (stale / MARKER).write_text(json.dumps({"kind": "run"}))
    (stale / "jobs.csv").write_text("partial")
    old = tmp_path / f".other.old-{dead.pid}"
    old.mkdir()
    (old / MARKER).write_text(json.dumps({"kind": "run"}))
    users = tmp_path / f".notes.tmp-{dead.pid}-mine"  # the pattern, but not simparc's: kept
    users.mkdir()
    (users / "notes.txt").write_text("mine")
    assert cli("run", str(ROOT / "architecture" / "timing" / "minimal.yaml"), "-o", str(tmp_path / "o"), "--no-plots").returncode == 0
    assert sorted(x.name for x in tmp_path.iterdir()) == sorted(["o", users.name])


def test_a_name_with_a_newline_is_reported_on_one_line(tmp_path):
    f = _write(
        tmp_path,
        "nl.yaml",
        'duration: 5 ms\ncpus: [{name: c0, scheduler: fixed_priority}]\ntasks:\n  - {name: "nl\\nx", cpu: c0, period: 1 ms, wcet: 10 us}\n',
    )
    p = cli("validate", str(f))
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and "nl\\nx" in p.stderr and "is not a valid name" in p.stderr, p.stderr


def test_run_warnings_are_one_line_each(tmp_path):
    p = cli("run", str(ROOT / "architecture" / "timing" / "minimal.yaml"), "-o", str(tmp_path / "o"), "--record", "none", "--no-plots")
    assert p.returncode == 0, p.stderr
    (line,) = [x for x in p.stdout.splitlines() if "record none" in x]
    assert line.startswith("warning:") and line.endswith("response_time.p99 is null")


def test_memory_limits_take_the_units_the_refusal_speaks(tmp_path):
    minimal = str(ROOT / "architecture" / "timing" / "minimal.yaml")
    for given in ("4GB", "1 GiB", "2 TB"):
        p = cli("run", minimal, "-o", str(tmp_path / "o"), "--no-plots", "--max-memory", given)
        assert p.returncode == 0, p.stderr
    p = cli("run", minimal, "-o", str(tmp_path / "o"), "--no-plots", "--max-memory", "1 kB")
    assert p.returncode == 2 and "more than --max-memory 1 kB" in p.stderr, p.stderr


def test_a_frame_payload_of_nothing_is_refused(tmp_path):
    f = _write(
        tmp_path,
        "fp.yaml",
        """\
        duration: 1 s
        cpus: [{name: a, scheduler: fixed_priority}, {name: b, scheduler: fixed_priority}]
        tasks:
          - {name: s1, cpu: a, period: 5 ms, wcet: 1 ms}
          - {name: r1, cpu: b, trigger: m1, wcet: 100 us}
        buses:
          - {name: vme, kind: shared, bandwidth: 1 Mbit/s, frame_payload: 0 B}
        messages:
          - {name: m1, from: s1, to: r1, bus: vme, size: 1 MB}
        """,
    )
    p = cli("validate", str(f))
    assert p.returncode == 2 and "fp.yaml:7: buses.vme.frame_payload: must be positive" in p.stderr, p.stderr


TANK = """\
class Tank:
    STATE = ("h",)
    INPUTS = ("q",)

    def __init__(self, area):
        self.area = area

    @classmethod
    def from_config(cls, params, initial, quantity):
        return cls(quantity(params["area"], "number") if QUANTITY else params["area"])

    def initial_state(self):
        return [0.0]

    def derivatives(self, t, s, u):
        return [u[0] / self.area]
"""

TANK_YAML = """\
duration: 1 s
cpus: [{name: a, scheduler: fixed_priority}]
tasks: [{name: t, cpu: a, period: 10 ms, wcet: 1 ms}]
plant:
  model: ./tank.py:Tank
  params:
    foo: 1
    area: AREA
"""


def test_a_plant_parameter_the_model_reads_is_located_at_its_key(tmp_path):
    (tmp_path / "tank.py").write_text(TANK.replace("QUANTITY", "True"))
    f = _write(tmp_path, "t.yaml", TANK_YAML.replace("AREA", "two"))
    p = cli("validate", str(f))
    assert p.returncode == 2
    assert "t.yaml:8: plant.params.area: malformed number 'two': expected a number, e.g." in p.stderr, p.stderr


def test_a_number_yaml_read_as_text_is_explained(tmp_path):
    (tmp_path / "tank.py").write_text(TANK.replace("QUANTITY", "False"))
    f = _write(tmp_path, "t.yaml", TANK_YAML.replace("AREA", "1e-3"))
    p = cli("validate", str(f))
    assert p.returncode == 2 and "TypeError" in p.stderr and "YAML read area: '1e-3' as text" in p.stderr, p.stderr


def test_samples_files_name_the_line_of_a_bad_value(tmp_path):
    (tmp_path / "times.csv").write_text("# measured\nvalue\n1e-3\n0.002\nabc\n")
    f = _write(
        tmp_path,
        "e.yaml",
        """\
        duration: 50 ms
        cpus: [{name: c, scheduler: fixed_priority}]
        tasks:
          - {name: t, cpu: c, period: 10 ms, wcet: 1 ms, execution_time: {distribution: empirical, samples: {file: times.csv}}}
        """,
    )
    p = cli("validate", str(f))
    assert p.returncode == 2 and "line 5: 'abc' is not a number" in p.stderr, p.stderr
    g = _write(tmp_path, "z.yaml", f.read_text().replace("times.csv", "/dev/null"))
    p = cli("validate", str(g))
    assert p.returncode == 2 and "/dev/null is not a regular file" in p.stderr, p.stderr


def test_a_dense_gantt_draws_bars_without_outlines_or_release_marks(tmp_path, monkeypatch):
    """Thousands of bars a row: outlines and release marks would merge into black; a short
    window of the same run keeps both."""
    from matplotlib.axes import Axes

    from simparc.output.plots import GANTT_DENSE, gantt

    r = simparc.simulate(
        simparc.loads("duration: 2 s\ncpus: [{name: c, scheduler: edf}]\ntasks: [{name: t, cpu: c, period: 200 us, wcet: 50 us}]\n")
    )
    seen: dict[str, list] = {"bars": [], "marks": [], "title": []}
    monkeypatch.setattr(Axes, "broken_barh", lambda self, xr, yr, **kw: seen["bars"].append(kw))
    plot = Axes.plot
    monkeypatch.setattr(Axes, "plot", lambda self, *a, **kw: (seen["marks"].append(kw.get("marker")), plot(self, *a, **kw))[1])
    title = Axes.set_title
    monkeypatch.setattr(Axes, "set_title", lambda self, text, *a, **kw: (seen["title"].append(text), title(self, text, *a, **kw))[1])
    assert len(r.segments["start"]) > GANTT_DENSE
    gantt(r, tmp_path / "all.png", (0, 2_000_000_000))
    assert seen["bars"][0]["linewidth"] == 0 and "v" not in seen["marks"] and "narrow --window" in seen["title"][0]
    seen = {"bars": [], "marks": [], "title": []}
    gantt(r, tmp_path / "short.png", (0, 20_000_000))
    assert seen["bars"][0]["edgecolor"] == "black" and "v" in seen["marks"] and "v release" in seen["title"][0]
    # one dense row among quiet ones: the density is that of the densest row, not the mean
    three = "\n".join(f"  - {{name: q{i}, cpu: c{i}, period: 50 ms, wcet: 1 ms}}" for i in (1, 2, 3))
    r = simparc.simulate(
        simparc.loads(
            "duration: 100 ms\ncpus: [{name: c0, scheduler: edf}, {name: c1, scheduler: edf}, {name: c2, scheduler: edf}, "
            "{name: c3, scheduler: edf}]\ntasks:\n  - {name: fast, cpu: c0, period: 50 us, wcet: 25 us}\n" + three + "\n"
        )
    )
    seen = {"bars": [], "marks": [], "title": []}
    gantt(r, tmp_path / "one.png", (0, 100_000_000))
    assert 4 * GANTT_DENSE > len(r.segments["start"]) > GANTT_DENSE and seen["bars"][0]["linewidth"] == 0
