"""Hand-computed schedules: preemption, context switches, ISRs, non-preemption, round robin,
speed, miss policies, I/O semantics, chains, devices, end of run."""

from __future__ import annotations

import numpy as np
import pytest

from .conftest import MS, US, simulate


def rows(r, task):
    j = r.task_jobs(task)
    return list(zip(j["release"].tolist(), j["start"].tolist(), j["finish"].tolist()))


def test_preemption_with_context_switch_costs():
    r = simulate(
        """
        duration: 10 ms
        cpus: [{name: c, scheduler: fixed_priority, context_switch: 100 us}]
        tasks:
          - {name: hi, cpu: c, period: 10 ms, offset: 2 ms, wcet: 1 ms, priority: 1}
          - {name: lo, cpu: c, period: 20 ms, wcet: 5 ms, priority: 2}
        """
    )
    # lo: switch in 0-0.1, runs 0.1-2 (1.9 ms done); hi: switch 2-2.1, runs to 3.1;
    # lo: switch back 3.1-3.2, 3.1 ms left -> finishes at 6.3 ms
    assert rows(r, "hi") == [(2 * MS, 2 * MS, 3100 * US)]
    assert rows(r, "lo") == [(0, 0, 6300 * US)]
    c = r.summary["cpus"]["c"]
    assert c["context_switches"] == 3 and c["preemptions"] == 1
    assert c["utilization"] == (6300 * US) / (10 * MS)


def test_isr_steals_cycles_without_a_context_switch():
    r = simulate(
        """
        duration: 10 ms
        cpus: [{name: c, scheduler: fixed_priority, context_switch: 50 us}]
        interrupts:
          - {name: timer, cpu: c, handler: 200 us, period: 5 ms, offset: 1 ms}
        tasks:
          - {name: t, cpu: c, period: 10 ms, wcet: 3 ms}
        """
    )
    # t: switch 0-0.05, work to 1, ISR 1-1.2, resumes (same job: no switch), ends at 3.25 ms
    assert rows(r, "t") == [(0, 0, 3250 * US)]
    isr = r.isrs
    assert isr["raised"].tolist() == [1 * MS, 6 * MS] and isr["finish"].tolist() == [1200 * US, 6200 * US]


def test_isr_activates_a_task_and_nesting_order():
    text = """
        duration: 5 ms
        cpus: [{name: c, scheduler: fixed_priority, interrupt_nesting: NEST}]
        interrupts:
          - {name: slow, cpu: c, handler: 1 ms, priority: 1, period: 10 ms}
          - {name: fast, cpu: c, handler: 200 us, priority: 0, period: 10 ms, offset: 500 us, activates: [worker]}
        tasks:
          - {name: worker, cpu: c, wcet: 1 ms, deadline: 5 ms}
        """
    nested = simulate(text.replace("NEST", "true"))
    # fast preempts slow: fast 0.5-0.7, slow resumes to 1.2; worker released at 0.7, runs 1.2-2.2
    assert nested.isrs["finish"].tolist() == [700 * US, 1200 * US]
    assert rows(nested, "worker") == [(700 * US, 1200 * US, 2200 * US)]
    flat = simulate(text.replace("NEST", "false"))
    # without nesting fast waits for slow: 1.0-1.2, worker 1.2-2.2
    assert sorted(flat.isrs["finish"].tolist()) == [1 * MS, 1200 * US]
    assert rows(flat, "worker") == [(1200 * US, 1200 * US, 2200 * US)]
    assert flat.summary["interrupts"]["fast"]["latency"]["max"] == 0.0005


def test_non_preemptive_runs_to_completion():
    r = simulate(
        """
        duration: 20 ms
        cpus: [{name: c, scheduler: fixed_priority_np}]
        tasks:
          - {name: hi, cpu: c, period: 20 ms, offset: 1 ms, wcet: 1 ms, priority: 1}
          - {name: lo, cpu: c, period: 20 ms, wcet: 4 ms, priority: 2}
        """
    )
    assert rows(r, "lo") == [(0, 0, 4 * MS)]
    assert rows(r, "hi") == [(1 * MS, 4 * MS, 5 * MS)]


