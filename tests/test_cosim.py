"""Co-simulation over zenoh: real sessions on loopback, nodes in separate processes."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from simparc.cosim.link import Node
from simparc.cosim.plant import PlantNode, plant_digest
from simparc.cosim.protocol import PROTOCOL_VERSION, decode, encode, telemetry_key

from .conftest import ROOT, cli

zenoh = pytest.importorskip("zenoh")

INTEGRATOR = "architecture/timing/integrator_loop.yaml"
VORTEX = "architecture/auv_vortex.yaml"
FAKE = str(Path(__file__).with_name("cosim_fake_node.py"))


def port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def ep(p: int) -> str:
    return f"tcp/127.0.0.1:{p}"


def node(*args: str) -> subprocess.Popen:
    """A node process (``simparc cosim ...`` or a script), its output discarded."""
    return subprocess.Popen(list(args), cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def simparc_node(*args: str) -> subprocess.Popen:
    return node(sys.executable, "-m", "simparc.cli", "cosim", *args)


def stop(*procs: subprocess.Popen) -> None:
    for p in procs:
        if p.poll() is None:
            p.kill()
        p.wait(10)


def cosim_run(tmp: Path, file: str, run_id: str, connect: list[int], *extra: str) -> subprocess.CompletedProcess:
    args = ["run", file, "--cosim", "zenoh", "--run-id", run_id, "--listen", ep(port()), "-o", str(tmp), "--no-plots"]
    for p in connect:
        args += ["--connect", ep(p)]
    return cli(*args, *extra)


def same_outputs(a: Path, b: Path) -> None:
    for f in ("jobs.csv", "timeseries.csv", "messages.csv"):
        assert (a / f).read_bytes() == (b / f).read_bytes(), f


# ---------------------------------------------------------------------------- equivalence


def test_remote_plant_gives_the_monolithic_run_byte_for_byte(tmp_path):
    mono = tmp_path / "mono"
    assert cli("run", VORTEX, "--set", "duration=20s", "-o", str(mono), "--no-plots").returncode == 0
    p = port()
    plant = simparc_node("plant", VORTEX, "--once", "--listen", ep(p), "--run-id", "eq1", "--set", "duration=20s")
    try:
        r = cosim_run(tmp_path / "co", VORTEX, "eq1", [p], "--set", "duration=20s")
        assert r.returncode == 0, r.stderr
    finally:
        stop(plant)
    same_outputs(mono, tmp_path / "co")
    s = json.loads((tmp_path / "co" / "summary.json").read_text())
    assert s["complete"] and s["cosim"]["exchanges"]["plant node"] > 1000


@pytest.mark.parametrize("how", ["task", "example", "both"])
def test_remote_task_and_both_give_the_monolithic_run(tmp_path, how):
    mono = tmp_path / "mono"
    assert cli("run", INTEGRATOR, "-o", str(mono), "--no-plots").returncode == 0
    run_id = f"eq-{how}"
    tp, pp = port(), port()
    if how == "example":
        procs = [node(sys.executable, "examples/zenoh_task_node.py", "--once", "--listen", ep(tp), "--run-id", run_id)]
    else:
        procs = [simparc_node("task", INTEGRATOR, "controller", "--once", "--listen", ep(tp), "--run-id", run_id)]
    extra = ["--set", "tasks.controller.code=zenoh://controller"]
    connect = [tp]
    if how == "both":
        procs.append(simparc_node("plant", INTEGRATOR, "--once", "--listen", ep(pp), "--run-id", run_id))
        connect.append(pp)
    else:
        extra.append("--local-plant")
    try:
        r = cosim_run(tmp_path / "co", INTEGRATOR, run_id, connect, *extra)
        assert r.returncode == 0, r.stderr
    finally:
        stop(*procs)
    same_outputs(mono, tmp_path / "co")


SELF_TIMED = """\
duration: 200 ms
cpus: [{name: c, scheduler: fixed_priority}]
tasks:
  - {name: timed, cpu: c, period: 5 ms, wcet: 3 ms, priority: 1, code: "tasks.examples:SelfTimed",
     params: {base: 0.0012, per_item: 0.0005}, execution_time: {distribution: code}}
  - {name: background, cpu: c, period: 7 ms, wcet: 2 ms, priority: 2}
