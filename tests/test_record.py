"""What a run keeps (``record``), the compacted recording tables, the blocked sort of the job
rows, and the fused loop of closed CPUs against the general dispatcher."""

from __future__ import annotations

import json
import random

import numpy as np
import pytest

import simparc
import simparc.result as result_module
from simparc.kernel.record import Table
from simparc.kernel.sim import Simulator

from .conftest import cli, model

# overloaded (misses, unfinished jobs), preempted, with ISRs, aborts and a global CPU
MIXED = """
duration: 2 s
cpus:
  - {name: c0, scheduler: fixed_priority, context_switch: 50 us}
  - {name: c1, scheduler: global_edf, cores: 2}
  - {name: c2, scheduler: edf}
interrupts:
  - {name: tick, cpu: c0, handler: 300 us, period: 3 ms}
tasks:
  - {name: a, cpu: c0, period: 5 ms, wcet: 2 ms, priority: 1}
  - {name: b, cpu: c0, period: 7 ms, wcet: 3 ms, priority: 2, execution_time: {distribution: uniform, min: 1 ms, max: 3 ms}}
  - {name: c, cpu: c0, period: 20 ms, wcet: 6 ms, priority: 3, miss_policy: abort}
  - {name: h, cpu: c0, period: 40 ms, wcet: 1 ms, priority: 4}
  - {name: d, cpu: c1, period: 4 ms, wcet: 3 ms}
  - {name: e, cpu: c1, period: 6 ms, wcet: 5 ms, miss_policy: abort}
  - {name: f, cpu: c2, period: 9 ms, wcet: 5 ms}
  - {name: g, cpu: c2, period: 11 ms, wcet: 5 ms, jitter: 1 ms}
"""


def _strip(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k != "recorded"}


def test_record_none_and_jobs_give_the_summary_of_all():
    m = model(MIXED)
    full = simparc.simulate(m)
    jobs = simparc.simulate(m, record="jobs")
    none = simparc.simulate(m, record="none")
    s_all, s_jobs, s_none = full.summary, jobs.summary, none.summary
    assert sum(t["deadline_misses"] for t in s_all["tasks"].values()) > 0  # the case that matters
    assert sum(t["unfinished"] for t in s_all["tasks"].values()) > 0
    assert sum(t["aborted"] for t in s_all["tasks"].values()) > 0
    assert _strip(s_jobs) == s_all and s_jobs["recorded"] == "jobs" and "recorded" not in s_all
    assert s_none["recorded"] == "none" and none.recorded == "none"
    assert s_none["cpus"] == s_all["cpus"]  # busy times from the tallies: the same utilisations
    for name, t in s_all["tasks"].items():
        u = s_none["tasks"][name]
        for key in ("jobs", "completed", "deadline_misses", "unfinished", "aborted", "skipped", "response_jitter"):
            assert u[key] == t[key], (name, key)
        for key in ("response_time", "start_latency"):
            assert (u[key]["min"], u[key]["max"]) == (t[key]["min"], t[key]["max"]), (name, key)
            assert u[key]["mean"] == (None if t[key]["mean"] is None else pytest.approx(t[key]["mean"], rel=1e-12))
        assert u["response_time"]["p99"] is None
    assert any("record none" in w for w in s_none["warnings"])
    assert len(none.jobs["task"]) == 0 and len(jobs.jobs["task"]) == len(full.jobs["task"])
    with pytest.raises(ValueError, match="not recorded"):
        none.response_times("a")
    json.dumps(s_none, allow_nan=False)


def test_record_jobs_keeps_the_jobs_but_no_slices():
    m = model(MIXED)
    full = simparc.simulate(m)
    jobs = simparc.simulate(m, record="jobs")
    for c in full.jobs:
        assert np.array_equal(full.jobs[c], jobs.jobs[c]), c
    assert len(full.split_segments["cpu"]) > 0 and len(jobs.split_segments["cpu"]) == 0
    with pytest.raises(ValueError, match="not recorded"):
        jobs.segments  # noqa: B018
    assert len(full.segments["cpu"]) > 0


