"""Global multiprocessor scheduling: hand-computed schedules, Dhall's effect, migration and
context-switch costs, affinity, and a job-by-job comparison against a brute-force reference.

The reference (``reference_schedule``) is written here from the rules of ``docs/architecture.md``
alone: a plain loop over every nanosecond that decides, then executes one nanosecond on every
core. It shares no code with the kernel (which decides only at events)."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from simparc.config import ConfigError

from .conftest import model, simulate

# ---------------------------------------------------------------------------- helpers


def _yaml(tasks, scheduler, cores, duration, cs=0, migration=0):
    """tasks: dicts with name, c, t and optional d, offset, priority, affinity (ns)."""
    lines = [
        f"duration: {duration} ns",
        "cpus:",
        f"  - {{name: mc, scheduler: {scheduler}, cores: {cores}, context_switch: {cs} ns, migration: {migration} ns}}",
        "tasks:",
    ]
    for t in tasks:
        extra = ""
        if t.get("d") is not None:
            extra += f", deadline: {t['d']} ns"
        if t.get("offset"):
            extra += f", offset: {t['offset']} ns"
        if t.get("priority") is not None:
            extra += f", priority: {t['priority']}"
        if t.get("affinity") is not None:
            extra += f", affinity: {list(t['affinity'])}"
        lines.append(f"  - {{name: {t['name']}, cpu: mc, period: {t['t']} ns, wcet: {t['c']} ns{extra}}}")
    return "\n".join(lines) + "\n"


def _jobs(r):
    """{(task, job): (start, finish, core)} (finish -1: unfinished)."""
    names = r.task_names
    j = r.jobs
    return {(names[t], k): (s, f, c) for t, k, s, f, c in zip(*(j[x].tolist() for x in ("task", "job", "start", "finish", "core")))}


def _missed(r, task):
    j = r.task_jobs(task)
    return [int(k) for k, fl in zip(j["job"], j["flags"]) if fl & 1]


# ---------------------------------------------------------------------------- Dhall's effect

# two light tasks (C=2, T=20) and a heavy one (C=21, T=22): U = 0.1 + 0.1 + 0.955 = 1.155 < 2
DHALL = [dict(name="l0", c=2, t=20), dict(name="l1", c=2, t=20), dict(name="h", c=21, t=22)]


def test_dhall_effect_global_edf_misses_what_a_partition_schedules():
    # by hand: at 0 the light jobs (deadline 20) take both cores; the heavy job (deadline 22)
    # starts at 2 and needs 21: it finishes at 23 > 22
    r = simulate(_yaml(DHALL, "global_edf", 2, 40, migration=1))
    got = _jobs(r)
    assert got[("l0", 0)] == (0, 2, 0) and got[("l1", 0)] == (0, 2, 1)
    assert got[("h", 0)] == (2, 23, 0)
    assert _missed(r, "h") == [0]
    # at 20 l0#1 takes the idle core 1 (core 0 runs h, deadline 22 < 40); l1#1 waits for it
    assert got[("l0", 1)] == (20, 22, 1) and got[("l1", 1)] == (22, 24, 1)
    # h#1 (released 22) starts when h#0 ends on core 0: same core, no migration; unfinished
    assert got[("h", 1)] == (23, -1, 0)
    # partitioned (h alone on one cpu, the light tasks on the other) nothing misses
    part = simulate(
        """
        duration: 440 ns
        cpus: [{name: a, scheduler: edf}, {name: b, scheduler: edf}]
        tasks:
          - {name: l0, cpu: a, period: 20 ns, wcet: 2 ns}
          - {name: l1, cpu: a, period: 20 ns, wcet: 2 ns}
          - {name: h, cpu: b, period: 22 ns, wcet: 21 ns}
        """
    )
    assert sum(part.summary["tasks"][t]["deadline_misses"] for t in ("l0", "l1", "h")) == 0


def test_edzl_schedule_by_hand():
    # the Dhall set under EDZL with migration 1 ns:
    # t=0: l0 -> core 0, l1 -> core 1 (key order, lowest idle core); h waits (laxity 22-21 = 1)
    # t=1: h's laxity is 0: promoted, it preempts the worst running job (l1, later in
    #      declaration order) on core 1: l1 ran 1 of 2
    # t=2: l0 ends on core 0; l1 resumes there: migration 1 -> 1 + 1 left, ends at 4
    # t=20: l0#1 -> idle core 0; l1#1 waits (h#0 still runs on core 1, top priority)
    # t=22: h#0 and l0#1 end; l1#1 -> core 0 (22..24), h#1 (laxity 44-22-21 = 1) -> core 1
    r = simulate(_yaml(DHALL, "edzl", 2, 40, migration=1))
    assert _jobs(r) == {
        ("l0", 0): (0, 2, 0),
        ("l1", 0): (0, 4, 0),
        ("h", 0): (1, 22, 1),
        ("l0", 1): (20, 22, 0),
        ("l1", 1): (22, 24, 0),
        ("h", 1): (22, -1, 1),
    }
    assert sum(r.summary["tasks"][t]["deadline_misses"] for t in ("l0", "l1", "h")) == 0
    c = r.summary["cpus"]["mc"]
    assert c["migrations"] == 1 and c["preemptions"] == 1


def test_global_fixed_priority_schedule_by_hand_with_costs():
    # 2 cores, context switch 1, migration 2; priorities hi 1, mid 2, lo 3
    # t=0: mid -> core 0 (5 + 1 cs: ends 6), lo -> core 1 (8 + 1: ends 9)
    # t=2: hi released: preempts the worst running job, lo on core 1 (7 left); hi 3 + 1: ends 6
    # t=6: mid and hi end; lo resumes on the lowest free core, 0: 7 + cs 1 + migration 2 = 10,
    #      ends 16
    # t=12: hi#1 -> idle core 1 (3 + 1: ends 16)
    tasks = [
        dict(name="hi", c=3, t=10, offset=2, priority=1),
        dict(name="mid", c=5, t=20, priority=2),
        dict(name="lo", c=8, t=20, priority=3),
    ]
    r = simulate(_yaml(tasks, "global_fixed_priority", 2, 20, cs=1, migration=2))
    assert _jobs(r) == {("mid", 0): (0, 6, 0), ("lo", 0): (0, 16, 0), ("hi", 0): (2, 6, 1), ("hi", 1): (12, 16, 1)}
    c = r.summary["cpus"]["mc"]
    assert (c["migrations"], c["preemptions"], c["context_switches"]) == (1, 1, 5)
    # the same with lo bound to core 1: at 6 it resumes on core 1 (cs 1, no migration): 7 + 1
    # ends 14; hi#1 at 12 takes the idle core 0
    tasks[2]["affinity"] = [1]
    r = simulate(_yaml(tasks, "global_fixed_priority", 2, 20, cs=1, migration=2))
    assert _jobs(r) == {("mid", 0): (0, 6, 0), ("lo", 0): (0, 14, 1), ("hi", 0): (2, 6, 1), ("hi", 1): (12, 16, 0)}
    assert r.summary["cpus"]["mc"]["migrations"] == 0


def test_affinity_a_job_waits_for_its_core_while_another_is_idle():
    tasks = [dict(name="a", c=3, t=10, priority=1, affinity=[0]), dict(name="b", c=2, t=10, priority=2, affinity=[0])]
    r = simulate(_yaml(tasks, "global_fixed_priority", 2, 10))
    assert _jobs(r) == {("a", 0): (0, 3, 0), ("b", 0): (3, 5, 0)}
    assert r.summary["cpus"]["mc"]["utilization"] == pytest.approx(0.5)


def test_migration_cost_charged_exactly_once_per_move():
    # global EDF, 2 cores, migration 5: x (C=10) runs on core 0 from 0; at 2 two tighter jobs
    # arrive: y1 -> idle core 1, y2 preempts x (8 left) on core 0; y1 ends at 5, x resumes on core
    # 1: 8 + 5 = 13, ends at 18; y2 ends at 6
    tasks = [
        dict(name="x", c=10, t=100, d=100),
        dict(name="y1", c=3, t=100, d=10, offset=2),
        dict(name="y2", c=4, t=100, d=11, offset=2),
    ]
    r = simulate(_yaml(tasks, "global_edf", 2, 100, migration=5))
    assert _jobs(r) == {("x", 0): (0, 18, 1), ("y1", 0): (2, 5, 1), ("y2", 0): (2, 6, 0)}
    assert r.summary["cpus"]["mc"]["migrations"] == 1
    segs = r.segments
    xs = [(s, e, c) for o, s, e, c in zip(*(segs[k].tolist() for k in ("owner", "start", "end", "core"))) if o == 0]
    assert xs == [(0, 2, 0), (5, 18, 1)]


def test_one_core_global_edf_is_edf():
    tasks = [dict(name=f"t{i}", c=c, t=t) for i, (c, t) in enumerate([(2, 7), (3, 11), (4, 13)])]
    g = simulate(_yaml(tasks, "global_edf", 1, 1001, cs=1))
    text = (
        _yaml(tasks, "global_edf", 1, 1001, cs=1)
        .replace("scheduler: global_edf, cores: 1, ", "scheduler: edf, ")
        .replace(", migration: 0 ns", "")
    )
    u = simulate(text)
    for c in ("task", "job", "start", "finish", "flags"):
        assert g.jobs[c].tolist() == u.jobs[c].tolist()


def test_jobs_csv_trace_and_gantt_have_one_row_per_core(tmp_path):
    from simparc.output.files import write_jobs_csv
    from simparc.output.plots import gantt
    from simparc.output.trace import chrome_trace

    r = simulate(_yaml(DHALL, "edzl", 2, 40, migration=1))
    write_jobs_csv(r, tmp_path / "jobs.csv")
    rows = (tmp_path / "jobs.csv").read_text().splitlines()
    assert rows[0].endswith(",core")
    assert rows[1:4] == [
        "l0,0,mc,0.000000000,0.000000000,0.000000002,0.000000002,0.000000020,0,0,0,0",
        "l1,0,mc,0.000000000,0.000000000,0.000000004,0.000000004,0.000000020,0,0,0,0",
        "h,0,mc,0.000000000,0.000000001,0.000000022,0.000000022,0.000000022,0,0,0,1",
    ]
    doc = chrome_trace(r)
    names = {e["tid"]: e["args"]["name"] for e in doc["traceEvents"] if e["ph"] == "M" and e["pid"] == 1 and "tid" in e}
    assert names == {0: "mc core 0", 1: "mc core 1", 2: "mc ISRs"}
    h0 = [e for e in doc["traceEvents"] if e["ph"] == "X" and e["name"] == "h"]
    assert {e["tid"] for e in h0} == {1}
    gantt(r, tmp_path / "g.png", (0, 40))
    assert (tmp_path / "g.png").read_bytes()[:4] == b"\x89PNG"


# ---------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    ("snippet", "where", "needle"),
    [
        ("scheduler: fixed_priority, cores: 2", "cpus.mc.cores", "applies to"),
        ("scheduler: edf, migration: 1 ns", "cpus.mc.migration", "applies to"),
        ("scheduler: global_edf, cores: 0", "cpus.mc.cores", ""),
    ],
)
def test_options_belong_to_their_schedulers(snippet, where, needle):
    with pytest.raises(ConfigError) as e:
        model(f"duration: 1 ms\ncpus: [{{name: mc, {snippet}}}]\ntasks: [{{name: a, cpu: mc, period: 1 ms, wcet: 1 us}}]\n")
    assert where in str(e.value) and needle in str(e.value)


def test_affinity_checked_and_interrupts_refused():
    base = "duration: 1 ms\ncpus: [{name: mc, scheduler: global_edf, cores: 2}]\n"
    with pytest.raises(ConfigError, match=r"tasks.a.affinity.*core 2 does not exist"):
        model(base + "tasks: [{name: a, cpu: mc, period: 1 ms, wcet: 1 us, affinity: [0, 2]}]\n")
    with pytest.raises(ConfigError, match=r"affinity.*applies to"):
        model("duration: 1 ms\ncpus: [{name: c, scheduler: edf}]\ntasks: [{name: a, cpu: c, period: 1 ms, wcet: 1 us, affinity: [0]}]\n")
    with pytest.raises(ConfigError, match="interrupts on a global cpu are not supported"):
        model(
            base + "interrupts: [{name: q, cpu: mc, period: 1 ms, handler: 1 us, priority: 1}]\n"
            "tasks: [{name: a, cpu: mc, period: 1 ms, wcet: 1 us}]\n"
        )


def test_analysis_of_global_schedulers():
    from simparc.analysis import analyze, compare

    for s in ("global_fixed_priority", "edzl"):
        b = analyze(model(_yaml(DHALL, s, 2, 40))).get("task", "h")
        assert b.bound is None and "no analysis for global scheduling" in b.note
    # GFB on 2 cores: densities 0.1 + 0.1 + 21/22 = 1.155 > 2 - 21/22 = 1.045: fails (and the
    # simulation misses indeed)
    b = analyze(model(_yaml(DHALL, "global_edf", 2, 40))).get("task", "h")
    assert b.bound is None and "GFB density test fails" in b.note
    # 0.2 + 0.3 + 0.4 = 0.9 <= 2 - 0.4 = 1.6: schedulable, bounds = deadlines (10)
    light = [dict(name="a", c=2, t=10), dict(name="b", c=3, t=10), dict(name="c", c=4, t=10)]
    text = _yaml(light, "global_edf", 2, 1000)
    rep = compare(analyze(model(text)), simulate(text))
    assert [rep.get("task", n).bound for n in "abc"] == [10, 10, 10]
    assert not rep.violations and all(rep.get("task", n).status == "ok" for n in "abc")
    b = analyze(model(_yaml(light, "global_edf", 2, 1000, cs=1))).get("task", "a")
    assert b.bound is None and "context switch" in b.note


# ---------------------------------------------------------------------------- reference


def reference_schedule(tasks, scheduler, cores, duration, cs, migration):
    """The rules of docs/architecture.md, one nanosecond at a time. Returns
    {(task, job): (start, finish, core)}, finish -1 if unfinished, core -1 if it never ran."""
    jobs = []  # dicts
    last_on_core = [None] * cores
    on_core = [None] * cores
    # deadline monotonic ranks when no priority is given (deadline, period, declaration order)
    if all(t.get("priority") is None for t in tasks):
        order = sorted(range(len(tasks)), key=lambda i: (tasks[i].get("d") or tasks[i]["t"], tasks[i]["t"], i))
        rank = {tasks[i]["name"]: r for r, i in enumerate(order)}
    else:
        rank = {t["name"]: t["priority"] for t in tasks}

    def key(j):
        first = rank[j["task"]] if scheduler == "global_fixed_priority" else j["deadline"]
        base = (first, j["release"], j["order"], j["k"])
        return (-1, *base) if j["zl"] else base

    def choose(live):
        taken = {}
        for j in sorted(live, key=key):
            if len(taken) == cores:
                break
            if j["core"] >= 0 and j["core"] not in taken:
                taken[j["core"]] = j
                continue
            free = [c for c in sorted(j["aff"]) if c not in taken]
            if not free:
                continue
            idle = [c for c in free if on_core[c] is None]
            c = idle[0] if idle else max(free, key=lambda c: key(on_core[c]))
            taken[c] = j
        return taken

    def promote(live, taken, now):
        changed = False
        if scheduler != "edzl":
            return False
        chosen = {id(j) for j in taken.values()}
        for j in live:
            if id(j) not in chosen and not j["zl"] and j["deadline"] - j["left"] <= now:
                j["zl"] = True
                changed = True
        return changed

    for now in range(duration + 1):
        # releases (nothing at or after the duration)
        if now < duration:
            for i, t in enumerate(tasks):
                off = t.get("offset", 0)
                if now >= off and (now - off) % t["t"] == 0:
                    k = (now - off) // t["t"]
                    jobs.append(
                        dict(
                            task=t["name"],
                            order=i,
                            k=k,
                            release=now,
                            deadline=now + (t.get("d") or t["t"]),
                            left=t["c"],
                            start=-1,
                            finish=-1,
                            core=-1,
                            last=-1,
                            zl=False,
                            aff=t.get("affinity") or list(range(cores)),
                        )
                    )
        live = [j for j in jobs if j["finish"] < 0]

        promote(live, {c: j for c, j in enumerate(on_core) if j is not None}, now)
        taken = choose(live)
        while promote(live, taken, now):
            taken = choose(live)
        for c in range(cores):
            if on_core[c] is not None and taken.get(c) is not on_core[c]:
                on_core[c]["core"] = -1
                on_core[c] = None
        for c, j in taken.items():
            if on_core[c] is j:
                continue
            if j["start"] < 0:
                j["start"] = now
            if last_on_core[c] is not j:
                j["left"] += cs
                last_on_core[c] = j
            if j["last"] >= 0 and j["last"] != c:
                j["left"] += migration
            j["last"] = c
            j["core"] = c
            on_core[c] = j
        if now == duration:
            break
        for c in range(cores):
            j = on_core[c]
            if j is not None:
                j["left"] -= 1
                if j["left"] == 0:
                    j["finish"] = now + 1
                    j["core"] = -1
                    on_core[c] = None
    return {(j["task"], j["k"]): (j["start"], j["finish"], j["last"]) for j in jobs}


@st.composite
def _case(draw):
    cores = draw(st.integers(1, 3))
    n = draw(st.integers(1, 5))
    scheduler = draw(st.sampled_from(["global_fixed_priority", "global_edf", "edzl"]))
    with_prio = scheduler == "global_fixed_priority" and draw(st.booleans())
    tasks = []
    for i in range(n):
        t = draw(st.integers(4, 30))
        c = draw(st.integers(1, t))
        d = draw(st.one_of(st.none(), st.integers(c, t)))
        aff = draw(st.one_of(st.none(), st.lists(st.integers(0, cores - 1), min_size=1, max_size=cores, unique=True)))
        tasks.append(
            dict(
                name=f"t{i}",
                c=c,
                t=t,
                d=d,
                offset=draw(st.integers(0, 8)),
                priority=draw(st.integers(1, 3)) if with_prio else None,
                affinity=aff,
            )
        )
    return tasks, scheduler, cores, draw(st.integers(0, 2)), draw(st.integers(0, 3))


def _compare(case, duration):
    tasks, scheduler, cores, cs, migration = case
    r = simulate(_yaml(tasks, scheduler, cores, duration, cs, migration))
    assert _jobs(r) == reference_schedule(tasks, scheduler, cores, duration, cs, migration)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_case())
def test_kernel_matches_the_reference_job_by_job(case):
    _compare(case, 150)


@pytest.mark.slow
@settings(max_examples=1500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_case())
def test_kernel_matches_the_reference_job_by_job_many(case):
    _compare(case, 400)


def test_the_overload_warning_counts_the_cores():
    from simparc.config import loads, warnings_for

    text = """
    duration: 20 ms
    cpus: [{name: c, scheduler: global_edf, cores: CORES}]
    tasks:
      - {name: a, cpu: c, wcet: 2 ms, period: 4 ms}
      - {name: b, cpu: c, wcet: 3 ms, period: 5 ms}
      - {name: d, cpu: c, wcet: 4 ms, period: 10 ms}
    """
    # utilisation 0.5 + 0.6 + 0.4 = 1.5: fine on 2 cores, an overload on 1
    import textwrap

    assert not [w for w in warnings_for(loads(textwrap.dedent(text.replace("CORES", "2")))) if "overloaded" in w]
    assert any("1.500 > 1 (overloaded)" in w for w in warnings_for(loads(textwrap.dedent(text.replace("CORES", "1")))))
