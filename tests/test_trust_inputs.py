"""Output folders that are not simparc's are never replaced; values at the edges of the clock
and hostile YAML documents are located errors (exit 2), never tracebacks or hangs."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import pytest

import simparc
from simparc.errors import ConfigError
from simparc.output.folder import MARKER

from .conftest import ROOT, cli

MINIMAL = ROOT / "architecture" / "timing" / "minimal.yaml"
VORTEX = ROOT / "architecture" / "timing" / "vortex_2cpu.yaml"


def _tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _copy_minimal(tmp_path: Path, text: str | None = None) -> Path:
    f = tmp_path / "arch.yaml"
    f.write_text(text if text is not None else MINIMAL.read_text(encoding="utf-8"), encoding="utf-8")
    return f


# --------------------------------------------------------------------------- output folders


def test_a_users_folder_is_refused_and_left_untouched(tmp_path):
    mine = tmp_path / "mydir"
    (mine / "chapter").mkdir(parents=True)
    (mine / "thesis.tex").write_text("\\chapter{One}")
    (mine / "chapter" / "notes.md").write_text("notes")
    before = _tree(mine)
    p = cli("run", str(MINIMAL), "-o", str(mine), "--no-plots")
    assert p.returncode == 2, p.stderr
    assert "was not made by simparc" in p.stderr and "--force" in p.stderr and "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
    assert _tree(mine) == before
    assert sorted(x.name for x in tmp_path.iterdir()) == ["mydir"]  # no temporary folder left


def test_force_replaces_a_users_folder(tmp_path):
    mine = tmp_path / "mydir"
    mine.mkdir()
    (mine / "old.txt").write_text("x")
    p = cli("run", str(MINIMAL), "-o", str(mine), "--no-plots", "--force")
    assert p.returncode == 0, p.stderr
    assert not (mine / "old.txt").exists() and (mine / "jobs.csv").is_file()


def test_the_marker_says_who_made_the_folder(tmp_path):
    out = tmp_path / "o"
    assert cli("run", str(MINIMAL), "-o", str(out), "--no-plots").returncode == 0
    doc = json.loads((out / MARKER).read_text())
    assert doc["kind"] == "run" and doc["simparc"] and "run" in doc["command"]
    # simparc's own folder is replaced without --force, an empty folder is used as is
    assert cli("run", str(MINIMAL), "-o", str(out), "--no-plots").returncode == 0
    empty = tmp_path / "empty"
    empty.mkdir()
    assert cli("run", str(MINIMAL), "-o", str(empty), "--no-plots").returncode == 0


def test_a_file_in_place_of_the_folder_is_refused(tmp_path):
    f = tmp_path / "o"
    f.write_text("mine")
    p = cli("run", str(MINIMAL), "-o", str(f), "--no-plots")
    assert p.returncode == 2 and ("not a folder" in p.stderr or "is a file" in p.stderr)
    assert f.read_text() == "mine"


@pytest.mark.parametrize("where", [".", "..", "inputs"])
def test_even_force_never_replaces_the_current_folder_or_the_inputs(tmp_path, where):
    work = tmp_path / "work"
    work.mkdir()
    arch = _copy_minimal(work)
    target = {"inputs": str(work), ".": ".", "..": ".."}[where]
    cwd = work if where != "inputs" else tmp_path
    before = _tree(tmp_path)
    p = cli("run", str(arch), "-o", target, "--no-plots", "--force", cwd=cwd)
    assert p.returncode == 2, p.stderr
    assert "Traceback" not in p.stderr
    assert _tree(tmp_path) == before


@pytest.mark.parametrize("name", ['""', "../victim", "a/b", ".hidden", "..", "/abs"])
def test_unsafe_run_names_are_errors(tmp_path, name):
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "keep.txt").write_text("keep")
    out = tmp_path / "out"
    out.mkdir()
    (out / "earlier").mkdir()
    before = _tree(tmp_path)
    arch = _copy_minimal(tmp_path)
    p = cli("run", str(arch), "--no-plots", "--set", f"name={name}", cwd=tmp_path)
    assert p.returncode == 2, p.stderr
    assert "name:" in p.stderr and "folder name" in p.stderr and "Traceback" not in p.stderr
    after = _tree(tmp_path)
    after.pop("arch.yaml")
    assert after == before


def test_the_default_name_is_a_safe_folder_name(tmp_path):
    f = tmp_path / "my arch (v2).yaml"
    f.write_text(MINIMAL.read_text(encoding="utf-8"), encoding="utf-8")
    assert simparc.load(f).name == "my_arch__v2_"


# --------------------------------------------------------------------------- the clock's range


@pytest.mark.parametrize(
    "override, message",
    [
        ("duration=1e400", "out of range"),
        ('duration="1e400 s"', "out of range"),
        ("duration=1e999999999", "out of range"),
        ("tasks.t1.period=1e12", "beyond the clock's range"),
        ("tasks.t1.wcet=200 years", "unit 'years'"),
        ("cpus.cpu0.speed=.inf", "finite"),
        ("cpus.cpu0.speed=.nan", "finite"),
        ("cpus.cpu0.speed=1e-9", "greater than or equal to 0.000001"),
        ("seed=-1", "greater than or equal to 0"),
        ("seed=1e30", "expected a whole number"),
        ("tasks.t1.priority=100000000000000000000000", "less than or equal to"),
        ('tasks.t1.period="７ ms"', "only ASCII digits"),
        ("tasks.t1.period=" + "1" * 70 + " ns", "too long"),
    ],
)
def test_values_beyond_the_clock_are_located_errors(override, message):
    with pytest.raises(ConfigError) as exc:
        simparc.load(MINIMAL, [override])
    assert message in str(exc.value)
    assert str(exc.value).startswith("--set: ") and len(exc.value.issues) == 1


def test_a_value_beyond_the_clock_from_the_command_line(tmp_path):
    f = _copy_minimal(tmp_path, MINIMAL.read_text(encoding="utf-8").replace("duration: 4200 ms", "duration: 1e400"))
    p = cli("run", str(f), "-o", str(tmp_path / "o"))
    assert p.returncode == 2 and p.stderr == f"{f}:2: duration: '1e400' is out of range (|exponent| at most 40)\n"
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "override, message",
    [
        ("buses.vme.bandwidth=1e-9", "beyond the clock's range"),
        ("buses.vme.bandwidth=1e-90", "out of range"),
        ("buses.vme.frame_payload=1 bit", "needs 8388608 frames"),
    ],
)
def test_buses_too_slow_for_the_clock_are_errors(override, message):
    # the vme bus carries a 1 MiB message: at 1e-9 bit/s it takes thousands of years
    with pytest.raises(ConfigError) as exc:
        simparc.load(VORTEX, [override, "messages.ranges.size=1 MiB"])
    assert message in str(exc.value)


def test_the_longest_duration_runs_and_one_more_ns_is_refused():
    top = 2**62 - 1
    m = simparc.loads(MINIMAL.read_text(encoding="utf-8"), "m.yaml", [f"tasks.t2.deadline={top} ns", "duration=30 ms"])
    assert m.task("t2").deadline == top
    r = simparc.simulate(m)
    assert r.summary["tasks"]["t2"]["deadline_misses"] == 0
    with pytest.raises(ConfigError, match="beyond the clock's range"):
        simparc.loads(MINIMAL.read_text(encoding="utf-8"), "m.yaml", [f"tasks.t2.deadline={top + 1} ns"])


def test_window_beyond_the_clock_is_an_error(tmp_path):
    p = cli("run", str(MINIMAL), "-o", str(tmp_path / "o"), "--window", "0:1e400")
    assert p.returncode == 2 and "--window" in p.stderr and "Traceback" not in p.stderr
    assert not (tmp_path / "o").exists()


def test_greek_mu_is_the_micro_sign():
    a = simparc.loads(MINIMAL.read_text(encoding="utf-8"), "m.yaml", ["tasks.t1.wcet=5 \u03bcs"])
    b = simparc.loads(MINIMAL.read_text(encoding="utf-8"), "m.yaml", ["tasks.t1.wcet=5 \u00b5s"])
    assert a.task("t1").wcet == b.task("t1").wcet == 5000


# --------------------------------------------------------------------------- hostile YAML

BOMB = """\
a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]
b: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]
c: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]
d: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c]
e: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d]
f: &f [*e,*e,*e,*e,*e,*e,*e,*e,*e]
g: &g [*f,*f,*f,*f,*f,*f,*f,*f,*f]
h: &h [*g,*g,*g,*g,*g,*g,*g,*g,*g]
i: &i [*h,*h,*h,*h,*h,*h,*h,*h,*h]
duration: 1 s
cpus: [{name: c, scheduler: edf}]
"""


def test_billion_laughs_is_refused_at_once(tmp_path):
    f = tmp_path / "bomb.yaml"
    f.write_text(BOMB)
    t0 = time.monotonic()
    p = cli("validate", str(f))
    assert time.monotonic() - t0 < 20
    assert p.returncode == 2 and "expands to" in p.stderr and "Traceback" not in p.stderr


@pytest.mark.parametrize("depth, style", [(65, "flow"), (900, "flow"), (100_000, "flow"), (65, "block"), (900, "block"), (3000, "block")])
def test_deep_nesting_is_refused(depth, style):
    if style == "flow":
        text = "duration: 1 s\na: " + "[" * depth + "]" * depth + "\n"
    else:
        text = "duration: 1 s\na:\n" + "".join(" " * i + "-\n" for i in range(depth))
    with pytest.raises(ConfigError, match=r"nesting|YAML syntax error"):
        simparc.loads(text, "deep.yaml")


def test_shallow_aliases_are_still_fine():
    text = "duration: 1 s\ncpus: [{name: c, scheduler: edf}]\ncommon: &t {cpu: c, period: 10 ms, wcet: 1 ms}\n"
    with pytest.raises(ConfigError, match="unknown key 'common'"):
        simparc.loads(text, "a.yaml")  # the alias was read; the unknown section is the only issue


def test_reads_share_no_loader_state():
    import yaml

    from simparc import yamlio

    assert not any(isinstance(v, yaml.constructor.BaseConstructor) for v in vars(yamlio).values())
    for _ in range(3):
        simparc.load(MINIMAL)


def test_bom_crlf_and_bad_bytes(tmp_path):
    text = MINIMAL.read_text(encoding="utf-8")
    f = tmp_path / "bom.yaml"
    f.write_bytes(b"\xef\xbb\xbf" + text.replace("\n", "\r\n").encode())
    assert simparc.load(f).task("t2").wcet == 3_000_000
    g = tmp_path / "bytes.yaml"
    g.write_bytes(b"duration: 1 s\ncpus: [{name: c,\xff scheduler: edf}]\n")
    p = cli("validate", str(g))
    assert p.returncode == 2 and f"{g}:2: not UTF-8" in p.stderr


def test_huge_integer_literal_is_an_error(tmp_path):
    f = tmp_path / "int.yaml"
    f.write_text("duration: 1 s\nseed: " + "9" * 5000 + "\ncpus: [{name: c, scheduler: edf}]\n")
    p = cli("validate", str(f))
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
    assert os.path.basename(str(f)) in p.stderr


# --------------------------------------------------------------------------- study folders

LOOP = ROOT / "architecture" / "timing" / "integrator_loop.yaml"


def _study_file(tmp_path: Path) -> Path:
    f = tmp_path / "study.yaml"
    f.write_text(
        f"architecture: {LOOP}\nvary:\n  tasks.controller.wcet: [10 ms]\nset: {{duration: 2 s}}\nmetrics: [control.growth]\n",
        encoding="utf-8",
    )
    return f


def test_sweep_refuses_a_users_folder(tmp_path):
    mine = tmp_path / "results"
    mine.mkdir()
    (mine / "results.csv").write_text("my own numbers\n")
    before = _tree(mine)
    p = cli("sweep", str(_study_file(tmp_path)), "-o", str(mine), "-j", "1")
    assert p.returncode == 2 and "was not made by simparc" in p.stderr and "Traceback" not in p.stderr
    assert _tree(mine) == before


def test_sweep_marks_its_folder_and_resumes_into_it(tmp_path):
    out = tmp_path / "study_out"
    study = _study_file(tmp_path)
    assert cli("sweep", str(study), "-o", str(out), "-j", "1").returncode == 0
    assert json.loads((out / MARKER).read_text())["kind"] == "study"
    p = cli("sweep", str(study), "-o", str(out), "-j", "1")
    assert p.returncode == 0, p.stderr
    forced = tmp_path / "forced"
    forced.mkdir()
    (forced / "keep.txt").write_text("k")
    assert cli("sweep", str(study), "-o", str(forced), "-j", "1", "--force").returncode == 0
    assert (forced / "keep.txt").read_text() == "k"  # a study writes into the folder, it deletes nothing


# --------------------------------------------------------------------------- interrupted writes


def _wait_for(cond, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.005)
    return False


@pytest.mark.parametrize("sig, status", [("TERM", 143), ("INT", 130)])
def test_a_signal_while_writing_leaves_no_folder(tmp_path, sig, status):
    import signal
    import subprocess
    import sys

    out = tmp_path / "o"
    p = subprocess.Popen(
        [sys.executable, "-m", "simparc.cli", "run", str(MINIMAL), "-o", str(out), "--set", "duration=300 s", "--no-plots"],
        cwd=tmp_path,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert _wait_for(lambda: any(x.name.startswith(".o.tmp-") for x in tmp_path.iterdir()), 60), "the run never started writing"
    p.send_signal(getattr(signal, f"SIG{sig}"))
    _, err = p.communicate(timeout=60)
    assert p.returncode == status, err
    assert "nothing written" in err and "Traceback" not in err
    assert sorted(x.name for x in tmp_path.iterdir()) == []


def test_temporary_folders_of_dead_runs_are_removed_by_the_next_run(tmp_path):
    import subprocess
    import sys

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".o.tmp-{dead.pid}-abcd"
    stale.mkdir()
    (stale / MARKER).write_text('{"kind": "run"}')  # simparc writes its marker first
    (stale / "jobs.csv").write_text("partial")
    other = tmp_path / f".o.tmp-{os.getpid()}-live"  # a live process's: kept
    other.mkdir()
    users = tmp_path / ".o.tmp-notapid"  # not simparc's pattern: kept
    users.mkdir()
    assert cli("run", str(MINIMAL), "-o", str(tmp_path / "o"), "--no-plots").returncode == 0
    assert sorted(x.name for x in tmp_path.iterdir()) == sorted(["o", other.name, users.name])


# --------------------------------------------------------------------------- folders of another kind


def test_a_run_never_replaces_a_study_folder_nor_a_study_a_run_folder(tmp_path):
    study = _study_file(tmp_path)
    sw = tmp_path / "sw"
    assert cli("sweep", str(study), "-o", str(sw), "-j", "1").returncode == 0
    before = _tree(sw)
    p = cli("run", str(MINIMAL), "-o", str(sw), "--no-plots")
    assert p.returncode == 2 and "holds simparc's study outputs, not a run's" in p.stderr
    assert _tree(sw) == before
    run_dir = tmp_path / "r"
    assert cli("run", str(MINIMAL), "-o", str(run_dir), "--no-plots").returncode == 0
    before = _tree(run_dir)
    p = cli("sweep", str(study), "-o", str(run_dir), "-j", "1")
    assert p.returncode == 2 and "holds simparc's run outputs, not a study's" in p.stderr
    assert _tree(run_dir) == before


def test_files_added_to_a_run_folder_are_never_deleted(tmp_path):
    out = tmp_path / "o"
    assert cli("run", str(MINIMAL), "-o", str(out), "--no-plots").returncode == 0
    (out / "my_notes.txt").write_text("notes")
    (out / "sub").mkdir()
    (out / "sub" / "x.csv").write_text("1")
    p = cli("run", str(MINIMAL), "-o", str(out), "--no-plots")
    assert p.returncode == 2 and "holds files simparc did not write (my_notes.txt, sub/x.csv)" in p.stderr
    assert (out / "my_notes.txt").read_text() == "notes"
    assert json.loads((out / MARKER).read_text())["files"] == ["jobs.csv", "messages.csv", "summary.json", "trace.json"]


def test_force_never_deletes_the_code_a_run_loads(tmp_path):
    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / "myctl.py").write_text("from helper import gain\n\nclass P:\n    def step(self, t, inputs):\n        return {'motor': gain()}\n")
    (lib / "helper.py").write_text("def gain():\n    return 1.0\n")
    arch = tmp_path / "a.yaml"
    arch.write_text(
        "duration: 50 ms\ncpus: [{name: c, scheduler: fixed_priority}]\n"
        "devices: [{name: motor, kind: actuator, inputs: [u]}]\n"
        "tasks: [{name: ctl, cpu: c, period: 10 ms, wcet: 1 ms, writes: [motor], code: 'myctl:P'}]\n"
        "plant: {model: 'plant.reference:Integrator'}\n"
    )
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": str(lib)}
    p = subprocess.run(
        [sys.executable, "-m", "simparc.cli", "run", str(arch), "-o", str(lib), "--force", "--no-plots"],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
    )
    assert p.returncode == 2 and "holds an input" in p.stderr and ("helper.py" in p.stderr or "myctl.py" in p.stderr), p.stderr
    assert sorted(x.name for x in lib.iterdir()) == ["helper.py", "myctl.py"]


def test_stale_cleanup_keeps_a_folder_without_the_marker(tmp_path):
    mine = tmp_path / ".o.tmp-999999-notes"
    mine.mkdir()
    (mine / "n.txt").write_text("x")
    assert cli("run", str(MINIMAL), "-o", str(tmp_path / "o"), "--no-plots").returncode == 0
    assert (mine / "n.txt").read_text() == "x"


def test_a_symlinked_output_folder_is_refused_with_its_reason(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "link").symlink_to(real)
    p = cli("run", str(MINIMAL), "-o", str(tmp_path / "link"), "--no-plots")
    assert p.returncode == 2 and "is a symbolic link" in p.stderr
    assert list(real.iterdir()) == []


# --------------------------------------------------------------------------- task code and the terminal

NOISY = """
class Interrupts:
    def step(self, t, inputs):
        if t > 0.02:
            raise KeyboardInterrupt
        return {"motor": 1.0}


