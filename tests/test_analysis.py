"""The analysis against the simulator on the same reference instant: critical-instant
constructions simulated (the worst simulated response equals the bound), bounds never exceeded
over random distributed systems with chains and cycles, the published CAN example, hand-computed
regression cases, and items the analysis cannot handle."""

from __future__ import annotations

import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from simparc.analysis import analyze
from simparc.analysis.rta import Interferer, Item, fifo_response, fp_response, tdma_supply_delay

from .conftest import MS, ROOT, US, cli, model, simulate


def _trace(j: int, t: int) -> list[int]:
    """Jitters of successive releases that pack the first ones at the critical instant: the
    first release late by J, then each as early as its period allows (J - kT, down to on time)."""
    out = [j]
    k = 1
    while j - k * t > 0:
        out.append(j - k * t)
        k += 1
    out.append(0)
    return out


def _jitter_yaml(j: int, t: int) -> str:
    if not j:
        return ""
    return f", jitter: {j} ns, jitter_trace: [{', '.join(f'{v} ns' for v in _trace(j, t))}]"


def _job_rows(r, name):
    jobs = r.task_jobs(name)
    done = jobs["finish"] >= 0
    return jobs["job"][done].tolist(), jobs["release"][done].tolist(), jobs["finish"][done].tolist()


def _msgs(r, name):
    i = [x.name for x in r.model.messages].index(name)
    mm = r.messages
    mask = (mm["message"] == i) & (mm["delivered"] >= 0)
    return mm["seq"][mask].tolist(), mm["sent"][mask].tolist(), mm["delivered"][mask].tolist()


# ---------------------------------------------------------------------------- the cases


def test_single_task_with_jitter_bound_from_the_actual_release():
    # C = 6, T = D = 10, J = 5 ms: from the actual release the worst case is the second job,
    # released on time 5 ms after a first job released late by J: 12 - 5 = 7 ms (schedulable).
    # From the nominal release: the first job, J + C = 11 ms.
    text = """
    duration: 100 ms
    cpus: [{name: c, scheduler: fixed_priority}]
    tasks:
      - {name: t, cpu: c, period: 10 ms, wcet: 6 ms, jitter: 5 ms, jitter_trace: [5 ms, 0 ms]}
    """
    b = analyze(model(text)).get("task", "t")
    assert (b.bound, b.bound_nominal, b.deadline) == (7 * MS, 11 * MS, 10 * MS)
    assert b.status == "ok"
    r = simulate(text)
    assert r.worst_response("t") == 7 * MS
    assert r.task_jobs("t")["release"].tolist()[:3] == [5 * MS, 10 * MS, 20 * MS]


def test_message_jitter_is_not_counted_twice():
    # a sender with 2 ms release jitter, alone on its CPU and on a 125 kbit/s CAN bus, 8 bytes:
    # 135 bits of 8 us = 1.08 ms. Its output jitter is R' - BCET = (1 + 2) - 1 = 2 ms, not
    # J + R' - BCET = 4 ms: 1.08 ms from the queuing, 3.08 ms from the nominal instant.
    text = """
    duration: 500 ms
    seed: 7
    cpus: [{name: a, scheduler: fixed_priority}, {name: b, scheduler: fixed_priority}]
    buses: [{name: can0, kind: can, bandwidth: 125 kbit/s}]
    tasks:
      - {name: p, cpu: a, period: 10 ms, wcet: 1 ms, jitter: 2 ms}
      - {name: q, cpu: b, period: 10 ms, wcet: 1 ms}
    messages:
      - {name: m, from: p, to: q, bus: can0, size: 8 B}
    """
    b = analyze(model(text)).get("message", "m")
    assert (b.bound, b.bound_nominal, b.jitter) == (1080 * US, 3080 * US, 2 * MS)
    _, sent, delivered = _msgs(simulate(text), "m")
    assert max(d - s for s, d in zip(sent, delivered)) == 1080 * US


LATE_LET = """
duration: 60 ms
cpus: [{name: A, scheduler: fixed_priority}, {name: B, scheduler: fixed_priority}]
buses: [{name: can0, kind: can, bandwidth: 500 kbit/s}]
tasks:
  - {name: h, cpu: A, period: 10 ms, wcet: 2 ms, priority: 1, jitter: 3 ms, jitter_trace: [0 ms, 3 ms]}
  - {name: s, cpu: A, period: 10 ms, deadline: 2 ms, wcet: 1 ms, priority: 2, io: let}
  - {name: r, cpu: B, trigger: m, wcet: 500 us, priority: 1}
  - {name: z, cpu: B, period: 50 ms, offset: 3270 us, wcet: 8600 us, priority: 2}
messages:
  - {name: m, from: s, to: r, bus: can0, size: 8 B}
"""


def test_a_late_let_job_sends_at_completion_and_its_message_inherits_the_lateness():
    """s writes at release + 2 ms, but a job delayed by h (R' = 3 ms) sends at its completion,
    1 ms later: m's jitter is max(J, R' - D) = 1 ms, so r is released up to 1 ms late and z's
    busy window is w = 8.6 + ceil((w + 1) / 10) * 0.5 = 9.6 ms, which the run reaches (the bound
    was 9.1 ms, below it)."""
    rep = analyze(model(LATE_LET))
    assert rep.get("task", "s").bound == 3 * MS and rep.get("message", "m").jitter == 1 * MS
    assert rep.get("task", "z").bound == 9600 * US
    r = simulate(LATE_LET)
    assert r.summary["tasks"]["z"]["response_time"]["max"] == pytest.approx(9.6e-3, abs=1e-12)


CYCLE = """
duration: 400 ms
seed: 5
cpus: [{name: c0, scheduler: fixed_priority}, {name: c1, scheduler: fixed_priority}]
buses: [{name: can0, kind: can, bandwidth: 500 kbit/s}]
tasks:
  - {name: a, cpu: c0, period: 10 ms, wcet: 2 ms, priority: 2}
  - {name: c, cpu: c0, trigger: m2, wcet: 1.5 ms, deadline: 10 ms, priority: 1}
  - {name: b, cpu: c1, trigger: m1, wcet: 1 ms, deadline: 10 ms}
messages:
  - {name: m1, from: a, to: b, bus: can0, size: 8 B}
  - {name: m2, from: b, to: c, bus: can0, size: 8 B}
"""


