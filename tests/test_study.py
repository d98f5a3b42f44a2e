"""Studies: grids, validation, results, resume, failed runs, and a delay margin from theory."""

from __future__ import annotations

import csv
import textwrap

import pytest

from simparc.errors import ConfigError
from simparc.study import load_study

from .conftest import ROOT, cli, simulate

LOOP = ROOT / "architecture" / "timing" / "integrator_loop.yaml"


def _study(tmp_path, body: str):
    f = tmp_path / "study.yaml"
    f.write_text(f"architecture: {LOOP}\n" + textwrap.dedent(body), encoding="utf-8")
    return f


def test_grid_product_zip_and_ranges(tmp_path):
    s = load_study(
        _study(
            tmp_path,
            "vary:\n  tasks.controller.wcet: {from: 10 ms, to: 1000 ms, num: 3, scale: log}\n  tasks.controller.priority: [1, 2]\nseeds: 2\nmetrics: [control.growth]\n",
        )
    )
    assert len(s.runs) == 3 * 2 * 2
    assert [dict(r.params)["tasks.controller.wcet"] for r in s.runs[::4]] == ["10000000 ns", "100000000 ns", "1000000000 ns"]
    z = load_study(
        _study(
            tmp_path,
            "vary:\n  tasks.controller.wcet: [10 ms, 20 ms]\n  tasks.controller.priority: [1, 2]\ncombine: zip\nmetrics: [control.growth]\n",
        )
    )
    assert [r.params for r in z.runs] == [
        (("tasks.controller.wcet", "10 ms"), ("tasks.controller.priority", 1)),
        (("tasks.controller.wcet", "20 ms"), ("tasks.controller.priority", 2)),
    ]


def test_a_path_that_does_not_exist_is_located(tmp_path):
    f = _study(tmp_path, "vary:\n  tasks.ctrl.wcet: [10 ms]\nmetrics: [control.growth]\n")
    with pytest.raises(ConfigError) as e:
        load_study(f)
    assert str(e.value).startswith(f"{f}:3: vary.tasks.ctrl.wcet: tasks.ctrl.wcet: no item named 'ctrl' in tasks")
    p = cli("sweep", str(f), "-o", str(tmp_path / "o"))
    assert p.returncode == 2 and "no item named 'ctrl'" in p.stderr and not (tmp_path / "o").exists()


def test_zip_needs_equal_lengths(tmp_path):
    with pytest.raises(ConfigError, match="zip needs every list"):
        load_study(
            _study(
                tmp_path,
                "vary:\n  tasks.controller.wcet: [10 ms, 20 ms]\n  tasks.controller.priority: [1]\ncombine: zip\nmetrics: [control.growth]\n",
            )
        )


def _rows(folder):
    with open(folder / "results.csv") as f:
        return list(csv.DictReader(f))


def test_delay_margin_of_the_sampled_integrator_matches_theory(tmp_path):
    # K = 15 1/s, h = 100 ms, delay = the controller's execution time: stable iff K tau < 1
    p = cli("sweep", str(ROOT / "architecture" / "studies" / "reference_delay.yaml"), "-o", str(tmp_path / "o"), "-j", "2")
    assert p.returncode == 0, p.stderr
    rows = _rows(tmp_path / "o")
    for r in rows:
        tau = int(r["tasks.controller.wcet"].split()[0]) / 1e9
        stable = float(r["control.growth"]) < 1
        assert stable == (15 * tau < 1), r


def test_resume_skips_what_is_done_and_gives_the_same_table(tmp_path):
    study = str(ROOT / "architecture" / "studies" / "reference_delay.yaml")
    full = tmp_path / "full"
    assert cli("sweep", study, "-o", str(full), "-j", "2").returncode == 0
    part = tmp_path / "part"
    assert cli("sweep", study, "-o", str(part), "-j", "2").returncode == 0
    runs = sorted((part / "runs").glob("*.json"))
    for f in runs[::2]:  # as if the study had been killed with half its runs not written
        f.unlink()
    (part / "results.csv").unlink()
    before = {f.name: f.stat().st_mtime_ns for f in (part / "runs").glob("*.json")}
    assert cli("sweep", study, "-o", str(part), "-j", "2").returncode == 0
    after = {f.name: f.stat().st_mtime_ns for f in (part / "runs").glob("*.json")}
    assert all(after[k] == v for k, v in before.items())  # done runs were not redone
    strip = lambda rows: [{k: v for k, v in r.items() if k != "wall_time"} for r in rows]
    assert strip(_rows(part)) == strip(_rows(full))