class Prints:
    def step(self, t, inputs):
        print("debug: t =", t)
        return {"motor": 1.0}
"""


def _noisy_loop(tmp_path: Path, cls: str) -> Path:
    (tmp_path / "noisy.py").write_text(NOISY)
    f = tmp_path / "loop.yaml"
    f.write_text(
        "duration: 50 ms\ncpus: [{name: c, scheduler: fixed_priority}]\n"
        "devices: [{name: motor, kind: actuator, inputs: [u]}]\n"
        f"tasks: [{{name: ctl, cpu: c, period: 10 ms, wcet: 1 ms, writes: [motor], code: 'noisy:{cls}'}}]\n"
        "plant: {model: 'plant.reference:Integrator'}\n"
    )
    return f


def _cli_with_path(tmp_path: Path, *args: str):
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    return subprocess.run([sys.executable, "-m", "simparc.cli", *args], capture_output=True, text=True, env=env, cwd=tmp_path)


def test_keyboard_interrupt_raised_by_task_code_is_a_fault_not_ctrl_c(tmp_path):
    f = _noisy_loop(tmp_path, "Interrupts")
    p = _cli_with_path(tmp_path, "run", str(f), "-o", str(tmp_path / "o"), "--no-plots")
    assert p.returncode == 2, p.stderr
    assert "task 'ctl' job 3" in p.stderr and "KeyboardInterrupt" in p.stderr and "interrupted" not in p.stderr
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["complete"] is False


def test_what_task_code_prints_does_not_corrupt_json(tmp_path):
    f = _noisy_loop(tmp_path, "Prints")
    p = _cli_with_path(tmp_path, "run", str(f), "-o", str(tmp_path / "o"), "--no-plots", "--json", "--ideal")
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["tasks"]["ctl"]["jobs"] == 5
    assert "debug: t = 0.0" in p.stderr


@pytest.mark.parametrize(
    "text, line, message",
    [
        ('x: "a\x00b"\n', 3, "YAML cannot hold the character U+0000"),
        ('tasks: !!python/object/apply:os.system ["true"]\n', 3, "YAML tag '!!python/object/apply:os.system' is not supported"),
        ("params: !!omap [{a: 1}]\n", 3, "YAML tag '!!omap' is not supported"),
        ("seed: " + "9" * 5000 + "\n", 3, "number literal too long (5000 characters; at most 64)"),
        ("x: 5." + "0" * 1000 + "\n", 3, "number literal too long"),
    ],
)
def test_yaml_oddities_are_located_errors(text, line, message):
    head = "duration: 1 s\ncpus: [{name: c, scheduler: edf}]\n"
    with pytest.raises(ConfigError) as exc:
        simparc.loads(head + text, "odd.yaml")
    assert str(exc.value).startswith(f"odd.yaml:{line}: ") and message in str(exc.value)


def test_a_huge_document_is_refused_before_its_tree_is_built(tmp_path):
    import subprocess
    import sys

    f = tmp_path / "big.yaml"
    f.write_text("duration: 1 s\ncpus: [{name: c, scheduler: edf}]\nx: [" + ",".join(["1"] * 2_100_000) + "]\n")
    code = (
        "import resource, sys\nfrom simparc.cli import main\n"
        "try:\n    main(['validate', sys.argv[1]])\nexcept SystemExit as e:\n    code = e.code\n"
        "print(code, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss // 1024)"
    )
    p = subprocess.run([sys.executable, "-c", code, str(f)], capture_output=True, text=True, timeout=120)
    status, rss_mb = p.stdout.split()
    assert status == "2" and "holds more than 2,000,000 values" in p.stderr
    assert int(rss_mb) < 400  # the event stream is counted, no node tree of millions of values


@pytest.mark.parametrize("window, message", [("-1:1", "must not be negative"), ("0:", "with an end"), ("5:1", "after the start")])
def test_bad_windows_are_errors(tmp_path, window, message):
    p = cli("run", str(MINIMAL), "-o", str(tmp_path / "o"), f"--window={window}")
    assert p.returncode == 2 and message in p.stderr and not (tmp_path / "o").exists()


def test_a_recording_period_that_would_never_end_is_an_error():
    with pytest.raises(ConfigError, match=r"plant.record: would record 4,200,000,000 timeseries rows"):
        simparc.load(ROOT / "architecture" / "auv_vortex.yaml", ["plant.record=1ns", "duration=4.2 s"])


def test_a_zero_size_message_on_a_tdma_bus_is_an_error_not_a_crash():
    text = (
        "duration: 1 s\ncpus: [{name: a, scheduler: fixed_priority}, {name: b, scheduler: fixed_priority}]\n"
        "buses: [{name: t, kind: tdma, bandwidth: 1 Mbit/s, slots: [{owner: a, length: 1 ms}, {owner: b, length: 1 ms}]}]\n"
        "tasks: [{name: s, cpu: a, period: 10 ms, wcet: 1 ms}, {name: r, cpu: b, trigger: m, wcet: 1 ms}]\n"
        "messages: [{name: m, from: s, to: r, bus: t, size: 0}]\n"
    )
    with pytest.raises(ConfigError, match="needs a positive size"):
        simparc.loads(text, "tdma.yaml")


def test_a_file_named_like_an_option_gets_a_safe_default_name(tmp_path):
    f = tmp_path / "-rf.yaml"
    f.write_text(MINIMAL.read_text(encoding="utf-8"), encoding="utf-8")
    assert simparc.load(f).name == "rf"


def test_a_signal_while_the_file_is_validated_is_one_line_and_130(tmp_path):
    import signal
    import subprocess
    import sys

    big = tmp_path / "big.yaml"
    tasks = "".join(f"  - {{name: t{i}, cpu: c{i % 100}, period: 10 ms, wcet: 1 us}}\n" for i in range(100_000))
    cpus = "".join(f"  - {{name: c{i}, scheduler: fixed_priority}}\n" for i in range(100))
    big.write_text(f"duration: 1 s\ncpus:\n{cpus}tasks:\n{tasks}")
    p = subprocess.Popen(
        [sys.executable, "-m", "simparc.cli", "validate", str(big)], cwd=tmp_path, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    time.sleep(1.2)  # imported and reading: the 100,000 tasks take seconds to validate
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    if p.returncode == 0:
        pytest.skip("the file was validated before the signal arrived")
    assert p.returncode == 130, err
    assert err.strip().splitlines() == ["interrupted: nothing written"], err


def test_a_bad_option_is_one_line_and_exit_2():
    from click.testing import CliRunner

    from simparc.cli import main

    for args, text in (
        (["run", str(MINIMAL), "--record", "some"], "Invalid value for '--record'"),
        (["run", str(MINIMAL), "--bogus"], "No such option '--bogus'"),
        (["run"], "Missing argument 'FILE'"),
    ):
        res = CliRunner().invoke(main, args)
        assert res.exit_code == 2, res.output
        lines = [ln for ln in res.output.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("error: ") and text in lines[0], res.output