def test_round_robin_quantum():
    r = simulate(
        """
        duration: 10 ms
        cpus: [{name: c, scheduler: round_robin, quantum: 1 ms}]
        tasks:
          - {name: a, cpu: c, period: 10 ms, wcet: 2500 us}
          - {name: b, cpu: c, period: 10 ms, wcet: 2500 us}
        """
    )
    # a 0-1, b 1-2, a 2-3, b 3-4, a 4-4.5, b 4.5-5
    assert rows(r, "a") == [(0, 0, 4500 * US)]
    assert rows(r, "b") == [(0, 1 * MS, 5 * MS)]
    seg = r.segments
    assert list(zip(seg["owner"].tolist(), seg["start"].tolist(), seg["end"].tolist())) == [
        (0, 0, 1 * MS), (1, 1 * MS, 2 * MS), (0, 2 * MS, 3 * MS), (1, 3 * MS, 4 * MS), (0, 4 * MS, 4500 * US), (1, 4500 * US, 5 * MS)
    ]  # fmt: skip


def test_speed_scales_execution_times():
    r = simulate(
        "duration: 10 ms\ncpus: [{name: c, scheduler: edf, speed: 2.0}]\ntasks:\n  - {name: t, cpu: c, period: 10 ms, wcet: 3 ms}\n"
    )
    assert r.worst_response("t") == 1500 * US


@pytest.mark.parametrize("wcet, speed, took", [("3 ms", 0.3, 10 * MS), ("300 us", 0.3, MS), ("7 us", 0.7, 10 * US), ("3 us", 0.6, 5 * US)])
def test_speed_divides_as_written_in_decimal(wcet, speed, took):
    """3 ms at speed 0.3 is exactly 10 ms: the speed is the decimal 3/10, not the binary float
    just below it (which made 10 ms + 1 ns, a miss, and an overload warning at U = 1)."""
    import simparc
    from simparc.config import warnings_for

    text = f"duration: 20 ms\ncpus: [{{name: c, scheduler: fixed_priority, speed: {speed}}}]\ntasks:\n  - {{name: t, cpu: c, period: {took} ns, wcet: {wcet}}}\n"
    r = simulate(text)
    assert r.worst_response("t") == took and r.summary["tasks"]["t"]["deadline_misses"] == 0
    assert not any("overloaded" in w for w in warnings_for(simparc.loads(text)))


def test_a_job_that_never_started_has_no_core():
    """On a single-core CPU too: core -1 (empty in jobs.csv) for a job that never ran; a job
    dispatched at the end instant has its start (events at exactly the end are processed)."""
    r = simulate(
        """
        duration: 20 ms
        cpus: [{name: c, scheduler: fixed_priority}]
        tasks:
          - {name: hog, cpu: c, period: 10 ms, wcet: 10 ms, priority: 1}
          - {name: low, cpu: c, period: 10 ms, wcet: 1 ms, priority: 2}
        """
    )
    j = r.jobs
    got = sorted(zip(j["task"].tolist(), j["job"].tolist(), j["start"].tolist(), j["core"].tolist()))
    assert got == [(0, 0, 0, 0), (0, 1, 10 * MS, 0), (1, 0, 20 * MS, 0), (1, 1, -1, -1)]


@pytest.mark.parametrize("nesting", ["true", "false"])
def test_timer_interrupts_of_one_priority_at_one_instant_run_in_declaration_order(nesting):
    r = simulate(
        f"""
        duration: 10 ms
        cpus: [{{name: c, scheduler: fixed_priority, interrupt_nesting: {nesting}}}]
        interrupts:
          - {{name: a, cpu: c, handler: 200 us, priority: 0, period: 10 ms}}
          - {{name: b, cpu: c, handler: 100 us, priority: 0, period: 10 ms}}
          - {{name: c2, cpu: c, handler: 100 us, priority: 0, period: 10 ms}}
        tasks:
          - {{name: t, cpu: c, period: 10 ms, wcet: 1 ms}}
        """
    )
    i = r.isrs
    assert list(zip(i["irq"].tolist(), i["start"].tolist(), i["finish"].tolist())) == [
        (0, 0, 200 * US), (1, 200 * US, 300 * US), (2, 300 * US, 400 * US)
    ]  # fmt: skip
    assert rows(r, "t") == [(0, 400 * US, 1400 * US)]