def test_cycle_through_the_bus_converges_from_zero_jitter():
    # a -> m1 -> b (other cpu) -> m2 -> c, which preempts a: c0 is loaded 35 %.
    # By hand, 8-byte frames of 270 us at 500 kbit/s, m1 before m2 (declaration order):
    #   a: 2 + 1.5 = 3.5 ms (c's jitter never reaches 10 - 3.5 ms), BCET 2 -> m1 jitter 1.5 ms
    #   m1: blocked by m2 (270 us - 1 ns) + 270 us = 539.999 us; from nominal + 1.5 ms
    #   b: jitter R'_m1 - L_min = 2039.999 - 270 = 1769.999 us; R = 1 ms, R' = 2769.999 us
    #   m2: jitter 1769.999 us; R = m1 + own = 540 us, R' = 2309.999 us
    #   c: jitter 2309.999 - 270 = 2039.999 us; R = 1.5 ms, R' = 3539.999 us
    rep = analyze(model(CYCLE))
    assert rep.converged and 2 <= rep.iterations <= 10
    want = {
        ("task", "a"): (3500 * US, 3500 * US, 0),
        ("message", "m1"): (539999, 2039999, 1500 * US),
        ("task", "b"): (1 * MS, 2769999, 1769999),
        ("message", "m2"): (540 * US, 2309999, 1769999),
        ("task", "c"): (1500 * US, 3539999, 2039999),
    }
    for (kind, name), v in want.items():
        b = rep.get(kind, name)
        assert (b.bound, b.bound_nominal, b.jitter) == v, name
    assert rep.resources["c0"]["utilization"] == pytest.approx(0.35)
    r = simulate(CYCLE)
    for kind, name in want:
        if kind == "task":
            assert r.worst_response(name) <= rep.get(kind, name).bound


# ---------------------------------------------------------------------------- Davis et al. 2007


def test_davis_2007_can_example_shipped_file():
    m = model((ROOT / "architecture/timing/can_davis2007.yaml").read_text())
    rep = analyze(m)
    # 1 ns discrete time: a lower-priority frame that started 1 ns before blocks 1 ms - 1 ns
    assert rep.get("message", "A").bound == 2 * MS - 1
    assert rep.get("message", "B").bound == 3 * MS - 1
    c = rep.get("message", "C")
    assert c.bound == 3500 * US and c.status == "unschedulable"  # deadline 3.25 ms
    r = simulate((ROOT / "architecture/timing/can_davis2007.yaml").read_text())
    _seq, sent, delivered = _msgs(r, "C")
    lat = [d - s for s, d in zip(sent, delivered)]
    # Tindell's original analysis looks at the first instance only: 3 ms
    assert lat[0] == 3 * MS and lat[1] == 3500 * US == max(lat)
    p = cli("analyze", str(ROOT / "architecture/timing/can_davis2007.yaml"), "--json")
    assert p.returncode == 0, p.stderr
    doc = json.loads(p.stdout)
    row = next(b for b in doc["bounds"] if b["name"] == "C")
    assert (row["bound_ns"], row["bound_nominal_ns"], row["simulated_ns"], row["status"]) == (
        3500 * US,
        3500 * US,
        3500 * US,
        "unschedulable",
    )


# ---------------------------------------------------------------------------- critical instants

PERIODS_MS = [4, 5, 6, 8, 10, 12, 15, 20]