"""


def test_a_remote_task_returns_its_execution_time_and_the_cpu_accounts_for_it(tmp_path):
    f = tmp_path / "timed.yaml"
    f.write_text(SELF_TIMED)
    assert cli("run", str(f), "-o", str(tmp_path / "mono"), "--no-plots").returncode == 0
    p = port()
    task = simparc_node("task", str(f), "timed", "--key", "selftimed", "--once", "--listen", ep(p), "--run-id", "timed")
    try:
        r = cosim_run(tmp_path / "co", str(f), "timed", [p], "--set", "tasks.timed.code=zenoh://selftimed")
        assert r.returncode == 0, r.stderr
    finally:
        stop(task)
    assert (tmp_path / "mono" / "jobs.csv").read_bytes() == (tmp_path / "co" / "jobs.csv").read_bytes()
    s = json.loads((tmp_path / "co" / "summary.json").read_text())
    assert s["tasks"]["timed"]["response_time"]["min"] == pytest.approx(0.0012)  # base, no inputs


# ---------------------------------------------------------------------------- reliability


def test_a_missing_peer_is_a_one_line_error_exit_3_and_no_output(tmp_path):
    t0 = time.monotonic()
    r = cosim_run(tmp_path / "out", INTEGRATOR, "nobody", [port()], "--timeout", "1")
    assert r.returncode == 3
    assert r.stderr.strip().splitlines() == [r.stderr.strip()]
    assert "plant node is not there" in r.stderr and "simparc/nobody/plant" in r.stderr
    assert "Traceback" not in r.stderr
    assert time.monotonic() - t0 < 15
    assert not (tmp_path / "out").exists()


BLOWS_UP = """
class Blows:
    STATE = ("x",)
    INPUTS = ()

    @classmethod
    def from_config(cls, params, initial, quantity):
        return cls()

    def initial_state(self):
        return [1.0]

    def derivatives(self, t, s, u):
        if t > 1.234:
            raise ValueError("the model gave up")
        return [-s[0]]