def test_a_round_robin_quantum_within_the_context_switch_is_warned():
    """Each dispatch's switch uses the whole quantum: two jobs sharing the CPU never progress
    (the run shows it), and validation says so, also for one task (an interrupt can make two of
    its jobs share the CPU); a longer quantum is fine."""
    import simparc
    from simparc.config import warnings_for

    text = """
        duration: 40 ms
        cpus: [{name: c, scheduler: round_robin, quantum: Q, context_switch: 50 us}]
        tasks:
          - {name: a, cpu: c, period: 20 ms, wcet: 1 ms}
          - {name: b, cpu: c, period: 20 ms, wcet: 1 ms}
    """
    stuck = simulate(text.replace("Q", "50 us"))
    assert stuck.summary["tasks"]["a"]["completed"] == 0 and stuck.summary["tasks"]["b"]["completed"] == 0
    (w,) = [w for w in warnings_for(simparc.loads(text.replace("Q", "50 us"))) if "quantum" in w]
    assert w.startswith("cpu 'c': round_robin quantum (50 us) not longer than its context_switch (50 us)")
    assert not [w for w in warnings_for(simparc.loads(text.replace("Q", "51 us"))) if "quantum" in w]
    alone = text.replace("Q", "10 us").split("          - {name: b")[0]
    assert [w for w in warnings_for(simparc.loads(alone)) if "quantum" in w]


def test_ties_follow_declaration_order():
    r = simulate(
        """
        duration: 10 ms
        cpus: [{name: c, scheduler: fixed_priority}]
        tasks:
          - {name: first, cpu: c, period: 10 ms, wcet: 1 ms, priority: 3}
          - {name: second, cpu: c, period: 10 ms, wcet: 1 ms, priority: 3}
        """
    )
    assert rows(r, "first") == [(0, 0, 1 * MS)] and rows(r, "second") == [(0, 1 * MS, 2 * MS)]


def test_completion_and_release_at_the_same_instant_need_no_preemption():
    # hi is released exactly when lo completes: lo finishes, no preemption, no extra switch
    r = simulate(
        """
        duration: 10 ms
        cpus: [{name: c, scheduler: fixed_priority, context_switch: 10 us}]
        tasks:
          - {name: hi, cpu: c, period: 10 ms, offset: 2010 us, wcet: 1 ms, priority: 1}
          - {name: lo, cpu: c, period: 10 ms, wcet: 2 ms, priority: 2}
        """
    )
    assert rows(r, "lo") == [(0, 0, 2010 * US)]
    assert r.summary["cpus"]["c"]["preemptions"] == 0


def test_miss_policies():
    base = """
        duration: 50 ms
        cpus: [{name: c, scheduler: fixed_priority}]
        tasks:
          - {name: t, cpu: c, period: 10 ms, deadline: DL, wcet: WC, miss_policy: POLICY}
    """
    aborted = simulate(base.replace("DL", "4 ms").replace("WC", "6 ms").replace("POLICY", "abort"))
    s = aborted.summary["tasks"]["t"]
    assert s["jobs"] == 5 and s["aborted"] == 5 and s["deadline_misses"] == 5 and s["completed"] == 0
    # the CPU only worked until each abort
    assert aborted.summary["cpus"]["c"]["utilization"] == 20 / 50
    skip = simulate(base.replace("DL", "10 ms").replace("WC", "14 ms").replace("POLICY", "skip_next"))
    s = skip.summary["tasks"]["t"]
    # job 0: 0-14 (missed), release at 10 skipped, job 1 at 20-34, release at 30 skipped, job 2 at 40
    assert [x[0] for x in rows(skip, "t")] == [0, 20 * MS, 40 * MS] and s["skipped"] == 2
    cont = simulate(base.replace("DL", "10 ms").replace("WC", "12 ms").replace("POLICY", "continue"))
    assert [x[2] for x in rows(cont, "t")][:3] == [12 * MS, 24 * MS, 36 * MS]
    # jobs 0-3 finish late; job 4 (released 40, deadline 50 = the end) is cut at its deadline:
    # unfinished, and missed (abort withdraws it at that instant, which counts the same)
    assert cont.summary["tasks"]["t"]["deadline_misses"] == 5
    assert cont.summary["tasks"]["t"]["unfinished"] == 1