def test_a_failed_run_is_recorded_and_the_study_goes_on(tmp_path):
    f = _study(tmp_path, "vary:\n  tasks.controller.params.gain: [2.0, broken]\nmetrics: [control.growth]\n")
    p = cli("sweep", str(f), "-o", str(tmp_path / "o"), "-j", "1")
    assert p.returncode == 1, p.stderr  # a failed run: exit status 1, the table and report written
    assert "2 runs, 1 failed (errors in the error column of results.csv and in runs/)" in p.stdout
    assert (tmp_path / "o" / "report.md").exists()
    rows = _rows(tmp_path / "o")
    assert rows[0]["error"] == "" and float(rows[0]["control.growth"]) < 1
    assert "TypeError" in rows[1]["error"] and rows[1]["control.growth"] == ""


def test_margin_finds_the_sampled_delay_limit():
    # x[k+1] = (1 - K (h - tau)) x[k] - K tau x[k-1]: stable iff K tau < 1 -> tau* = 1/15 s
    import json

    args = ["margin", str(LOOP), "--vary", "tasks.controller.wcet", "--metric", "control.growth", "--until", ">= 1"]
    args += ["--lo", "10 ms", "--hi", "95 ms"]
    p = cli(*args, "--json")
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout)
    lo, hi = (int(r[k].split()[0]) / 1e9 for k in ("passing", "failing"))
    assert lo < 1 / 15 < hi and abs(lo - 1 / 15) < 0.02 / 15
    # the terminal line gives each exact duration a reading beside it
    assert cli(*args).stdout.strip() == (
        f"tasks.controller.wcet: passes at {r['passing']} ({lo * 1e3:.4g} ms), fails at {r['failing']} ({hi * 1e3:.4g} ms) "
        f"(control.growth >= 1.0); {r['values']} values, {r['runs']} runs"
    )


def test_margin_finds_the_continuous_delay_limit_through_a_bus():
    # u = -K x(t - tau), the delay being a link's propagation: stable iff K tau < pi / 2
    import json
    import math

    p = cli(
        "margin", str(ROOT / "architecture" / "timing" / "integrator_delay_bus.yaml"), "--vary", "buses.link.propagation",
        "--metric", "control.growth", "--lo", "1 s", "--hi", "2 s", "--json",
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout)
    found = int(r["passing"].split()[0]) / 1e9
    assert abs(found - math.pi / 2) < 0.02 * math.pi / 2


LAG_DELAY = """
duration: DUR
cpus: [{name: c, scheduler: fixed_priority}]
devices:
  - {name: sens, kind: sensor, sensor: xs, period: 10 ms}
  - {name: act, kind: actuator, inputs: [u], delay: 1 s}
tasks:
  - {name: ctl, cpu: c, period: 10 ms, wcet: 10 us, reads: [sens], writes: [act],
     code: "tasks.examples:Proportional", params: {gain: 2.0, signal: sens, output: act}}
plant:
  model: plant.reference:FirstOrderLag
  params: {gain: 1.0, time_constant: 1 s}
  initial: {x: 1.0}
  sensors: {xs: {kind: state, signal: x}}
  record: 10 ms
"""


@pytest.mark.parametrize("duration", ["60 s", "240 s"])
def test_margin_of_a_lag_with_delay_matches_theory_whatever_the_duration(tmp_path, duration):
    """2 e^(-s tau) / (s + 1): crossover at w = sqrt(3), phase margin 2 pi / 3, so tau* =
    2 pi / (3 sqrt 3) = 1.2092 s, less about h/2 for the 10 ms sample and hold. The growth once
    compared the last quarter with the first, whose peak is the initial condition (decaying
    before the first delayed command): growing loops passed, the margin grew with the run
    (1.2266 s at 60 s, 1.2061 s at 480 s)."""
    import json
    import math

    f = tmp_path / "lag.yaml"
    f.write_text(LAG_DELAY.replace("DUR", duration))
    p = cli("margin", str(f), "--vary", "devices.act.delay", "--metric", "control.growth", "--lo", "0.5 s", "--hi", "2 s", "--tolerance", "0.002", "--json")  # fmt: skip
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout)
    lo, hi = (int(r[k].split()[0]) / 1e9 for k in ("passing", "failing"))
    theory = 2 * math.pi / (3 * math.sqrt(3))
    assert theory - 0.010 < lo < hi < theory, (lo, hi)


def test_a_loop_that_blew_up_fails_and_one_at_the_float_floor_passes():
    """Over 600 s the unstable loop's state goes to inf (allowed): its growth, inf, is written
    as null in JSON but kept as text under ``nonfinite``, so margin judges it a failure; the
    stable one decays to 2e-323 in both late quarters: converged, not a ratio of 1. The margin
    is the theory's 1/15 s."""
    import json

    r = simulate(LOOP.read_text(), overrides=("duration=600 s", "allow_nonfinite=true", "tasks.controller.wcet=95 ms"))
    assert r.summary["control"]["growth"] is None and r.summary["nonfinite"]["control.growth"] == "inf"
    r = simulate(LOOP.read_text(), overrides=("duration=600 s", "tasks.controller.wcet=10 ms"))
    assert r.summary["control"]["final"] < 1e-300 and r.summary["control"]["growth"] < 1e-300
    p = cli(
        "margin", str(LOOP), "--vary", "tasks.controller.wcet", "--metric", "control.growth", "--lo", "10 ms", "--hi", "95 ms",
        "--set", "duration=600 s", "--set", "allow_nonfinite=true", "--json",
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout)
    lo, hi = (int(r[k].split()[0]) / 1e9 for k in ("passing", "failing"))
    assert lo < 1 / 15 < hi