"""


def test_a_remote_plant_that_fails_mid_run_writes_what_a_local_run_writes(tmp_path):
    """No sensor: the simulator needs no answer from its plant node, which is sent each row as
    it is recorded; the plant's failure comes back with the rows before it. The same timeseries and
    incomplete summary as the local run (the plant's error, at its instant, exit 2), and the
    node, told bye, serves the next run at once."""
    (tmp_path / "blows.py").write_text(BLOWS_UP)
    f = tmp_path / "loop.yaml"
    f.write_text("duration: 60 s\ncpus: [{name: c, scheduler: fixed_priority}]\nplant: {model: ./blows.py:Blows, record: 10 ms}\n")
    local = cli("run", str(f), "-o", str(tmp_path / "local"), "--no-plots")
    assert local.returncode == 2 and "the model gave up" in local.stderr, local.stderr
    p = port()
    plant = simparc_node("plant", str(f), "--listen", ep(p), "--run-id", "blows")
    try:
        remote = cosim_run(tmp_path / "remote", str(f), "blows", [p])
        again = cosim_run(tmp_path / "again", str(f), "blows", [p], "--timeout", "5")
    finally:
        stop(plant)
    assert remote.returncode == 2 and remote.stderr.strip().splitlines() == [remote.stderr.strip()], remote.stderr
    assert remote.stderr.startswith("error: plant node: plant at t = 1.24 s: ") and "the model gave up" in remote.stderr
    assert (tmp_path / "remote" / "timeseries.csv").read_bytes() == (tmp_path / "local" / "timeseries.csv").read_bytes()
    s, ref = (json.loads((tmp_path / d / "summary.json").read_text()) for d in ("remote", "local"))
    assert s["complete"] is False and s["incomplete"]["at"] == ref["incomplete"]["at"] == 1.24
    assert 1.24 <= s["duration"] <= 1.24 + 0.01  # each row sent as recorded: a record interval past it at most
    assert s["incomplete"]["kind"] == ref["incomplete"]["kind"] == "plant"
    assert again.returncode == 2 and "another simulator" not in again.stderr, again.stderr


@pytest.mark.parametrize("how", ["killed", "stopped"])
def test_a_peer_lost_mid_run_stops_it_with_an_incomplete_summary(tmp_path, how):
    p = port()
    plant = simparc_node("plant", VORTEX, "--listen", ep(p), "--run-id", f"lost-{how}")
    out = tmp_path / "out"
    try:
        proc = subprocess.Popen(
            [sys.executable, "-m", "simparc.cli", "run", VORTEX, "--cosim", "zenoh", "--run-id", f"lost-{how}", "--connect", ep(p)]
            + ["--listen", ep(port()), "--timeout", "2", "-o", str(out), "--no-plots", "--json"],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        time.sleep(4)  # the node is found and the run is under way (600 s of mission: ~20 s of wall time)
        assert proc.poll() is None
        plant.send_signal(signal.SIGKILL if how == "killed" else signal.SIGSTOP)
        t0 = time.monotonic()
        _out, stderr = proc.communicate(timeout=30)
        waited = time.monotonic() - t0
    finally:
        if how == "stopped":
            plant.send_signal(signal.SIGCONT)
        stop(plant)
    assert proc.returncode == 3, stderr
    assert "Traceback" not in stderr
    assert "plant node stopped answering" in stderr and "incomplete" in stderr, stderr
    assert waited < 2 + 10
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is False and "stopped answering" in s["incomplete"]["reason"]
    assert 0 < s["incomplete"]["at"] < 600
    assert s["duration"] == pytest.approx(s["incomplete"]["at"])
    assert (out / "jobs.csv").exists() and (out / "timeseries.csv").exists()


@pytest.mark.parametrize("how", ["killed", "stopped"])
def test_a_task_node_lost_mid_run_stops_it_within_the_timeout_exit_3(tmp_path, how):
    p = port()
    run_id = f"tlost-{how}"
    task = simparc_node("task", INTEGRATOR, "controller", "--listen", ep(p), "--run-id", run_id)
    out = tmp_path / "out"
    try:
        proc = subprocess.Popen(
            [sys.executable, "-m", "simparc.cli", "run", INTEGRATOR, "--cosim", "zenoh", "--local-plant", "--run-id", run_id]
            + ["--connect", ep(p), "--listen", ep(port()), "--timeout", "4", "-o", str(out), "--no-plots", "--max-memory", "none"]
            + ["--set", "tasks.controller.code=zenoh://controller", "--set", "duration=1000000s"],
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        time.sleep(3)  # under way: 10 jobs per simulated second, days of them
        assert proc.poll() is None
        task.send_signal(signal.SIGKILL if how == "killed" else signal.SIGSTOP)
        t0 = time.monotonic()
        _out, stderr = proc.communicate(timeout=30)
        waited = time.monotonic() - t0
    finally:
        if how == "stopped":
            task.send_signal(signal.SIGCONT)
        stop(task)
    assert proc.returncode == 3, stderr
    assert "Traceback" not in stderr and len(stderr.strip().splitlines()) == 1, stderr
    assert "task node 'controller' stopped answering" in stderr and "incomplete" in stderr
    assert waited < 4 + 3  # one timeout and the outputs, not a second timeout for the goodbye
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is False and s["incomplete"]["kind"] == "peer" and "stopped answering" in s["incomplete"]["reason"]
    assert 0 < s["incomplete"]["at"] < 1000000 and s["tasks"]["controller"]["jobs"] > 10
    assert (out / "jobs.csv").exists() and (out / "timeseries.csv").exists()


def test_a_fault_of_remote_task_code_is_a_task_code_error_exit_2(tmp_path):
    p = port()
    # the node's own copy of the file makes the code fail at its first job: -"abc" * y
    task = simparc_node(
        "task", INTEGRATOR, "controller", "--once", "--listen", ep(p), "--run-id", "tfault", "--set", "tasks.controller.params.gain=abc"
    )
    try:
        r = cosim_run(tmp_path / "out", INTEGRATOR, "tfault", [p], "--local-plant", "--set", "tasks.controller.code=zenoh://controller")
    finally:
        stop(task)
    assert r.returncode == 2, r.stderr
    line = r.stderr.strip()
    assert "\n" not in line and "Traceback" not in line
    assert line.startswith("error: task 'controller' job 0 at t = 0 s: step() raised TypeError") and "task node 'controller'" in line
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["complete"] is False and s["incomplete"]["kind"] == "task"


@pytest.mark.parametrize(
    ("mode", "message", "at_zero"),
    [
        ("fail0", "plant node: the plant failed to start", True),
        ("badrow", "has 'x' = 'abc', not a number", False),
        ("nostate", "has no state 'x'", False),
        ("badsteps", "'steps' is 'many', not an integer", False),
        ("badlatency", "latency for sample 'sensor' is 'soon'", False),
    ],
)
def test_malformed_plant_replies_and_a_failure_at_t0_end_the_run_cleanly(tmp_path, mode, message, at_zero):
    p = port()
    fake = node(sys.executable, FAKE, mode, ep(p), f"fake-{mode}")
    try:
        r = cosim_run(tmp_path / "out", INTEGRATOR, f"fake-{mode}", [p], "--timeout", "2")
    finally:
        stop(fake)
    assert r.returncode == 3, r.stderr
    line = r.stderr.strip()
    assert "Traceback" not in line and "\n" not in line and message in line and "incomplete" in line, line
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["complete"] is False and s["incomplete"]["kind"] == "peer" and message in s["incomplete"]["reason"]
    assert (s["incomplete"]["at"] == 0) == at_zero
    assert (tmp_path / "out" / "jobs.csv").exists()


@pytest.mark.parametrize(
    ("mode", "message"),
    [
        ("version", "speaks protocol version 99"),
        ("malformed", "sent a malformed payload"),
        ("backwards", "time went backwards"),
        ("silent", "is not there"),
    ],
)
def test_a_peer_answering_garbage_is_a_clear_error(tmp_path, mode, message):
    p = port()
    fake = node(sys.executable, FAKE, mode, ep(p), f"fake-{mode}")
    try:
        r = cosim_run(tmp_path / "out", INTEGRATOR, f"fake-{mode}", [p], "--timeout", "2")
    finally:
        stop(fake)
    assert r.returncode == 3, r.stderr
    assert message in r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize(("mode", "message"), [("backwards-deaf", "time went backwards"), ("err3-deaf", "plant node: boom")])
def test_the_bye_after_a_bad_answer_waits_for_no_timeout(tmp_path, mode, message):
    """A node whose answer was garbled is not told bye; one that answered an error is, but
    with a short wait: a node that never answers it costs no second --timeout."""
    p = port()
    fake = node(sys.executable, FAKE, mode, ep(p), f"fake-{mode}")
    try:
        t0 = time.monotonic()
        r = cosim_run(tmp_path / "out", INTEGRATOR, f"fake-{mode}", [p], "--timeout", "8")
        took = time.monotonic() - t0
    finally:
        stop(fake)
    assert r.returncode == 3 and message in r.stderr, r.stderr
    assert took < 7, took  # a bye waited out to the timeout would take 8 s more


def test_bad_cosim_options_are_user_errors():
    r = cli("run", INTEGRATOR, "--cosim", "zenoh", "--run-id", "a/b")
    assert r.returncode == 2 and "run id 'a/b'" in r.stderr
    r = cli("run", INTEGRATOR, "--set", "tasks.controller.code=zenoh://controller")
    assert r.returncode == 2 and "--cosim zenoh" in r.stderr
    r = cli("run", INTEGRATOR, "--cosim", "zenoh", "--local-plant")
    assert r.returncode == 2 and "nothing to co-simulate" in r.stderr
    r = cli("cosim", "task", INTEGRATOR, "nosuch")
    assert r.returncode == 2 and "no task 'nosuch'" in r.stderr
    # an endpoint that cannot be right is an input error at once, not a peer missing 10 s later
    for args, said in (
        (
            ("run", INTEGRATOR, "--cosim", "zenoh", "--connect", "tcp/127.0.0.1:99999"),
            "--connect 'tcp/127.0.0.1:99999': the port must be in 1-65535",
        ),
        (("run", INTEGRATOR, "--cosim", "zenoh", "--connect", "localhost"), "a zenoh endpoint is PROTOCOL/ADDRESS"),
        (("cosim", "plant", INTEGRATOR, "--listen", "tcp/127.0.0.1:70000"), "--listen 'tcp/127.0.0.1:70000': the port must be in 0-65535"),
        (("cosim", "watch", "--connect", "tcp/127.0.0.1:99999"), "--connect 'tcp/127.0.0.1:99999': the port must be in 1-65535"),
        (("cosim", "watch", "--connect", "127.0.0.1:7447"), "a zenoh endpoint is PROTOCOL/ADDRESS"),
        (
            ("run", INTEGRATOR, "--cosim", "zenoh", "--connect", "tcp/127.0.0.1"),
            "--connect 'tcp/127.0.0.1': a tcp endpoint is tcp/HOST:PORT",
        ),
        (("run", INTEGRATOR, "--cosim", "zenoh", "--connect", "tcp/127.0.0.1:99999#iface=lo"), "the port must be in 1-65535"),
    ):
        r = cli(*args)
        assert r.returncode == 2 and r.stderr.startswith(f"error: {said}" if said.startswith("--") else "error: ") and said in r.stderr
        assert r.stderr.count("\n") == 1, r.stderr


# ---------------------------------------------------------------------------- the node's protocol


def _plant_node():
    import simparc

    m = simparc.load(ROOT / INTEGRATOR)
    return m, PlantNode(m)


def test_node_checks_version_order_and_answers_a_retry_without_stepping_twice():
    m, plant = _plant_node()
    n = Node(plant.start, plant.step)
    hello = {"v": PROTOCOL_VERSION, "op": "hello", "seq": 0, "seed": 1, "end": m.duration, "digest": plant_digest(m)}
    assert "error" not in decode(n.handle(encode(hello)), "node")
    step = {"v": PROTOCOL_VERSION, "op": "step", "seq": 1, "ops": [["apply", 0, "drive", -15.0], ["sample", 100_000_000, "sensor"]]}
    first = n.handle(encode(step))
    x1 = decode(first, "node")["results"][0][0]
    assert x1 == pytest.approx(1.0 - 15.0 * 0.1)
    again = n.handle(encode(step))  # the same seq: the same bytes, the plant not stepped again
    assert again == first and plant.plant.t == 100_000_000
    late = decode(n.handle(encode({**step, "seq": 5})), "node")
    assert "out of order" in late["error"]
    back = decode(n.handle(encode({**step, "seq": 2, "ops": [["sample", 50, "sensor"]]})), "node")
    assert "time went backwards" in back["error"]
    old = decode(n.handle(encode({**hello, "v": 0})), "node")
    assert "protocol version 0" in old["error"]
    other = decode(n.handle(encode({**hello, "digest": "something else"})), "node")
    assert "differ" in other["error"]


# ---------------------------------------------------------------------------- telemetry


def test_telemetry_is_published_while_the_run_goes_on(tmp_path):
    p, w = port(), port()
    plant = simparc_node("plant", VORTEX, "--once", "--listen", ep(p), "--run-id", "tel", "--set", "duration=10s")
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps([ep(w)]))  # the watcher is there first: the simulator connects
    got: dict[str, list] = {"status": [], "samples": [], "jobs": [], "metrics": []}
    lock = threading.Lock()

    def on_sample(s):
        with lock:
            got[str(s.key_expr).rsplit("/", 1)[-1]].append(json.loads(s.payload.to_bytes()))

    session = zenoh.open(conf)
    try:
        session.declare_subscriber(telemetry_key("tel", "*"), on_sample)
        r = cli(
            "run",
            VORTEX,
            "--set",
            "duration=10s",
            "--cosim",
            "zenoh",
            "--run-id",
            "tel",
            "--connect",
            ep(p),
            "--connect",
            ep(w),
            "--listen",
            ep(port()),
            "-o",
            str(tmp_path / "out"),
        )
        assert r.returncode == 0, r.stderr
        time.sleep(0.5)
    finally:
        session.close()
        stop(plant)
    assert [s["state"] for s in got["status"]][-1] == "finished"
    assert len(got["samples"]) > 50 and "altitude" in got["samples"][-1]
    assert got["metrics"][-1]["fraction"] == pytest.approx(1.0)
    assert sum(len(b) for b in got["jobs"]) > 100