@pytest.mark.parametrize(
    "scheduler", ["fixed_priority", "fixed_priority_np", "edf", "round_robin, quantum: 1 ms", "global_fixed_priority, cores: 2"]
)
@pytest.mark.parametrize("duration", ["30 ms", "4 ms"])
def test_a_job_that_ends_at_its_deadline_meets_it_under_abort(scheduler, duration):
    """Its completion and the withdrawal at its deadline fall on one instant: the completion
    wins (a miss is a finish after the deadline), so it is not aborted and its follower runs;
    also at the run's end."""
    r = simulate(
        f"""
        duration: {duration}
        cpus: [{{name: c, scheduler: {scheduler}}}]
        tasks:
          - {{name: a, cpu: c, period: 10 ms, wcet: 4 ms, deadline: 4 ms, miss_policy: abort}}
          - {{name: f, cpu: c, trigger: a, wcet: 1 ms, deadline: 10 ms}}
        """
    )
    n = 3 if duration == "30 ms" else 1
    s = r.summary["tasks"]["a"]
    assert (s["completed"], s["aborted"], s["deadline_misses"]) == (n, 0, 0)
    assert rows(r, "a") == [(k * 10 * MS, k * 10 * MS, k * 10 * MS + 4 * MS) for k in range(n)]
    assert r.summary["tasks"]["f"]["completed"] == (n if duration == "30 ms" else 0)
    # 1 ns more work: it misses, and is withdrawn at its deadline
    late = simulate(
        f"duration: {duration}\ncpus: [{{name: c, scheduler: {scheduler}}}]\ntasks:\n"
        "  - {name: a, cpu: c, period: 10 ms, wcet: 4000001 ns, deadline: 4 ms, miss_policy: abort}\n"
    )
    assert late.summary["tasks"]["a"]["aborted"] == n and late.summary["tasks"]["a"]["completed"] == 0


@pytest.mark.parametrize("scheduler", ["fixed_priority", "fixed_priority_np", "edf", "round_robin, quantum: 1 ms", "global_edf, cores: 2"])
@pytest.mark.parametrize("policy", ["continue", "abort"])
@pytest.mark.parametrize("trigger", ["period: 10 ms", "trigger: tick"])
def test_a_let_job_that_ends_at_its_deadline_writes_at_it(scheduler, policy, trigger):
    """Its completion and its LET write fall on one instant, in either order (a triggered job's
    CPU may have been armed for that instant before the job was released): it writes once, at
    its deadline; it used to write nothing. Nothing else runs while it does."""
    r = simulate(
        f"""
        duration: 29 ms
        cpus: [{{name: c, scheduler: {scheduler}}}]
        tasks:
          - {{name: tick, cpu: c, period: 10 ms, offset: 5 ms, wcet: 1 ms, deadline: 10 ms}}
          - {{name: a, cpu: c, {trigger}, wcet: 4 ms, deadline: 4 ms, io: let, miss_policy: {policy}}}
          - {{name: f, cpu: c, trigger: a, wcet: 1 ms, deadline: 10 ms}}
          - {{name: b, cpu: c, period: 10 ms, offset: 4500 us, wcet: 100 us, deadline: 1 ms}}
        messages:
          - {{name: m, from: a, to: b}}
        """
    )
    # a periodic job runs 0-4 ms; a triggered one after tick's, 6-10 ms (its third is cut by the end)
    sent = [4 * MS, 14 * MS, 24 * MS] if trigger.startswith("period") else [10 * MS, 20 * MS]
    assert r.messages["sent"].tolist() == sent
    s = r.summary["tasks"]
    assert s["a"]["deadline_misses"] == 0 and s["a"]["aborted"] == 0 and s["f"]["jobs"] == len(sent)


def test_unfinished_at_the_end_is_not_a_miss():
    r = simulate("duration: 15 ms\ncpus: [{name: c, scheduler: edf}]\ntasks:\n  - {name: t, cpu: c, period: 10 ms, wcet: 8 ms}\n")
    s = r.summary["tasks"]["t"]
    assert s["jobs"] == 2 and s["completed"] == 1 and s["unfinished"] == 1 and s["deadline_misses"] == 0