@st.composite
def jittered_sets(draw, max_tasks=4, max_jitter_pct=150):
    n = draw(st.integers(1, max_tasks))
    ts = sorted(draw(st.lists(st.sampled_from(PERIODS_MS), min_size=n, max_size=n)))
    out = []
    for t in ts:
        c = draw(st.integers(1, max(1, t * 900 // (n + 1)))) * US
        j = draw(st.integers(0, t * 10 * max_jitter_pct)) * 100 * US // 1000  # up to 1.5 T, 0.1 us steps
        out.append((c, t * MS, draw(st.sampled_from([0, j, j // 3]))))
    return out


def _cpu_text(tasks: list[tuple[int, int, int, int]], scheduler: str, duration: int, isr: tuple[int, int, int] | None = None) -> str:
    """tasks: (name index, C, T, J, offset); priorities by name index."""
    lines = [f"duration: {duration} ns", f"cpus: [{{name: c, scheduler: {scheduler}}}]"]
    if isr is not None:
        h, p, off = isr
        lines.append(f"interrupts: [{{name: tick, cpu: c, handler: {h} ns, period: {p} ns, offset: {off} ns}}]")
    lines.append("tasks:")
    for i, c, t, j, off in tasks:
        lines.append(f"  - {{name: t{i}, cpu: c, period: {t} ns, wcet: {c} ns, priority: {i}, offset: {off} ns{_jitter_yaml(j, t)}}}")
    return "\n".join(lines) + "\n"


def _check_critical_cpu(ts, scheduler, isr=None):
    """For each task of ``ts``: the bound on the whole set, then the critical-instant pattern
    simulated: every higher-priority task (and the analysed one) released first at X, late by its
    whole jitter, then as early as allowed; ISRs at X; for non-preemptive scheduling the longest
    lower-priority job starts at X - 1 ns. Worst simulated response == bound, and the worst
    response from the nominal release == the nominal bound."""
    full = _cpu_text([(i, c, t, j, 0) for i, (c, t, j) in enumerate(ts)], scheduler, 10 * MS, None if isr is None else (isr[0], isr[1], 0))
    rep = analyze(model(full))
    x = max(j for _, _, j in ts) + 1 * MS
    checked = 0
    for i in range(len(ts)):
        b = rep.get("task", f"t{i}")
        if b.bound is None:
            continue
        _c, t, j = ts[i]
        rows = [(k, *ts[k], x - ts[k][2]) for k in range(i + 1)]
        lp = [(ts[k][0], k) for k in range(i + 1, len(ts))]
        if scheduler == "fixed_priority_np" and lp:
            cl, k = max(lp)
            rows.append((k, cl, ts[k][1], 0, x - 1))
        dur = x + 3 * b.bound_nominal + 3 * max(tt for _, tt, _ in ts)
        r = simulate(_cpu_text(rows, scheduler, dur, None if isr is None else (isr[0], isr[1], x)))
        jobs, _, finish = _job_rows(r, f"t{i}")
        rel = r.task_jobs(f"t{i}")["release"][r.task_jobs(f"t{i}")["finish"] >= 0].tolist()
        assert max(f - s for f, s in zip(finish, rel)) == b.bound, (i, ts)
        assert max(f - (x - j + k * t) for k, f in zip(jobs, finish)) == b.bound_nominal, (i, ts)
        checked += 1
    return checked


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(jittered_sets(), st.booleans())
def test_critical_instant_fixed_priority_preemptive_equals_bound(ts, with_isr):
    _check_critical_cpu(ts, "fixed_priority", (20 * US, 3 * MS) if with_isr else None)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(jittered_sets())
def test_critical_instant_fixed_priority_non_preemptive_equals_bound(ts):
    _check_critical_cpu(ts, "fixed_priority_np")


@pytest.mark.slow
@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(jittered_sets(5), st.sampled_from(["fixed_priority", "fixed_priority_np"]))
def test_critical_instant_cpu_many(ts, scheduler):
    _check_critical_cpu(ts, scheduler)


def _can_text(msgs, duration, offsets, jitters, keep, rate="500 kbit/s"):
    """One sender per message on its own cpu (1 us of work), a receiver; message i has
    priority i. ``offsets``/``jitters`` per kept message."""
    cpus = [f"  - {{name: s{i}, scheduler: fixed_priority}}" for i in keep] + ["  - {name: rx, scheduler: fixed_priority}"]
    tasks, messages = [], []
    for i in keep:
        t, size = msgs[i][0], msgs[i][1]
        tasks.append(f"  - {{name: p{i}, cpu: s{i}, period: {t} ns, wcet: 1 us, offset: {offsets[i]} ns{jitters[i]}}}")
        messages.append(f"  - {{name: m{i}, from: p{i}, to: q, bus: can0, size: {size} B, priority: {i}}}")
    tasks.append("  - {name: q, cpu: rx, period: 10 ms, wcet: 1 us}")
    return (
        f"duration: {duration} ns\ncpus:\n"
        + "\n".join(cpus)
        + f"\nbuses: [{{name: can0, kind: can, bandwidth: {rate}}}]\ntasks:\n"
        + "\n".join(tasks)
        + "\nmessages:\n"
        + "\n".join(messages)
        + "\n"
    )


@st.composite
def can_sets(draw, max_msgs=4):
    n = draw(st.integers(1, max_msgs))
    out = []
    for _ in range(n):
        t = draw(st.sampled_from([5, 10, 20, 25])) * MS
        size = draw(st.integers(1, 20))  # up to three frames
        j = draw(st.sampled_from([0, draw(st.integers(0, t // 2 // US)) * US]))
        out.append((t, size, j))
    return out


def _check_critical_can(msgs):
    n = len(msgs)
    text = _can_text(
        msgs, 10 * MS, {i: 0 for i in range(n)}, {i: f", jitter: {msgs[i][2]} ns" if msgs[i][2] else "" for i in range(n)}, range(n)
    )
    rep = analyze(model(text))
    x = max(j for _, _, j in msgs) + 2 * MS
    for i in range(n):
        b = rep.get("message", f"m{i}")
        if b.bound is None:
            continue
        keep = list(range(i + 1))
        offsets = {k: x - msgs[k][2] - 1 * US for k in keep}  # queued at X after 1 us of work
        jit = {k: _jitter_yaml(msgs[k][2], msgs[k][0]) for k in keep}
        lp = [i + 1 + k for k in range(n - i - 1)]
        if lp:
            # the longest lower-priority frame: its first frame holds min(size, 8) bytes
            longest = max(lp, key=lambda k: min(msgs[k][1], 8))
            keep.append(longest)
            offsets[longest] = x - 1 - 1 * US
            jit[longest] = ""
        dur = x + 3 * b.bound_nominal + 3 * max(t for t, _, _ in msgs)
        r = simulate(_can_text(msgs, dur, offsets, jit, keep))
        seq, sent, delivered = _msgs(r, f"m{i}")
        assert max(d - s for s, d in zip(sent, delivered)) == b.bound, (i, msgs)
        t, _, _j = msgs[i]
        # nominal queuing instant: the sender's nominal release + its 1 us of work
        assert max(d - (offsets[i] + k * t + 1 * US) for k, d in zip(seq, delivered)) == b.bound_nominal, (i, msgs)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(can_sets())
def test_critical_instant_can_equals_bound(msgs):
    _check_critical_can(msgs)


@pytest.mark.slow
@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(can_sets(6))
def test_critical_instant_can_many(msgs):
    _check_critical_can(msgs)


# ---------------------------------------------------------------------------- newly covered kinds

TWO = """
duration: DUR
seed: SEED
cpus:
  - {name: a, scheduler: fixed_priority}
  - {name: b, scheduler: fixed_priority}
"""


def test_fifo_bus_hand_example():
    # one task sends three messages at once (in declaration order) on a FIFO bus of 1 Mbit/s:
    # 100, 200, 300 us. Every message may find the other two ahead (ties broken against it):
    # bound 600 us for each; the last one queued reaches it.
    text = (
        TWO.replace("DUR", "50 ms").replace("SEED", "1")
        + """
buses: [{name: s, kind: shared, arbitration: fifo, bandwidth: 1 Mbit/s}]
tasks:
  - {name: p, cpu: a, period: 10 ms, wcet: 1 ms}
  - {name: q, cpu: b, period: 10 ms, wcet: 1 ms}
messages:
  - {name: x, from: p, to: q, bus: s, size: 100 bit}
  - {name: y, from: p, to: q, bus: s, size: 200 bit}
  - {name: z, from: p, to: q, bus: s, size: 300 bit}
"""
    )
    rep = analyze(model(text))
    assert [rep.get("message", n).bound for n in "xyz"] == [600 * US] * 3
    _, sent, delivered = _msgs(simulate(text), "z")
    assert max(d - s for s, d in zip(sent, delivered)) == 600 * US


def test_fifo_kernel_with_jitter_by_hand():
    # own 1 ns every 10 ns; another stream of 2 every 10 with jitter 5: the other may arrive at
    # 0 and again at 5; the analysed message queued at 5 waits 2 + 2 + 1 - 5... at 0: 2 + 1 = 3
    r = fifo_response(Item(1, 10), [Interferer(2, 10, 5)], 10**6)
    assert r.actual == 3
    # with jitter 15 the other has two arrivals packed at 0: 2 + 2 + 1 = 5
    assert fifo_response(Item(1, 10), [Interferer(2, 10, 15)], 10**6).actual == 5


def test_tdma_bound_waits_for_the_owner_slot():
    # slots a 1 ms, b 1 ms; a 100 us frame from b. Worst case: queued just too late to fit in
    # b's slot (1.9 ms + 1 ns), sent in the next one at 3 ms: 3.1 - 1.9 ms - 1 ns.
    assert tdma_supply_delay(100 * US, [(1 * MS, 2 * MS)], 2 * MS, 100 * US) == 1200 * US - 1
    base = TWO.replace("DUR", "200 ms").replace("SEED", "2") + (
        "buses:\n  - {name: tt, kind: tdma, bandwidth: 10 Mbit/s, slots: [{owner: a, length: 1 ms}, {owner: b, length: 1 ms}]}\n"
        "tasks:\n  - {name: p, cpu: b, period: 2 ms, offset: OFF, wcet: 100 us}\n  - {name: q, cpu: a, period: 10 ms, wcet: 1 ms}\n"
        "messages:\n  - {name: m, from: p, to: q, bus: tt, size: 125 B}\n"
    )
    rep = analyze(model(base.replace("OFF", "0 ns")))
    assert rep.get("message", "m").bound == 1200 * US - 1
    # the sender finishes 1.9 ms + 1 ns into the cycle: every message waits the worst case
    r = simulate(base.replace("OFF", f"{1800 * US + 1} ns"))
    _, sent, delivered = _msgs(r, "m")
    assert max(d - s for s, d in zip(sent, delivered)) == 1200 * US - 1


def test_switched_two_hops_hand_example():
    # two 1000-bit messages from different cpus to b at 100 Mbit/s: 10 + 2 us per frame per hop.
    # m: uplink 12 us (alone), +0.5 +3 us, output port behind n at worst (24 us), +0.5 us: 40 us
    text = (
        TWO.replace("DUR", "50 ms").replace("SEED", "1")
        + """
buses: [{name: eth, kind: switched, bandwidth: 100 Mbit/s, overhead: 2 us, propagation: 500 ns, switch_delay: 3 us}]
tasks:
  - {name: p, cpu: a, period: 10 ms, wcet: 1 ms}
  - {name: p2, cpu: b, period: 10 ms, wcet: 1 ms}
  - {name: q, cpu: b, period: 10 ms, wcet: 1 ms}
messages:
  - {name: m, from: p, to: q, bus: eth, size: 125 B}
  - {name: n, from: p2, to: q, bus: eth, size: 125 B}
"""
    )
    rep = analyze(model(text))
    assert rep.get("message", "m").bound == 40 * US
    assert rep.get("message", "n").bound == 40 * US
    r = simulate(text)
    worst = max(max(d - s for s, d in zip(*_msgs(r, n)[1:])) for n in ("m", "n"))
    assert worst == 40 * US  # one of the two waits behind the other (test_buses)


def test_round_robin_hand_example():
    # quantum 2 ms, no context switch; a: 3 ms every 20, b: 1 ms every 20, released together.
    # a needs 2 slices: b takes at most min(1, 2 * 2) = 1 ms: R_a = 4 ms; b: a takes at most one
    # slice of 2 ms while b waits (min(3, 1 * 2)): R_b = 3 ms, the simulated order a, b, a.
    text = """
    duration: 100 ms
    cpus: [{name: c, scheduler: round_robin, quantum: 2 ms}]
    tasks:
      - {name: a, cpu: c, period: 20 ms, wcet: 3 ms}
      - {name: b, cpu: c, period: 20 ms, wcet: 1 ms}
    """
    rep = analyze(model(text))
    assert rep.get("task", "a").bound == 4 * MS and rep.get("task", "b").bound == 3 * MS
    r = simulate(text)
    assert r.worst_response("a") == 4 * MS and r.worst_response("b") == 3 * MS


def test_rta_kernel_nominal_is_at_most_actual_plus_jitter():
    r = fp_response(Item(6 * MS, 10 * MS, 5 * MS), [], 10**12)
    assert (r.actual, r.nominal, r.jobs) == (7 * MS, 11 * MS, 2)


# ---------------------------------------------------------------------------- never exceeded


@st.composite
def systems(draw):
    scheds = [draw(st.sampled_from(["fixed_priority", "fixed_priority_np", "edf", "round_robin"])) for _ in range(3)]
    bus_kind = draw(st.sampled_from(["can", "shared", "fifo", "tdma", "switched"]))
    seed = draw(st.integers(0, 2**16))
    cpus = []
    for i, s in enumerate(scheds):
        extra = ", quantum: 1 ms" if s == "round_robin" else ""
        cs = draw(st.sampled_from([0, 10]))
        cpus.append(f"  - {{name: c{i}, scheduler: {s}, context_switch: {cs} us{extra}}}")
    if bus_kind == "tdma":
        bus = "{name: net, kind: tdma, bandwidth: 1 Mbit/s, slots: [{owner: c0, length: 1 ms}, {owner: c1, length: 500 us}, {owner: c2, length: 1 ms}]}"
    elif bus_kind == "switched":
        bus = "{name: net, kind: switched, bandwidth: 1 Mbit/s, overhead: 5 us, propagation: 1 us, switch_delay: 4 us}"
    elif bus_kind == "fifo":
        bus = "{name: net, kind: shared, arbitration: fifo, bandwidth: 1 Mbit/s, frame_payload: 8 B, overhead: 10 us}"
    elif bus_kind == "shared":
        bus = "{name: net, kind: shared, bandwidth: 1 Mbit/s, frame_payload: 4 B}"
    else:
        bus = "{name: net, kind: can, bandwidth: 500 kbit/s}"
    tasks, msgs = [], []

    def exe(w):
        return f", execution_time: {{distribution: uniform, min: {max(1, w // 3)} us, max: {w} us}}"

    for i in range(3):
        for k in range(draw(st.integers(1, 2))):
            t = draw(st.sampled_from([5, 10, 20]))
            w = draw(st.integers(50, 1200))
            j = draw(st.integers(0, t * 500)) if draw(st.booleans()) else 0
            off = draw(st.integers(0, t * 1000))
            tasks.append(
                f"  - {{name: p{i}{k}, cpu: c{i}, period: {t} ms, wcet: {w} us, offset: {off} us, jitter: {j} us, deadline: {t} ms{exe(w)}}}"
            )
    # a chain through the bus and, sometimes, back (a cycle): p00 -> m1 -> r1 (c1) -> m2 -> r2 (c0)
    w1, w2 = draw(st.integers(50, 800)), draw(st.integers(50, 800))
    tasks.append(f"  - {{name: r1, cpu: c1, trigger: m1, wcet: {w1} us, deadline: 20 ms{exe(w1)}}}")
    msgs.append(f"  - {{name: m1, from: p00, to: r1, bus: net, size: {draw(st.integers(1, 16))} B}}")
    if draw(st.booleans()):
        tasks.append(f"  - {{name: r2, cpu: c0, trigger: m2, wcet: {w2} us, deadline: 20 ms{exe(w2)}}}")
        msgs.append(f"  - {{name: m2, from: r1, to: r2, bus: net, size: {draw(st.integers(1, 16))} B}}")
        tasks.append("  - {name: f2, cpu: c0, trigger: r2, wcet: 100 us, deadline: 20 ms}")
    msgs.append(f"  - {{name: m3, from: p10, to: p20, bus: net, size: {draw(st.integers(1, 16))} B}}")
    msgs.append("  - {name: m4, from: p20, to: p00, size: 4 B}")  # through the shared memory
    latency = draw(st.integers(0, 50))
    return (
        f"duration: 300 ms\nseed: {seed}\ncpus:\n"
        + "\n".join(cpus)
        + f"\nbuses:\n  - {bus}\nmemory:\n  - {{name: shm, cpus: [c0, c1, c2], latency: {latency} us}}\ntasks:\n"
        + "\n".join(tasks)
        + "\nmessages:\n"
        + "\n".join(msgs)
        + "\n"
    )


def _never_exceeded(text):
    from simparc.analysis import compare

    m = model(text)
    rep = compare(analyze(m), simulate(text))
    assert not rep.violations, [(b.name, b.bound, b.simulated) for b in rep.violations]
    for b in rep.bounds:
        assert b.bound is not None or b.note, b.name  # never a silent omission
    return rep


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(systems())
def test_random_distributed_systems_never_exceed_their_bounds(text):
    _never_exceeded(text)


@pytest.mark.slow
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(systems())
def test_random_distributed_systems_never_exceed_their_bounds_many(text):
    _never_exceeded(text)


# ---------------------------------------------------------------------------- bad input


def test_not_analysable_items_say_why_and_exit_zero(write):
    f = write(
        """
        duration: 50 ms
        cpus:
          - {name: c, scheduler: round_robin, quantum: 10 us, context_switch: 10 us}
          - {name: d, scheduler: fixed_priority}
        devices:
          - {name: s1, kind: sensor, period: 10 ms, irq: rx}
          - {name: s2, kind: sensor, period: 15 ms, irq: rx}
        interrupts:
          - {name: rx, cpu: d, handler: 10 us, activates: [h]}
        tasks:
          - {name: a, cpu: c, period: 10 ms, wcet: 1 ms}
          - {name: h, cpu: d, wcet: 100 us, deadline: 5 ms}
          - {name: g, cpu: d, period: 10 ms, wcet: 1 ms}
        """
    )
    p = cli("analyze", str(f), "--json")
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr
    rows = {b["name"]: b for b in json.loads(p.stdout)["bounds"]}
    assert rows["a"]["status"] == "not analysable" and "quantum" in rows["a"]["note"]
    assert rows["rx"]["status"] == "not analysable" and "several sources" in rows["rx"]["note"]
    assert rows["h"]["status"] == "not analysable" and "rx" in rows["h"]["note"]
    assert rows["g"]["status"] == "not analysable" and "rx" in rows["g"]["note"]
    p = cli("analyze", str(f))
    assert p.returncode == 0 and "not analysable" in p.stdout and "Traceback" not in p.stderr


def test_jitter_trace_is_validated(write):
    f = write(
        """
        duration: 50 ms
        cpus: [{name: c, scheduler: fixed_priority}]
        tasks:
          - {name: a, cpu: c, period: 10 ms, wcet: 1 ms, jitter: 1 ms, jitter_trace: [2 ms]}
        """
    )
    p = cli("validate", str(f))
    assert p.returncode == 2 and "jitter_trace" in p.stderr + p.stdout and "exceeds" in p.stderr + p.stdout


def test_isr_triggered_task_inherits_the_isr_response_minus_its_handler():
    # p (2 ms jitter, 1 ms of work) sends m through shared memory; m raises rx (100 us) on d,
    # which activates h. m's jitter: R'_p - BCET = 2 ms; rx: R = 100 us, R' = 2.1 ms; h's
    # jitter R'_rx - C_rx = 2 ms (not J + R' - C = 4 ms); h: 1 ms + one rx = 1.1 ms.
    text = """
    duration: 200 ms
    cpus: [{name: c, scheduler: fixed_priority}, {name: d, scheduler: fixed_priority}]
    memory: [{name: shm, cpus: [c, d]}]
    interrupts: [{name: rx, cpu: d, handler: 100 us, activates: [h]}]
    tasks:
      - {name: p, cpu: c, period: 10 ms, wcet: 1 ms, jitter: 2 ms}
      - {name: h, cpu: d, wcet: 1 ms, deadline: 10 ms}
    messages:
      - {name: m, from: p, to: h, irq: rx}
    """
    rep = analyze(model(text))
    rx, h = rep.get("interrupt", "rx"), rep.get("task", "h")
    assert (rx.bound, rx.bound_nominal, rx.jitter) == (100 * US, 2100 * US, 2 * MS)
    assert (h.bound, h.jitter) == (1100 * US, 2 * MS)
    assert simulate(text).worst_response("h") == 1 * MS


def test_overloaded_cycle_and_cycle_without_periodic_source_say_why():
    # the CYCLE system with c made heavy enough to overload c0 (2/10 + 9/10 > 1)
    rep = analyze(model(CYCLE.replace("wcet: 1.5 ms", "wcet: 9 ms")))
    a = rep.get("task", "a")
    assert a.bound is None and "overload" in a.note
    assert rep.get("message", "m1").bound is None and "'a'" in rep.get("message", "m1").note
    # two tasks that only trigger each other through messages: never activated
    rep = analyze(
        model(
            """
            duration: 10 ms
            cpus: [{name: c0, scheduler: fixed_priority}, {name: c1, scheduler: fixed_priority}]
            memory: [{name: shm, cpus: [c0, c1]}]
            tasks:
              - {name: x, cpu: c0, trigger: my, wcet: 1 ms, deadline: 10 ms}
              - {name: y, cpu: c1, trigger: mx, wcet: 1 ms, deadline: 10 ms}
            messages:
              - {name: mx, from: x, to: y}
              - {name: my, from: y, to: x}
            """
        )
    )
    assert "activation cycle without a periodic source" in rep.get("task", "x").note
    assert rep.converged


def test_a_timer_interrupt_also_raised_by_a_device_has_two_sources():
    """A timer ``period`` is one source among the others: with a sensor raising the same line,
    the ISR's arrivals are a merged stream (by hand t2 sees 2 x 50 us of ISR in its 1 ms, a
    response of 1.1 ms); the analysis must say it cannot bound it, never give 1.05 ms."""
    text = """
    duration: 200 ms
    cpus: [{name: c1, scheduler: fixed_priority}]
    devices: [{name: s1, kind: sensor, period: 10 ms, latency: 1 ms, irq: isr}]
    interrupts: [{name: isr, cpu: c1, handler: 50 us, period: 5 ms, activates: [t_isr]}]
    tasks:
      - {name: t_isr, cpu: c1, trigger: isr, wcet: 1 ms}
      - {name: t2, cpu: c1, period: 20 ms, wcet: 1 ms}
    """
    rep = analyze(model(text))
    isr = rep.get("interrupt", "isr")
    assert isr.bound is None and "several sources (its own period, sensor 's1')" in isr.note
    assert rep.get("task", "t2").bound is None
    r = simulate(text)
    assert int(r.response_times("t2").max()) == 1100 * US  # what a timer-only bound would have missed


# ---------------------------------------------------------------------------- review fixes


def test_utilisation_counts_items_that_are_not_analysable(write):
    """The footer's utilisation counts every item whose rate is known, so an overloaded CPU shows
    above 1. The CYCLE system of the review with a at 9.5 ms: its period 10 ms reaches c through
    a -> m1 -> b -> m2 -> c, so by hand
      cpu1: a 9.5/10 + c 1/10 = 1.050   (a itself is 'overload: utilisation 1.050 > 1')
      cpu2: bg 1/5 + b 1/10 = 0.300
      can: two 8-byte frames of 135 bits x 2 us = 270 us every 10 ms: 2 x 0.027 = 0.054
    Everything fed by a is not analysable: only bg is bounded."""
    text = """
    duration: 100 ms
    cpus: [{name: cpu1, scheduler: fixed_priority}, {name: cpu2, scheduler: fixed_priority}]
    buses: [{name: can, kind: can, bandwidth: 500 kbit/s}]
    tasks:
      - {name: a, cpu: cpu1, period: 10 ms, wcet: 9.5 ms, jitter: 1 ms, priority: 2}
      - {name: bg, cpu: cpu2, period: 5 ms, wcet: 1 ms, priority: 1}
      - {name: b, cpu: cpu2, trigger: m1, wcet: 1 ms, priority: 2}
      - {name: c, cpu: cpu1, trigger: m2, wcet: 1 ms, priority: 1}
    messages:
      - {name: m1, from: a, to: b, bus: can, size: 8 B, priority: 1}
      - {name: m2, from: b, to: c, bus: can, size: 8 B, priority: 2}
    """
    rep = analyze(model(text))
    assert "overload: utilisation 1.050" in rep.get("task", "a").note
    assert rep.resources["cpu1"]["utilization"] == pytest.approx(1.05)
    assert rep.resources["cpu2"]["utilization"] == pytest.approx(0.3)
    assert rep.resources["can"]["utilization"] == pytest.approx(0.054)
    assert all(not v["unknown_rate"] for v in rep.resources.values())
    assert [b.name for b in rep.bounds if b.bound is not None] == ["bg"]
    p = cli("analyze", str(write(text)))
    assert p.returncode == 0, p.stderr
    assert "cpu1: fixed_priority, utilisation 1.050" in p.stdout and "can: can, utilisation 0.054" in p.stdout
    assert "the jitters of the 1 bounded item(s) converged" in p.stdout


def test_utilisation_names_items_of_unknown_rate_and_nothing_bounded_is_said(write):
    # an ISR raised by two sensors has no single period: neither has the task it activates.
    # c1 counts 'other' only: 2/10 = 0.200, and names isr and t_isr; nothing on c1 is bounded.
    text = """
    duration: 50 ms
    cpus: [{name: c1, scheduler: fixed_priority}]
    devices:
      - {name: s1, kind: sensor, period: 10 ms, latency: 1 ms, irq: isr}
      - {name: s2, kind: sensor, period: 7 ms, latency: 1 ms, irq: isr}
    interrupts: [{name: isr, cpu: c1, handler: 50 us, activates: [t_isr]}]
    tasks:
      - {name: t_isr, cpu: c1, trigger: isr, wcet: 1 ms}
      - {name: other, cpu: c1, period: 10 ms, wcet: 2 ms}
    """
    rep = analyze(model(text))
    assert rep.resources["c1"]["utilization"] == pytest.approx(0.2)
    assert sorted(rep.resources["c1"]["unknown_rate"]) == ["isr", "t_isr"]
    p = cli("analyze", str(write(text)), "--json")
    assert json.loads(p.stdout)["bounded"] == 0
    p = cli("analyze", str(write(text)))
    assert "rate unknown" in p.stdout and "nothing could be bounded" in p.stdout
    assert "converged" not in p.stdout


def test_a_never_activated_interrupt_interferes_with_nothing():
    """isr2 has no period and no source: neither it nor what it activates (t2, then t3) ever
    runs, so p sees only isr. By hand, p: w = 1 ms + ceil(w / 5 ms) x 50 us = 1.05 ms; isr:
    50 us alone. c1's utilisation: 1/10 + 0.05/5 = 0.110, the never-activated items count 0."""
    text = """
    duration: 100 ms
    cpus: [{name: c1, scheduler: fixed_priority}]
    interrupts:
      - {name: isr, cpu: c1, handler: 50 us, period: 5 ms}
      - {name: isr2, cpu: c1, handler: 50 us, activates: [t2]}
    tasks:
      - {name: p, cpu: c1, period: 10 ms, wcet: 1 ms}
      - {name: t2, cpu: c1, trigger: isr2, wcet: 1 ms}
      - {name: t3, cpu: c1, trigger: t2, wcet: 1 ms}
    """
    rep = analyze(model(text))
    assert rep.get("task", "p").bound == 1050 * US
    assert rep.get("interrupt", "isr").bound == 50 * US
    isr2 = rep.get("interrupt", "isr2")
    assert isr2.bound is None and "never activated" in isr2.note
    assert all("never activated" in rep.get("task", n).note for n in ("t2", "t3"))
    assert rep.resources["c1"]["utilization"] == pytest.approx(0.11)
    assert rep.resources["c1"]["unknown_rate"] == []
    r = simulate(text)
    assert r.worst_response("p") <= 1050 * US


def test_notes_name_the_equal_priority_isr_and_the_edf_tasks_without_deadline():
    # isr_a (raised by two sensors: no single period) and isr_b share priority 0: isr_b's note
    # must not call isr_a more urgent. On the EDF cpu, e2 (triggered, no deadline) is named.
    text = """
    duration: 50 ms
    cpus: [{name: c1, scheduler: fixed_priority}, {name: c2, scheduler: edf}]
    devices:
      - {name: s1, kind: sensor, period: 10 ms, irq: isr_a}
      - {name: s2, kind: sensor, period: 7 ms, irq: isr_a}
    interrupts:
      - {name: isr_a, cpu: c1, handler: 50 us}
      - {name: isr_b, cpu: c1, handler: 50 us, period: 5 ms}
      - {name: isr_c, cpu: c1, handler: 50 us, period: 5 ms, priority: 1}
    tasks:
      - {name: e1, cpu: c2, period: 10 ms, wcet: 2 ms}
      - {name: e2, cpu: c2, trigger: e1, wcet: 1 ms}
      - {name: e3, cpu: c2, period: 20 ms, wcet: 1 ms}
    """
    rep = analyze(model(text))
    b, c = rep.get("interrupt", "isr_b").note, rep.get("interrupt", "isr_c").note
    assert "equal-priority interrupt 'isr_a'" in b and "more urgent" not in b
    assert "more urgent interrupt" in c
    for n in ("e1", "e2", "e3"):
        note = rep.get("task", n).note
        assert note.endswith("without one: e2"), note


def test_an_edf_set_that_fails_the_demand_test_says_so_on_each_task():
    # C/T/D = 1/4/3, 2/6/4, 3/8/6 ms. The demand h(L) = sum (floor((L + J - D) / T) + 1) C at
    # L = 7 ms is 2 + 2 + 3 = 7 ms <= 7 (and h(L) <= L at every other deadline up to the busy
    # period): schedulable. With 200 us of release jitter on t1, h(6.8 ms) = 2 + 2 + 3 = 7 ms > 6.8.
    # The test is a verdict on the set, not on a task: no task is called unschedulable
    text = """
    duration: 48 ms
    cpus: [{name: c, scheduler: edf}]
    tasks:
      - {name: t1, cpu: c, period: 4 ms, deadline: 3 ms, wcet: 1 ms, jitter: JITTER}
      - {name: t2, cpu: c, period: 6 ms, deadline: 4 ms, wcet: 2 ms}
      - {name: t3, cpu: c, period: 8 ms, deadline: 6 ms, wcet: 3 ms}
    """
    ok = analyze(model(text.replace("JITTER", "0 us")))
    assert [ok.get("task", n).status for n in ("t1", "t2", "t3")] == ["ok"] * 3
    bad = analyze(model(text.replace("JITTER", "200 us")))
    for n in ("t1", "t2", "t3"):
        b = bad.get("task", n)
        assert b.bound is None and b.status == "not analysable"
        assert b.note == (
            "the CPU's tasks fail the EDF demand test: in the worst case (releases as dense as the jitters allow, "
            "from one instant) some job misses its deadline; the test does not say which"
        )


def test_round_robin_counts_pending_jobs_and_tightens_the_busy_period_bound():
    """Quantum 1 ms; a: 3 ms every 10 (jitter 2), b: 2 every 10, c: 4 every 20. CPU busy period
    L = 14 ms (a, a, b, b, c: 6 + 4 + 4). Least fixed point, from R = C':
      a (3 dispatches, cap 3 ms per other job): b's jobs released in (r - R_b, r + w), c at most
      eta_c(L) = 1 job of min(4, 3); its next job at r + 8 (T - J) runs once w > 8:
      R_a = 3 + 2 x 2 + 3 + 3 = 13 ms (as before: a still reported unschedulable, D = 10).
      b (2 dispatches, cap 2 ms): with R_a = 13, a has (13 + w - 2 + 2) // 10 + 1 = 2 jobs of
      min(3, 2), c one of min(4, 2): R_b = 2 + 4 + 2 = 8 ms (the whole busy period gave 10).
      c (4 dispatches): 4 + 2 x 3 + 2 x 2 = 14 ms = L.
    A job-level reading of pyCPA's b_plus without carry-in would give a 3 + 2 + 3 = 8 ms; the
    second case below shows that it is not safe for a ready queue of jobs."""
    text = """
    duration: 1000 ms
    cpus: [{name: c1, scheduler: round_robin, quantum: 1 ms}]
    tasks:
      - {name: a, cpu: c1, period: 10 ms, wcet: 3 ms, jitter: 2 ms}
      - {name: b, cpu: c1, period: 10 ms, wcet: 2 ms}
      - {name: c, cpu: c1, period: 20 ms, wcet: 4 ms, deadline: 20 ms}
    """
    from simparc.analysis import compare

    rep = analyze(model(text))
    assert [rep.get("task", n).bound for n in "abc"] == [13 * MS, 8 * MS, 14 * MS]
    assert not compare(rep, simulate(text)).violations
    # t2 (1479 us every 5 ms) behind t0 (194 us, jitter 3790 us) and t1 (4479 us, jitter
    # 15441 us): without carry-in, 1479 + 2 x 194 + min(2000, 4479) = 3867 us, but this run
    # (seed 26564) reaches 3969.343 us: t0 jobs pending at t2's release count too.
    text = """
    duration: 400 ms
    seed: 26564
    cpus: [{name: c, scheduler: round_robin, quantum: 1000 us}]
    tasks:
      - {name: t0, cpu: c, period: 5 ms, wcet: 194 us, jitter: 3790 us, offset: 2297 us, deadline: 1000 ms}
      - {name: t1, cpu: c, period: 20 ms, wcet: 4479 us, jitter: 15441 us, offset: 11234 us, deadline: 1000 ms}
      - {name: t2, cpu: c, period: 5 ms, wcet: 1479 us, offset: 3381 us, deadline: 1000 ms}
    """
    rep = compare(analyze(model(text)), simulate(text))
    assert rep.get("task", "t2").simulated == 3969343
    assert not rep.violations


def test_level_utilisation_is_decided_and_shown_as_the_exact_sum() -> None:
    """The busy-window overload test and its message use a float sum of C/T, and the exact sum
    wherever the float could decide otherwise (near 1) or show other decimals (near a rounding
    boundary of the third): random loads built to sum exactly to such values."""
    import math
    import random
    from fractions import Fraction

    from simparc.policy.schedulers._analysis import above_one, shown

    rnd = random.Random(3)
    for trial in range(3000):
        load = [(rnd.randint(1, 10**6), rnd.randint(10**6, 10**9)) for _ in range(rnd.randint(1, 40))]
        exact = sum((Fraction(c, t) for c, t in load), Fraction(0))
        # a last item that brings the sum exactly to 1, to x.xxx5, or just past either
        target = rnd.choice([Fraction(1), Fraction(rnd.randint(1000, 60000) * 2 + 1, 2000)])
        target += rnd.choice([0, Fraction(1, 10**15), -Fraction(1, 10**15)])
        if target > exact:
            rest = target - exact
            load.append((rest.numerator, rest.denominator))
            exact = target
        u = math.fsum(c / t for c, t in load)
        assert above_one(u, lambda load=load: load) == (exact > 1), trial
        assert f"{shown(u, lambda load=load: load):.3f}" == f"{float(exact):.3f}", trial


def test_an_overloaded_can_bus_is_said_overloaded_from_the_level_where_it_is() -> None:
    """Three messages on a 125 kbit/s CAN bus, by priority. An 8-byte standard frame is at most
    34 + 64 + 13 + floor(97 / 4) = 135 bits with stuffing (Davis et al. 2007): 1080 us. Sent
    every 10, 10 and 1.2 ms, the first two levels fit (0.108, 0.216); the third's does not
    (0.108 + 0.108 + 0.9 = 1.116 > 1): its note says so, the first two keep their bounds."""
    from simparc.config.loading import loads

    periods = ["10 ms", "10 ms", "10 ms", "10 ms", "1200 us", "1200 us"]
    tasks = "".join(f"  - {{name: t{i}, cpu: c, period: {p}, wcet: 1 us, priority: {i}}}\n" for i, p in enumerate(periods))
    msgs = "".join(
        f"  - {{name: {n}, from: t{2 * i}, to: t{2 * i + 1}, bus: can0, size: 8 B, priority: {i + 1}}}\n" for i, n in enumerate("abz")
    )
    m = loads(
        "duration: 1 s\ncpus: [{name: c, scheduler: fixed_priority}]\nbuses: [{name: can0, kind: can, bandwidth: 125 kbit/s}]\n"
        f"tasks:\n{tasks}messages:\n{msgs}"
    )
    rep = analyze(m)
    a, b, z = (rep.get("message", n) for n in "abz")
    assert a.bound is not None and b.bound is not None
    assert z.bound is None and z.note == "overload: utilisation 1.116 > 1 at this priority level"