def test_run_record_option_skips_what_was_not_recorded(tmp_path):
    arch = simparc.__file__.replace("simparc/__init__.py", "architecture/timing/vortex_2cpu.yaml")
    outs = {}
    for rec in ("all", "jobs", "none"):
        p = cli("run", arch, "-o", str(tmp_path / rec), "--record", rec)
        assert p.returncode == 0, p.stderr
        outs[rec] = (sorted(f.name for f in (tmp_path / rec).iterdir() if not f.name.startswith(".")), p.stderr)
    assert {"jobs.csv", "trace.json", "gantt.png"} <= set(outs["all"][0])
    assert "trace.json" not in outs["jobs"][0] and "gantt.png" not in outs["jobs"][0] and "jobs.csv" in outs["jobs"][0]
    assert not {"jobs.csv", "trace.json", "gantt.png"} & set(outs["none"][0]) and "summary.json" in outs["none"][0]
    assert "note" not in outs["all"][1]
    notes = [line for line in outs["none"][1].splitlines() if line.startswith("note:")]
    assert len(notes) == 1 and "jobs.csv" in notes[0] and "trace.json" in notes[0]
    assert (tmp_path / "all" / "jobs.csv").read_bytes() == (tmp_path / "jobs" / "jobs.csv").read_bytes()
    assert (tmp_path / "all" / "messages.csv").read_bytes() == (tmp_path / "none" / "messages.csv").read_bytes()
    p = cli("run", arch, "-o", str(tmp_path / "w"), "--record", "jobs", "--window", "0:10ms", "--no-plots")
    assert p.returncode == 0 and "note: --window narrows trace.json and gantt.png, which --record jobs does not write" in p.stderr


def test_run_record_bad_value_is_an_input_error():
    p = cli("run", "architecture/timing/minimal.yaml", "--record", "some")
    assert p.returncode == 2
    assert "Invalid value for '--record'" in p.stderr and "Traceback" not in p.stderr


def test_simulator_refuses_an_unknown_record():
    with pytest.raises(ValueError, match="record must be one of"):
        Simulator(model(MIXED), record="everything")


def test_table_compacts_keeps_and_folds_rows():
    t = Table("a", "b")
    for i in range(5):
        t.add(i, -i)
    t.compact()
    t.add(7, 8)
    assert len(t) == 6 and t.rows_since(4) == [(4, -4), (7, 8)]
    copy = t.to_columns(release=False)
    cols = t.to_columns()
    assert copy["a"].tolist() == cols["a"].tolist() == [0, 1, 2, 3, 4, 7] and cols["b"].dtype == np.int64
    assert len(t) == 0
    seen = []
    f = Table("x", fold=lambda rows: seen.append(rows.sum(axis=0).tolist()))
    f.add(1)
    f.add(2)
    assert f.rows_since(0) == [(1,), (2,)]
    f.compact()
    assert seen == [[3]] and len(f) == 2 and not f.kept and f.to_columns()["x"].size == 0


@pytest.mark.parametrize("seed", range(6))
def test_blocked_sort_of_job_rows_is_the_lexicographic_sort(monkeypatch, seed):
    rnd = np.random.default_rng(seed)
    n = 3000
    release = np.sort(rnd.integers(0, 400, n))
    task = rnd.integers(0, 4, n)
    job = np.arange(n)
    # completion order: releases displaced by a little, a few by a lot (the carry overflows)
    shift = rnd.integers(0, 5 if seed % 2 else 60, n) + np.where(rnd.random(n) < 0.01, 2000, 0)
    order = np.argsort(np.arange(n) + shift, kind="stable")
    jobs = {"task": task[order], "job": job[order], "release": release[order], "start": release[order] + 1}
    want = np.lexsort((jobs["job"], jobs["task"], jobs["release"]))
    expected = {c: v[want] for c, v in jobs.items()}
    monkeypatch.setattr(result_module, "_BLOCK", 97)
    monkeypatch.setattr(result_module, "_CARRY", 400 if seed < 3 else 10**9)
    result_module._sort_jobs(jobs)
    for c in jobs:
        assert np.array_equal(jobs[c], expected[c]), c