def test_margin_bad_bracket_is_a_clear_error():
    p = cli("margin", str(LOOP), "--vary", "tasks.controller.wcet", "--metric", "control.growth", "--lo", "80 ms", "--hi", "95 ms")
    assert p.returncode == 2 and "already fails" in p.stderr and "Traceback" not in p.stderr


def test_parquet_holds_the_same_table(tmp_path):
    import pyarrow.parquet as pq

    study = str(ROOT / "architecture" / "studies" / "reference_delay.yaml")
    assert cli("sweep", study, "-o", str(tmp_path / "o"), "-j", "1").returncode == 0
    table = pq.read_table(tmp_path / "o" / "results.parquet").to_pylist()
    rows = _rows(tmp_path / "o")
    assert [r["tasks.controller.wcet"] for r in table] == [r["tasks.controller.wcet"] for r in rows]
    assert [r["control.growth"] for r in table] == [float(r["control.growth"]) for r in rows]


def test_dask_engine_gives_the_same_results_as_local_processes(tmp_path):
    # CI starts `dask scheduler` and `dask worker` on loopback (SIMPARC_DASK_ADDRESS); elsewhere
    # the test starts a local cluster on 127.0.0.1 itself
    import contextlib
    import os

    study = str(ROOT / "architecture" / "studies" / "reference_delay.yaml")
    address = os.environ.get("SIMPARC_DASK_ADDRESS")
    with contextlib.ExitStack() as stack:
        if not address:
            from distributed import LocalCluster

            cluster = stack.enter_context(
                LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None, processes=True)
            )
            address = cluster.scheduler_address
        p = cli("sweep", study, "-o", str(tmp_path / "dask"), "--dask", address)
    assert p.returncode == 0, p.stderr
    assert cli("sweep", study, "-o", str(tmp_path / "local"), "-j", "2").returncode == 0
    strip = lambda rows: [{k: v for k, v in r.items() if k != "wall_time"} for r in rows]
    assert strip(_rows(tmp_path / "dask")) == strip(_rows(tmp_path / "local"))


def test_a_killed_sweep_resumes_to_the_same_table(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    f = _study(
        tmp_path, "set:\n  duration: 300 s\nvary:\n  tasks.controller.wcet: {from: 5 ms, to: 95 ms, num: 16}\nmetrics: [control.growth]\n"
    )
    out = tmp_path / "o"
    proc = subprocess.Popen(
        [sys.executable, "-m", "simparc.cli", "sweep", str(f), "-o", str(out), "-j", "1"], cwd=ROOT, start_new_session=True
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(list((out / "runs").glob("*.json")) if (out / "runs").exists() else []) < 4:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the whole sweep, workers included
    proc.wait()
    done = len(list((out / "runs").glob("*.json")))
    assert 4 <= done < 16 and not (out / "results.csv").exists()
    assert cli("sweep", str(f), "-o", str(out), "-j", "2").returncode == 0
    full = tmp_path / "full"
    assert cli("sweep", str(f), "-o", str(full), "-j", "2").returncode == 0
    strip = lambda rows: [{k: v for k, v in r.items() if k != "wall_time"} for r in rows]
    assert strip(_rows(out)) == strip(_rows(full))


def test_one_value_for_several_paths(tmp_path):
    s = load_study(_study(tmp_path, "vary:\n  tasks.controller.wcet, tasks.controller.deadline: [30 ms]\nmetrics: [control.growth]\n"))
    assert s.runs[0].overrides == ["tasks.controller.wcet=30 ms", "tasks.controller.deadline=30 ms", "seed=0"]


def test_margin_bounds_in_plain_seconds_for_a_duration_bisect_in_nanoseconds():
    # the same limit as above, with --lo/--hi written as plain numbers of seconds
    import json

    p = cli(
        "margin",
        str(LOOP),
        "--vary",
        "tasks.controller.wcet",
        "--metric",
        "control.growth",
        "--until",
        ">= 1",
        "--lo",
        "0.01",
        "--hi",
        "0.095",
        "--json",
    )
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout)
    lo, hi = (int(r[k].split()[0]) / 1e9 for k in ("passing", "failing"))
    assert lo < 1 / 15 < hi and abs(lo - 1 / 15) < 0.02 / 15
