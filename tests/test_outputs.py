"""The output folder, its formats, reproducibility, and the library API."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

from .conftest import ROOT, cli

VORTEX = ROOT / "architecture" / "timing" / "vortex_2cpu.yaml"
MINIMAL = ROOT / "architecture" / "timing" / "minimal.yaml"


def test_run_writes_every_output(tmp_path):
    out = tmp_path / "run"
    p = cli("run", str(VORTEX), "-o", str(out), "--window", "0:250ms")
    assert p.returncode == 0, p.stderr
    assert sorted(x.name for x in out.iterdir()) == [".simparc-run", "gantt.png", "jobs.csv", "messages.csv", "summary.json", "trace.json"]
    assert (out / "gantt.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    s = json.loads((out / "summary.json").read_text())
    for key in ("tasks", "cpus", "buses", "messages", "chains", "interrupts"):
        assert s[key]
    t = s["tasks"]["acquisition"]
    assert set(t["response_time"]) == {"min", "mean", "max", "p99"} and {"jobs", "deadline_misses", "unfinished"} <= set(t)
    assert set(s["messages"]["ranges"]["latency"]) >= {"min", "mean", "max"}
    assert set(s["chains"]["sense_to_command"]["latency"]) >= {"min", "mean", "max"}
    assert 0 < s["cpus"]["io"]["utilization"] < 1 and 0 < s["buses"]["vme"]["utilization"] < 1
    with open(out / "jobs.csv") as f:
        rows = list(csv.reader(f))
    assert rows[0][:9] == ["task", "job", "cpu", "release", "start", "finish", "response_time", "deadline", "missed"]
    assert len(rows) - 1 == sum(v["jobs"] for v in s["tasks"].values())
    # nanoseconds survive: nine decimals, and response = finish - release exactly
    for r in rows[1:50]:
        if r[5]:
            assert len(r[3].split(".")[1]) == 9
            ns = lambda x: int(x.replace(".", ""))
            assert ns(r[6]) == ns(r[5]) - ns(r[3])
    trace = json.loads((out / "trace.json").read_text())
    names = {e["args"]["name"] for e in trace["traceEvents"] if e["ph"] == "M" and e["name"] == "thread_name"}
    assert {"io tasks", "io ISRs", "ctrl tasks", "ctrl ISRs", "vme"} <= names
    assert any(e["ph"] == "X" and e["name"] == "acquisition" for e in trace["traceEvents"])


def test_json_flag_prints_the_summary(tmp_path):
    p = cli("run", str(MINIMAL), "-o", str(tmp_path / "o"), "--json", "--no-plots")
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout) == json.loads((tmp_path / "o" / "summary.json").read_text())
    assert not (tmp_path / "o" / "gantt.png").exists()


def test_same_seed_gives_byte_identical_outputs_and_another_seed_changes_only_the_stochastic(tmp_path):
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    for d, seed in ((a, "7"), (b, "7"), (c, "8")):
        p = cli("run", str(VORTEX), "-o", str(d), "--seed", seed, "--no-plots")
        assert p.returncode == 0, p.stderr
    for name in ("jobs.csv", "messages.csv", "summary.json", "trace.json"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    ja = [r for r in csv.DictReader(open(a / "jobs.csv"))]
    jc = [r for r in csv.DictReader(open(c / "jobs.csv"))]
    # no random source touches the periodic releases of low_level or the sensor-driven releases
    # of acquisition; acquisition's uniform execution time changes its response times
    rel = lambda rows, t: [r["release"] for r in rows if r["task"] == t]
    resp = lambda rows, t: [r["response_time"] for r in rows if r["task"] == t]
    assert rel(ja, "low_level") == rel(jc, "low_level") and rel(ja, "acquisition") == rel(jc, "acquisition")
    assert resp(ja, "acquisition") != resp(jc, "acquisition")


def test_rerun_replaces_the_folder(tmp_path):
    out = tmp_path / "o"
    assert cli("run", str(MINIMAL), "-o", str(out)).returncode == 0
    assert (out / "gantt.png").exists()
    assert cli("run", str(MINIMAL), "-o", str(out), "--no-plots").returncode == 0
    assert not (out / "gantt.png").exists() and (out / "jobs.csv").exists()  # the old outputs are gone
    assert [x.name for x in tmp_path.iterdir()] == ["o"]


def test_analyze_flags_nothing_on_shipped_examples():
    for f in sorted((ROOT / "architecture" / "timing").glob("*.yaml")):
        p = cli("analyze", str(f), "--json")
        assert p.returncode == 0, (f, p.stdout[-2000:], p.stderr)
        assert json.loads(p.stdout)["violations"] == 0


def test_schema_is_json_schema():
    p = cli("schema")
    doc = json.loads(p.stdout)
    assert p.returncode == 0 and "cpus" in doc["properties"] and "Task" in doc["$defs"]


def test_cli_starts_without_heavy_imports(tmp_path):
    code = (
        "import sys; from simparc.cli import main\n"
        "try:\n    main(['validate', sys.argv[1]])\nexcept SystemExit:\n    pass\n"
        "print(sorted(m for m in ('matplotlib', 'scipy', 'zenoh', 'numpy', 'simpy') if m in sys.modules))"
    )
    p = subprocess.run([sys.executable, "-c", code, str(MINIMAL)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip().splitlines()[-1] == "[]"


def test_library_api_matches_the_cli(tmp_path):
    import simparc

    r = simparc.simulate(simparc.load(MINIMAL))
    p = cli("run", str(MINIMAL), "-o", str(tmp_path / "o"), "--json", "--no-plots")
    assert json.loads(p.stdout) == json.loads(json.dumps(r.summary))


def test_the_control_table_shows_what_the_plant_reports(tmp_path):
    import os

    loop = ROOT / "architecture" / "timing" / "integrator_loop.yaml"
    env = {**os.environ, "COLUMNS": "150"}
    p = subprocess.run(
        [sys.executable, "-m", "simparc.cli", "run", str(loop), "-o", str(tmp_path / "o"), "--no-plots"],
        capture_output=True,
        text=True,
        env=env,
    )
    assert p.returncode == 0, p.stderr
    table = p.stdout[p.stdout.index("control") :]
    assert "growth" in table and "final" in table  # the reference plant's own metrics
    assert "altitude" not in table and "pitch-rate" not in table  # no rows of another plant