@pytest.mark.parametrize("record", ["all", "none"])
def test_a_job_unfinished_at_its_deadline_at_the_end_is_a_miss_as_under_abort(record):
    """Deadline = duration, work left then: a miss under continue (the tally of --record none
    too), as abort's withdrawal at that instant is; a deadline after the end is not one yet."""
    import simparc

    text = "duration: DUR\ncpus: [{name: c, scheduler: edf}]\ntasks:\n  - {name: t, cpu: c, period: 10 ms, wcet: 12 ms, offset: 4 ms, miss_policy: POL}\n"
    for dur, misses in (("14 ms", 1), ("13 ms", 0)):
        for pol in ("continue", "abort"):
            r = simparc.simulate(simparc.loads(text.replace("DUR", dur).replace("POL", pol)), record=record)
            s = r.summary["tasks"]["t"]
            assert s["deadline_misses"] == misses and s["completed"] == 0, (dur, pol, s)


def test_completion_exactly_at_the_end_counts_as_finished():
    r = simulate(
        "duration: 10 ms\ncpus: [{name: c, scheduler: edf}]\ntasks:\n  - {name: t, cpu: c, period: 10 ms, offset: 2 ms, wcet: 8 ms}\n"
    )
    assert rows(r, "t") == [(2 * MS, 2 * MS, 10 * MS)] and r.summary["tasks"]["t"]["unfinished"] == 0


def test_chain_trigger_by_completion_and_end_to_end_latency():
    r = simulate(
        """
        duration: 100 ms
        cpus: [{name: c, scheduler: fixed_priority}]
        tasks:
          - {name: sense, cpu: c, period: 20 ms, wcet: 1 ms, priority: 1}
          - {name: compute, cpu: c, trigger: sense, wcet: 2 ms, priority: 2}
          - {name: act, cpu: c, trigger: compute, wcet: 500 us, priority: 3}
        chains:
          - {name: loop, tasks: [sense, compute, act]}
        """
    )
    assert rows(r, "compute")[0] == (1 * MS, 1 * MS, 3 * MS)
    assert rows(r, "act")[0] == (3 * MS, 3 * MS, 3500 * US)
    ch = r.summary["chains"]["loop"]
    assert ch["samples"] == 5 and ch["latency"]["max"] == 0.0035 and ch["latency"]["min"] == 0.0035


def test_chain_age_is_that_of_the_data_read_not_of_the_message_that_triggered():
    r = simulate(
        """
        duration: 10 ms
        cpus: [{name: A, scheduler: fixed_priority}, {name: B, scheduler: fixed_priority}]
        memory: [{name: dpram, cpus: [A, B], latency: 10 us}]
        tasks:
          - {name: sample, cpu: A, period: 1 ms, wcet: 100 us, priority: 1}
          - {name: hog, cpu: B, period: 10 ms, offset: 500 us, wcet: 3 ms, priority: 1}
          - {name: ctl, cpu: B, trigger: speed, wcet: 100 us, priority: 2}
        messages:
          - {name: speed, from: sample, to: ctl}
        chains:
          - {name: s2c, tasks: [sample, ctl]}
        """
    )
    # sample k reads at k ms and its message arrives at k + 0.11 ms; ctl jobs 1-3 (released at
    # 1.11, 2.11, 3.11 ms) wait for the hog (0.5-3.5 ms), then each reads the latest value, the
    # one sample 3 read at 3 ms: their ages are 3.6 - 3, 3.7 - 3 and 3.8 - 3 ms, not 3.6 - 1 ms
    # (the message that released job 1); every other job ends 0.21 ms after its sample's read
    assert rows(r, "ctl")[1:4] == [(1110 * US, 3500 * US, 3600 * US), (2110 * US, 3600 * US, 3700 * US), (3110 * US, 3700 * US, 3800 * US)]
    ch = r.summary["chains"]["s2c"]
    assert ch["samples"] == 10
    assert ch["latency"]["min"] == 0.00021 and ch["latency"]["max"] == 0.0008
    assert ch["latency"]["mean"] == (7 * 210 + 600 + 700 + 800) * US / 10 / 1e9


def test_let_reads_at_release_and_writes_at_deadline():
    r = simulate(
        """
        duration: 40 ms
        cpus: [{name: c, scheduler: fixed_priority}]
        tasks:
          - {name: ctl, cpu: c, period: 10 ms, deadline: 8 ms, wcet: 1 ms, io: let, priority: 1}
          - {name: sink, cpu: c, trigger: out, wcet: 1 ms, deadline: 10 ms, priority: 2}
        messages:
          - {name: out, from: ctl, to: sink}
        """
    )
    m = r.messages
    assert m["sent"].tolist() == [8 * MS, 18 * MS, 28 * MS, 38 * MS]
    assert rows(r, "sink")[0] == (8 * MS, 8 * MS, 9 * MS)


