"""The kernel against scheduling theory: textbook response times, exact equality with
response-time analysis at the critical instant, bounds over random task sets, EDF at and above
full utilisation."""

from __future__ import annotations

import math
from fractions import Fraction
from functools import reduce

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from simparc.analysis import analyze
from simparc.analysis.rta import Interferer, Item, fp_response

from .conftest import MS, US, model, simulate


def _fp_yaml(tasks, scheduler="fixed_priority", duration=None, cs=0, extra=""):
    hyper = reduce(math.lcm, [t[1] for t in tasks])
    dur = duration or 2 * hyper
    lines = [f"duration: {dur} ns", "cpus:", f"  - {{name: c, scheduler: {scheduler}, context_switch: {cs} ns}}", "tasks:"]
    for i, (c, t, *rest) in enumerate(tasks):
        d = f", deadline: {rest[0]} ns" if rest and rest[0] else ""
        prio = f", priority: {i}" if scheduler.startswith("fixed") else ""
        lines.append(f"  - {{name: t{i}, cpu: c, period: {t} ns, wcet: {c} ns{d}{prio}}}")
    return "\n".join(lines) + "\n" + extra


# ---------------------------------------------------------------------------- textbook sets


def test_burns_wellings_task_set():
    # Burns & Wellings, Real-Time Systems and Programming Languages: a(7,3) b(12,3) c(20,5):
    # R_a = 3, R_b = 6, R_c = 20 (rate-monotonic priorities)
    r = simulate(_fp_yaml([(3 * MS, 7 * MS), (3 * MS, 12 * MS), (5 * MS, 20 * MS)]))
    assert [r.worst_response(f"t{i}") for i in range(3)] == [3 * MS, 6 * MS, 20 * MS]


def test_buttazzo_task_set():
    # Buttazzo, Hard Real-Time Computing Systems (RTA example): (1,4) (2,6) (3,10) -> R = 1, 3, 10
    r = simulate(_fp_yaml([(1 * MS, 4 * MS), (2 * MS, 6 * MS), (3 * MS, 10 * MS)]))
    assert [r.worst_response(f"t{i}") for i in range(3)] == [1 * MS, 3 * MS, 10 * MS]


def test_minimal_file_of_the_readme():
    r = simulate(
        """
        duration: 4200 ms
        cpus:
          - {name: cpu0, scheduler: fixed_priority}
        tasks:
          - {name: t1, cpu: cpu0, period: 7 ms, wcet: 1 ms, priority: 1}
          - {name: t2, cpu: cpu0, period: 12 ms, wcet: 3 ms, priority: 2}
        """
    )
    # R2 = 3 + ceil(R2 / 7) * 1 = 4 ms; every job finishes, none misses
    assert r.worst_response("t1") == 1 * MS and r.worst_response("t2") == 4 * MS
    assert r.summary["tasks"]["t1"]["jobs"] == 600 and r.summary["tasks"]["t2"]["jobs"] == 350
    assert r.summary["tasks"]["t2"]["deadline_misses"] == 0 and r.summary["tasks"]["t2"]["unfinished"] == 0


def test_lehoczky_arbitrary_deadline_busy_period():
    # Lehoczky (1990) / Tindell: C1=26 T1=70, C2=62 T2=100, D2 = T2 * 2. The level-2 busy period
    # holds several jobs of t2; the worst one is not the first.
    text = _fp_yaml([(26 * MS, 70 * MS), (62 * MS, 100 * MS, 200 * MS)], duration=700 * MS)
    r = simulate(text)
    rt = r.response_times("t1")
    assert int(rt[0]) != int(rt.max())  # the first job is not the worst
    assert r.worst_response("t1") == 118 * MS
    assert analyze(model(text)).get("task", "t1").bound == 118 * MS


def test_deadline_monotonic_default():
    # no priorities: the shorter deadline is more urgent even with the longer period
    r = simulate(
        """
        duration: 100 ms
        cpus: [{name: c, scheduler: fixed_priority}]
        tasks:
          - {name: slow_urgent, cpu: c, period: 50 ms, deadline: 5 ms, wcet: 2 ms}
          - {name: fast, cpu: c, period: 10 ms, wcet: 4 ms}
        """
    )
    assert r.worst_response("slow_urgent") == 2 * MS
    assert r.worst_response("fast") == 6 * MS


def assert_within_bounds(text: str, n: int) -> None:
    """Every task's simulated worst case is at most its analytic bound (where there is one)."""
    rep = analyze(model(text))
    r = simulate(text)
    for i in range(n):
        b = rep.get("task", f"t{i}").bound
        if b is not None:
            assert r.worst_response(f"t{i}") <= b


# ---------------------------------------------------------------------------- exact at the critical instant

periods = st.sampled_from([2, 3, 4, 5, 6, 8, 10, 12, 15, 20, 24, 30])