def _random_closed_model(rnd: random.Random) -> str:
    sched = rnd.choice(["fixed_priority", "fixed_priority_np", "edf"])
    cs = rnd.choice([0, 0, 20, 300])
    lines = [f"duration: {rnd.choice([300, 1000])} ms", f"seed: {rnd.randrange(100)}", "cpus:"]
    lines.append(f"  - {{name: c, scheduler: {sched}, context_switch: {cs} us}}")
    lines.append("tasks:")
    for t in range(rnd.randint(1, 5)):
        period = rnd.choice([4, 5, 7, 10, 12, 20])
        wcet = max(1, int(period * 1000 * rnd.uniform(0.1, 0.5)))
        extra = ""
        if rnd.random() < 0.3:
            extra += f", execution_time: {{distribution: uniform, min: {max(1, wcet // 2)} us, max: {wcet} us}}"
        if rnd.random() < 0.3:
            extra += f", jitter: {rnd.choice([100, 900])} us"
        if rnd.random() < 0.3:
            extra += f", offset: {rnd.choice([1, 3])} ms"
        if rnd.random() < 0.3:
            extra += f", deadline: {max(1, period // 2)} ms"
        if sched != "edf":
            extra += f", priority: {rnd.randint(0, 3)}"
        lines.append(f"  - {{name: t{t}, cpu: c, period: {period} ms, wcet: {wcet} us{extra}}}")
    return "\n".join(lines)


@pytest.mark.parametrize("seed", range(12))
def test_fused_loop_of_a_closed_cpu_matches_the_general_dispatcher(monkeypatch, seed):
    m = model(_random_closed_model(random.Random(seed)))
    sim = Simulator(m)
    assert sim.cpus[0].plain
    fast = sim.run()
    monkeypatch.setattr(Simulator, "_plain_cpus", lambda self: None)
    slow_sim = Simulator(m)
    assert not slow_sim.cpus[0].plain
    slow = slow_sim.run()
    for name in ("jobs", "segments"):
        a, b = getattr(fast, name), getattr(slow, name)
        for c in a:
            assert np.array_equal(a[c], b[c]), (name, c)
    assert fast.summary == slow.summary and fast.cpu_stats == slow.cpu_stats


def test_a_cpu_that_others_give_work_is_not_closed():
    sim = Simulator(
        model(
            """
            duration: 100 ms
            cpus: [{name: a, scheduler: fixed_priority}, {name: b, scheduler: fixed_priority}, {name: c, scheduler: round_robin, quantum: 1 ms}]
            interrupts: [{name: q, cpu: b, handler: 10 us, period: 5 ms}]
            tasks:
              - {name: t1, cpu: a, period: 10 ms, wcet: 1 ms, priority: 1}
              - {name: t2, cpu: a, trigger: t1, wcet: 1 ms, priority: 2, deadline: 10 ms}
              - {name: t3, cpu: b, period: 10 ms, wcet: 1 ms, priority: 1}
              - {name: t4, cpu: c, period: 10 ms, wcet: 1 ms}
            """
        )
    )
    assert [c.plain for c in sim.cpus] == [False, False, False]


def test_chunk_boundaries_change_nothing():
    m = model(MIXED)
    one = Simulator(m).run(chunks=1)
    many = Simulator(m).run(chunks=997)
    for name in ("jobs", "segments", "isrs"):
        for c in getattr(one, name):
            assert np.array_equal(getattr(one, name)[c], getattr(many, name)[c]), (name, c)
    assert one.summary == many.summary