def test_execution_time_models_are_seeded_and_bounded():
    text = """
        duration: 2 s
        cpus: [{name: c, scheduler: edf}]
        tasks:
          - {name: u, cpu: c, period: 10 ms, wcet: 2 ms, execution_time: {distribution: uniform, min: 1 ms, max: 2 ms}}
          - {name: n, cpu: c, period: 10 ms, wcet: 2 ms, execution_time: {distribution: normal, mean: 1 ms, std: 0.5 ms, min: 0.5 ms, max: 1.5 ms}}
          - {name: e, cpu: c, period: 10 ms, wcet: 2 ms, execution_time: {distribution: empirical, samples: [100 us, 300 us, 700 us]}}
          - {name: f, cpu: c, period: 10 ms, wcet: 1 ms}
        """

    def exec_times(r, name):
        s = r.segments
        i = r.task_names.index(name)
        mask = s["owner"] == i
        return np.bincount(s["index"][mask], weights=(s["end"] - s["start"])[mask]).astype(np.int64)

    a, b, c = simulate(text, seed=1), simulate(text, seed=1), simulate(text, seed=2)
    for name in ("u", "n", "e"):
        assert (exec_times(a, name) == exec_times(b, name)).all()
        assert not (exec_times(a, name) == exec_times(c, name)).all()
    u = exec_times(a, "u")
    assert u.min() >= 1 * MS and u.max() <= 2 * MS and len(set(u.tolist())) > 100
    n = exec_times(a, "n")
    assert n.min() >= 500 * US and n.max() <= 1500 * US
    assert set(exec_times(a, "e").tolist()) == {100 * US, 300 * US, 700 * US}
    assert set(exec_times(c, "f").tolist()) == {1 * MS}


def test_adding_a_noise_source_does_not_change_another_sources_draws():
    one = """
        duration: 1 s
        cpus: [{name: c, scheduler: edf}, {name: d, scheduler: edf}]
        tasks:
          - {name: u, cpu: c, period: 10 ms, wcet: 2 ms, execution_time: {distribution: uniform, min: 1 ms, max: 2 ms}}
        """
    two = (
        one
        + "  - {name: v, cpu: d, period: 7 ms, wcet: 2 ms, jitter: 1 ms, execution_time: {distribution: uniform, min: 1 ms, max: 2 ms}}\n"
    )
    assert (simulate(one, seed=5).response_times("u") == simulate(two, seed=5).response_times("u")).all()


def test_code_returns_its_own_execution_time():
    r = simulate(
        """
        duration: 10 ms
        cpus: [{name: c, scheduler: edf}]
        tasks:
          - {name: t, cpu: c, period: 5 ms, wcet: 3 ms, code: "tasks.examples:SelfTimed", params: {base: 0.0012},
             execution_time: {distribution: code}}
        """
    )
    assert r.worst_response("t") == 1200 * US


def test_sensor_latency_interrupt_and_actuator_delay():
    r = simulate(
        """
        duration: 100 ms
        cpus: [{name: c, scheduler: fixed_priority}]
        devices:
          - {name: sonar, kind: sensor, period: 50 ms, latency: 20 ms, irq: ready}
          - {name: motor, kind: actuator, delay: 3 ms}
        interrupts:
          - {name: ready, cpu: c, handler: 100 us}
        tasks:
          - {name: acq, cpu: c, trigger: ready, wcet: 1 ms, deadline: 10 ms, reads: [sonar], writes: [motor],
             code: "tests.plantcode:ConstantThrust", params: {key: motor}}
        """
    )
    s = r.samples
    assert s["sampled"].tolist() == [0, 50 * MS] and s["ready"].tolist() == [20 * MS, 70 * MS]
    assert rows(r, "acq") == [(20100 * US, 20100 * US, 21100 * US), (70100 * US, 70100 * US, 71100 * US)]
    a = r.actuations
    assert a["commanded"].tolist() == [21100 * US, 71100 * US] and a["applied"].tolist() == [24100 * US, 74100 * US]