@st.composite
def task_sets(draw, max_tasks=5):
    n = draw(st.integers(2, max_tasks))
    ts = sorted(draw(st.lists(periods, min_size=n, max_size=n)))
    out = []
    for t in ts:
        c = draw(st.integers(1, max(1, t * 1000 // (n + 1))))  # in us, keeps U < ~1
        out.append((c * US, t * MS))
    return out


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(task_sets())
def test_synchronous_release_worst_case_equals_rta_exactly(ts):
    text = _fp_yaml(ts)
    m = model(text)
    rep = analyze(m)
    r = simulate(text)
    for i in range(len(ts)):
        b = rep.get("task", f"t{i}").bound
        if b is None or b > ts[i][1]:
            continue  # unschedulable at this level: no exactness claim
        assert r.worst_response(f"t{i}") == b


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(task_sets(4), st.integers(0, 50), st.lists(st.integers(0, 3000), min_size=4, max_size=4), st.integers(0, 2**16))
def test_offsets_jitter_and_context_switches_stay_below_the_bound(ts, cs_us, jitter_us, seed):
    tasks = "\n".join(
        f"  - {{name: t{i}, cpu: c, period: {t} ns, wcet: {c} ns, priority: {i}, jitter: {min(jitter_us[i] * US, t // 2)} ns, offset: {(i * 1777 * US) % t} ns}}"
        for i, (c, t) in enumerate(ts)
    )
    text = f"duration: 400 ms\nseed: {seed}\ncpus:\n  - {{name: c, scheduler: fixed_priority, context_switch: {cs_us} us}}\ninterrupts:\n  - {{name: tick, cpu: c, handler: 50 us, period: 3 ms}}\ntasks:\n{tasks}\n"
    assert_within_bounds(text, len(ts))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(task_sets(4), st.integers(0, 2**16))
def test_non_preemptive_stays_below_davis_bound(ts, seed):
    tasks = "\n".join(
        f"  - {{name: t{i}, cpu: c, period: {t} ns, wcet: {c} ns, priority: {i}, offset: {(i * 977 * US) % t} ns,"
        f" execution_time: {{distribution: uniform, min: {max(1, c // 2)} ns, max: {c} ns}}}}"
        for i, (c, t) in enumerate(ts)
    )
    text = f"duration: 300 ms\nseed: {seed}\ncpus:\n  - {{name: c, scheduler: fixed_priority_np, context_switch: 5 us}}\ntasks:\n{tasks}\n"
    assert_within_bounds(text, len(ts))


def test_non_preemptive_blocking_is_exact_in_discrete_time():
    # lp starts 1 ns before hp's release and blocks it for C_lp - 1 ns: R_hp = 1 + 5 - 1 ms-ish
    r = simulate(
        """
        duration: 40 ms
        cpus: [{name: c, scheduler: fixed_priority_np}]
        tasks:
          - {name: hp, cpu: c, period: 20 ms, offset: 1000001 ns, wcet: 1 ms, priority: 1}
          - {name: lp, cpu: c, period: 20 ms, offset: 1 ms, wcet: 5 ms, priority: 2}
        """
    )
    bound = (
        analyze(
            model(
                "duration: 1 s\ncpus: [{name: c, scheduler: fixed_priority_np}]\ntasks:\n  - {name: hp, cpu: c, period: 20 ms, wcet: 1 ms, priority: 1}\n  - {name: lp, cpu: c, period: 20 ms, wcet: 5 ms, priority: 2}\n"
            )
        )
        .get("task", "hp")
        .bound
    )
    assert r.worst_response("hp") == 5 * MS - 1 + 1 * MS == bound


# ---------------------------------------------------------------------------- EDF


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(periods, min_size=2, max_size=4), st.data())
def test_edf_meets_every_deadline_at_full_utilisation(ps, data):
    # utilisation exactly 1: u_i = k_i / 1000 with sum k_i = 1000, C_i = T_i * u_i (whole ns)
    ps = sorted(ps)
    cuts = sorted(data.draw(st.lists(st.integers(1, 999), min_size=len(ps) - 1, max_size=len(ps) - 1, unique=True)))
    ks = [b - a for a, b in zip([0, *cuts], [*cuts, 1000])]
    tasks = [(p * MS * k // 1000, p * MS) for p, k in zip(ps, ks)]
    assert sum(Fraction(c, t) for c, t in tasks) == 1
    hyper = reduce(math.lcm, ps)
    r = simulate(_fp_yaml(tasks, scheduler="edf", duration=3 * hyper * MS))
    assert sum(v["deadline_misses"] for v in r.summary["tasks"].values()) == 0
    assert r.summary["cpus"]["c"]["utilization"] == 1.0


def test_edf_misses_above_full_utilisation():
    r = simulate(_fp_yaml([(3 * MS, 6 * MS), (4 * MS, 8 * MS), (1 * MS, 24 * MS)], scheduler="edf", duration=240 * MS))
    assert sum(v["deadline_misses"] for v in r.summary["tasks"].values()) > 0
    assert (
        analyze(model(_fp_yaml([(3 * MS, 6 * MS), (4 * MS, 8 * MS), (1 * MS, 24 * MS)], scheduler="edf"))).get("task", "t0").bound is None
    )


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(task_sets(4), st.lists(st.integers(50, 100), min_size=4, max_size=4))
def test_edf_schedulable_by_qpa_means_no_miss_with_constrained_deadlines(ts, dpct):
    tasks = [(c, t, max(c, t * d // 100)) for (c, t), d in zip(ts, dpct)]
    text = _fp_yaml(tasks, scheduler="edf")
    rep = analyze(model(text))
    r = simulate(text)
    if all(rep.get("task", f"t{i}").bound is not None for i in range(len(tasks))):
        assert sum(v["deadline_misses"] for v in r.summary["tasks"].values()) == 0


@st.composite
def loaded_sets(draw, max_tasks=4):
    """2-4 tasks at a total utilisation of 0.5-1.0 (C_i = u_i T_i), as (C, T) in ns."""
    n = draw(st.integers(2, max_tasks))
    ts = draw(st.lists(periods, min_size=n, max_size=n))
    shares = draw(st.lists(st.integers(1, 100), min_size=n, max_size=n))
    total = draw(st.integers(50, 100))
    return [(max(1, t * MS * total * w // (100 * sum(shares))), t * MS) for t, w in zip(ts, shares)]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(loaded_sets(), st.lists(st.integers(20, 100), min_size=4, max_size=4), st.lists(st.integers(0, 120), min_size=4, max_size=4))
def test_edf_with_release_jitter_passes_the_demand_test_only_if_its_densest_releases_meet_every_deadline(ts, dpct, jpct):
    """Deadlines from the actual release: a set the demand test accepts misses no deadline
    when every task's releases come as densely as its jitter allows, all from one instant (the
    first late by its whole jitter, the next on time: offset maxJ - J, trace [J, 0])."""
    tasks = [(c, t, max(c, t * d // 100), t * j // 100) for (c, t), d, j in zip(ts, dpct, jpct)]
    top = max(j for *_, j in tasks)
    lines = ["cpus: [{name: c, scheduler: edf}]", "tasks:"]
    for i, (c, t, d, j) in enumerate(tasks):
        jit = f", jitter: {j} ns, jitter_trace: [{j} ns, 0 ns]" if j else ""
        lines.append(f"  - {{name: t{i}, cpu: c, period: {t} ns, wcet: {c} ns, deadline: {d} ns, offset: {top - j} ns{jit}}}")
    hyper = reduce(math.lcm, [t for _, t, _, _ in tasks])
    text = f"duration: {top + 2 * hyper} ns\n" + "\n".join(lines) + "\n"
    rep = analyze(model(text))
    if all(rep.get("task", f"t{i}").bound is not None for i in range(len(tasks))):
        r = simulate(text)
        assert sum(v["deadline_misses"] for v in r.summary["tasks"].values()) == 0


def test_edf_demand_counts_a_job_only_once_its_deadline_can_be_in_the_window():
    """One task alone, D = 5 ms and J = 5 ms: every response is 1 ms, so no deadline is ever
    missed; the demand test used to count the job in windows shorter than D (t + J >= D) and
    called the CPU unanalysable. And an EDF receiver of a jittery interrupt at U = 0.1."""
    one = "duration: 1 s\ncpus: [{name: c, scheduler: edf}]\ntasks:\n  - {name: a, cpu: c, period: 10 ms, wcet: 1 ms, deadline: 5 ms, jitter: 5 ms}\n"
    assert analyze(model(one)).get("task", "a").bound == 5 * MS
    two = (
        "duration: 1 s\ncpus: [{name: c0, scheduler: fixed_priority}, {name: c1, scheduler: edf}]\n"
        "memory: [{name: shm, cpus: [c0, c1]}]\ninterrupts: [{name: rx, cpu: c1, handler: 20 us}]\n"
        "tasks:\n  - {name: a, cpu: c0, period: 10 ms, wcet: 1 ms, jitter: 2 ms}\n  - {name: b, cpu: c1, period: 10 ms, wcet: 1 ms}\n"
        "messages: [{name: m, from: a, to: b, irq: rx}]\n"
    )
    assert analyze(model(two)).get("task", "b").bound == 10 * MS
    # still refused where a deadline is missed: 2 + 2 ms due by 3 ms
    bad = "duration: 1 s\ncpus: [{name: c, scheduler: edf}]\ntasks:\n  - {name: a, cpu: c, period: 10 ms, wcet: 2 ms, deadline: 2 ms}\n  - {name: b, cpu: c, period: 10 ms, wcet: 2 ms, deadline: 3 ms}\n"
    assert analyze(model(bad)).get("task", "b").bound is None


def test_rta_kernel_on_a_hand_example():
    # C=3 against (1 every 4) and (2 every 6): w = 3 + 1*ceil(w/4) + 2*ceil(w/6) -> 10
    assert fp_response(Item(3, 10), [Interferer(1, 4), Interferer(2, 6)], 10**6).actual == 10
    # overload: the busy window never closes
    assert fp_response(Item(3, 4), [Interferer(2, 4)], 10**6) is None
