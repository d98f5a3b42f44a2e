"""The estimate of what a run records, and the refusal of a run that would not fit."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

from click.testing import CliRunner

import simparc
from simparc.budget import estimate
from simparc.cli import main

CHAIN = """
duration: 10 s
cpus: [{name: a, scheduler: fixed_priority}, {name: b, scheduler: fixed_priority}]
buses: [{name: net, kind: shared, bandwidth: 1 Mbit/s, frame_payload: 8 B}]
interrupts: [{name: rx, cpu: b, handler: 10 us, activates: [h]}]
tasks:
  - {name: p, cpu: a, period: 10 ms, wcet: 1 ms}
  - {name: q, cpu: a, period: 25 ms, wcet: 1 ms}
  - {name: h, cpu: b, wcet: 1 ms, deadline: 10 ms}
  - {name: f, cpu: b, trigger: h, wcet: 1 ms, deadline: 10 ms}
messages:
  - {name: m, from: p, to: h, bus: net, size: 20 B, irq: rx}
"""


def test_rates_follow_the_wiring_and_counts_match_the_run():
    m = simparc.loads(CHAIN, "chain.yaml")
    b = estimate(m)
    # p: 1000 jobs, q: 400, h (raised by m, one per p job): 1000, f (after h): 1000
    assert b.counts["jobs"] == 3400 and b.counts["isrs"] == 1000 and b.counts["messages"] == 1000
    assert b.counts["frames"] == 3000  # 20 bytes in 8-byte frames: 3 per message
    r = simparc.simulate(m)
    assert len(r.jobs["task"]) == b.counts["jobs"]
    assert r.summary["buses"]["net"]["frames"] == b.counts["frames"]


def test_an_overloaded_task_records_every_release_and_round_robin_a_slice_per_quantum():
    # every 5 us a job of 1 ms: 2,000,000 releases in 10 s, each a row (finished or not); what
    # its completions send is capped at one per execution time: 10,000 messages
    text = (
        "duration: DUR\ncpus: [{name: c, scheduler: fixed_priority}]\ntasks:\n"
        "  - {name: t, cpu: c, period: 5 us, wcet: 1 ms}\n  - {name: r, cpu: c, trigger: m, wcet: 1 us}\n"
        "messages: [{name: m, from: t, to: r}]\n"
    )
    b = estimate(simparc.loads(text.replace("DUR", "10 s")))
    assert b.counts["jobs"] == 2_000_000 + 10_000 and b.counts["messages"] == 10_000
    # over 10.5 ms: 2,100 releases of t, its 10 completions (1 to 10 ms) release r: as the run has them
    short = simparc.loads(text.replace("DUR", "10.5 ms"))
    assert estimate(short).counts["jobs"] == len(simparc.simulate(short).jobs["task"]) == 2100 + 10
    # skip_next drops the releases that find an older job past its deadline: one job per wcet
    skip = simparc.loads(text.replace("DUR", "100 ms").replace("wcet: 1 ms}", "wcet: 1 ms, miss_policy: skip_next}"))
    # (t's 100 jobs, and r after each but the last, which completes at the end)
    assert estimate(skip).counts["jobs"] == 100 + 100 and len(simparc.simulate(skip).jobs["task"]) == 100 + 99
    # round robin, quantum 2 us, two 9 ms jobs per 20 ms: each job runs in 4,500 slices
    rr = simparc.loads(
        "duration: 200 ms\ncpus: [{name: c, scheduler: round_robin, quantum: 2 us}]\ntasks:\n"
        "  - {name: a, cpu: c, period: 20 ms, wcet: 9 ms}\n  - {name: b, cpu: c, period: 20 ms, wcet: 9 ms}\n"
    )
    assert estimate(rr).counts["slices"] == 20 * 4500
    assert len(simparc.simulate(rr).segments["start"]) == 20 * 4500


def test_record_modes_and_plant_rows():
    m = simparc.loads(CHAIN, "chain.yaml")
    assert estimate(m, "none").bytes["jobs"] == 0 and estimate(m, "jobs").counts["slices"] == 0
    vortex = simparc.load("architecture/auv_vortex.yaml")
    assert estimate(vortex).counts["rows"] == vortex.duration // vortex.plant.record + 1


def test_a_run_that_would_not_fit_is_refused_before_it_starts(tmp_path):
    f = tmp_path / "chain.yaml"
    f.write_text(CHAIN.replace("frame_payload: 8 B", "frame_payload: 1 bit").replace("duration: 10 s", "duration: 10000 s"))
    res = CliRunner().invoke(main, ["run", str(f), "-o", str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and "bus frames" in lines[0] and "--record jobs" in lines[0] and "--max-memory" in lines[0]
    assert not (tmp_path / "o").exists()
    res = CliRunner().invoke(main, ["run", str(f), "-o", str(tmp_path / "o"), "--max-memory", "lots"])
    assert res.exit_code == 2 and "--max-memory: malformed size 'lots'" in res.output
    small = tmp_path / "small.yaml"
    small.write_text(CHAIN)
    res = CliRunner().invoke(main, ["run", str(small), "-o", str(tmp_path / "o"), "--no-plots", "--max-memory", "10 kB"])
    assert res.exit_code == 2 and "--record none" in res.output  # the jobs weigh most
    res = CliRunner().invoke(main, ["run", str(small), "-o", str(tmp_path / "o"), "--no-plots", "--max-memory", "none"])
    assert res.exit_code == 0, res.output


def test_analyze_refuses_a_simulation_that_would_not_fit_but_gives_the_bounds_without_it(tmp_path):
    f = tmp_path / "chain.yaml"
    f.write_text(CHAIN.replace("frame_payload: 8 B", "frame_payload: 1 bit").replace("duration: 10 s", "duration: 10000 s"))
    res = CliRunner().invoke(main, ["analyze", str(f)])
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: the simulation beside the bounds would record about")
    assert "bus frames" in lines[0] and "--no-sim" in lines[0] and "--max-memory none" in lines[0]
    res = CliRunner().invoke(main, ["analyze", str(f), "--no-sim", "--json"])
    assert res.exit_code == 0, res.output
    small = tmp_path / "small.yaml"
    small.write_text(CHAIN)
    assert CliRunner().invoke(main, ["analyze", str(small), "--max-memory", "10 kB"]).exit_code == 2
    assert CliRunner().invoke(main, ["analyze", str(small), "--max-memory", "none", "--json"]).exit_code == 0


def test_record_jobs_keeps_no_bus_frames_but_the_same_bus_figures():
    m = simparc.loads(CHAIN, "chain.yaml")
    full, lean = simparc.simulate(m), simparc.simulate(m, record="jobs")
    assert len(full.bus_frames["start"]) == 3000 and len(lean.bus_frames["start"]) == 0
    assert full.summary["buses"] == lean.summary["buses"] and full.summary["messages"] == lean.summary["messages"]


def test_margin_and_studies_refuse_a_run_that_would_not_fit_before_it_runs(tmp_path):
    import pytest

    from simparc.errors import SimparcError
    from simparc.margin import find_margin, parse_criterion
    from simparc.study import load_study, run_study

    f = tmp_path / "m.yaml"
    f.write_text("duration: 1 s\ncpus: [{name: c, scheduler: fixed_priority}]\ntasks:\n  - {name: t, cpu: c, period: 1 ms, wcet: 100 ns}\n")
    # a period of 1 ns over 1 s: 10^9 jobs, far above 1 MB; 10 ms: 100 jobs, below it
    with pytest.raises(
        ValueError, match=r"the run with tasks.t.period = 1 ns would record about .*jobs.*more than --max-memory \(1.0 MB\)"
    ):
        find_margin(f, "tasks.t.period", parse_criterion("tasks.t.response_time.max", "> 1 s"), "10 ms", "1 ns", max_bytes=10**6)
    (tmp_path / "s.yaml").write_text("architecture: m.yaml\nvary:\n  tasks.t.period: [10 ms, 1 ns]\nmetrics: [tasks.t.jobs]\n")
    with pytest.raises(SimparcError, match=r"the run with tasks.t.period = 1 ns \(seed 0\) would record about"):
        run_study(load_study(tmp_path / "s.yaml"), tmp_path / "o", None, max_bytes=10**6)  # type: ignore[arg-type]
    assert not (tmp_path / "o" / "runs").exists() or not any((tmp_path / "o" / "runs").iterdir())


def test_offsets_preemptions_chains_and_fifo_backlogs_are_counted():
    """What the estimate used to miss: a late first release, the slices a preempted job is cut
    into, chain samples (kept with every --record) and the values a FIFO mailbox is left
    holding; each against the run."""
    from simparc.kernel.sim import Simulator

    late = simparc.loads(
        "duration: 10 ms\ncpus: [{name: c, scheduler: fixed_priority}]\n"
        "tasks: [{name: t, cpu: c, period: 1 us, offset: 9 ms, wcet: 100 ns}]\n"
    )
    assert estimate(late).counts["jobs"] == len(simparc.simulate(late).jobs["task"]) == 1000
    # hi preempts lo whenever it is released while lo is under way: lo's 800 ms stretched to
    # 800 / (1 - 0.1) ms of each second, so 8,889 of hi's 10,000 releases cut it
    pre = simparc.loads(
        "duration: 1 s\ncpus: [{name: c, scheduler: fixed_priority}]\ntasks:\n"
        "  - {name: hi, cpu: c, period: 100 us, wcet: 10 us, priority: 1}\n"
        "  - {name: lo, cpu: c, period: 1 s, wcet: 800 ms, priority: 2}\n"
    )
    slices = len(simparc.simulate(pre).segments["start"])
    assert abs(estimate(pre).counts["slices"] - slices) < 0.02 * slices and slices > 18_000
    # the same pair twice on two cores of a global scheduler: each core with half the load
    two = simparc.loads(
        "duration: 1 s\ncpus: [{name: g, scheduler: global_fixed_priority, cores: 2}]\ntasks:\n"
        + "".join(f"  - {{name: h{i}, cpu: g, period: 100 us, wcet: 10 us, priority: {i}}}\n" for i in (1, 2))
        + "".join(f"  - {{name: l{i}, cpu: g, period: 1 s, wcet: 800 ms, priority: {i + 2}}}\n" for i in (1, 2))
    )
    slices = len(simparc.simulate(two).segments["start"])
    assert abs(estimate(two).counts["slices"] - slices) < 0.02 * slices and slices > 36_000
    chains = simparc.loads(
        "duration: 10 ms\ncpus: [{name: c, scheduler: fixed_priority}]\ntasks:\n"
        "  - {name: a, cpu: c, period: 100 us, wcet: 1 us, priority: 1}\n  - {name: b, cpu: c, trigger: a, wcet: 1 us, priority: 2}\n"
        "chains:\n" + "".join(f"  - {{name: ch{i}, tasks: [a, b]}}\n" for i in range(5))
    )
    b = estimate(chains, "none")
    assert b.counts["chains"] == 5 * 100 == len(simparc.simulate(chains).chains["chain"]) and b.bytes["chains"] > 0
    fifo = simparc.loads(
        "duration: 100 ms\ncpus: [{name: c, scheduler: fixed_priority}]\ntasks:\n"
        "  - {name: s, cpu: c, period: 100 us, wcet: 10 us, priority: 1}\n  - {name: r, cpu: c, period: 10 ms, wcet: 1 ms, priority: 2}\n"
        "messages: [{name: m, from: s, to: r, size: 800 B, mailbox: {kind: fifo, capacity: 100000}}]\n"
    )
    sim = Simulator(fifo)
    sim.run()
    left = len(sim.msgs[0].mailbox.queue)
    b = estimate(fifo)
    assert abs(b.counts["queued"] - left) <= 10 and left == 1000 - 10  # 1,000 sent, one read by each of the 10 jobs of r
    assert b.bytes["queued"] == b.counts["queued"] * 100  # a sender without code: no value, the entry alone


WIDE_CODE = """
class Wide:
    def step(self, t, inputs):
        return {"drive": 0.0, "vec": [float(i) for i in range(200)]}
"""

WIDE = """
duration: 10 s
cpus: [{name: cpu, scheduler: fixed_priority}]
devices: [{name: drive, kind: actuator, inputs: [u]}]
tasks: [{name: ctl, cpu: cpu, period: 1 ms, wcet: 100 us, writes: [drive], code: "./wide.py:Wide"}]
plant: {model: plant.reference:Integrator, initial: {x: 1.0}, record: 1 ms}
"""


def test_rows_wider_than_estimated_stop_the_run_at_once(tmp_path):
    """The estimate cannot see that a task's code returns a list of 200 numbers (4 columns
    assumed): the run checks again with the real width when a row first gets wider."""
    import pytest

    from simparc.budget import MemoryBudgetError

    (tmp_path / "wide.py").write_text(WIDE_CODE)
    (tmp_path / "loop.yaml").write_text(WIDE)
    m = simparc.load(tmp_path / "loop.yaml")
    guess = estimate(m).total
    wide = estimate(m, columns=203).total  # t, x, u, ctl.drive and the 200 of ctl.vec, with the plant's output
    assert wide > 10 * guess
    with pytest.raises(MemoryBudgetError, match=r"at t = 0.001 s the timeseries rows have \d+ columns \(estimated \d+"):
        simparc.simulate(m, max_bytes=(guess + wide) // 2)
    r = simparc.simulate(m, max_bytes=2 * wide)  # room enough: it runs
    assert len(r.timeseries["t"]) == 10_001 and "ctl.vec[199]" in r.timeseries
    p = CliRunner().invoke(main, ["run", str(tmp_path / "loop.yaml"), "-o", str(tmp_path / "o"), "--max-memory", str((guess + wide) // 2)])
    assert p.exit_code == 2 and not (tmp_path / "o").exists() and "more than its memory limit" in p.output
    # the simulation beside analyze's bounds as well
    p = CliRunner().invoke(main, ["analyze", str(tmp_path / "loop.yaml"), "--max-memory", str((guess + wide) // 2)])
    assert p.exit_code == 2 and "the timeseries rows have" in p.output and "more than its memory limit" in p.output


LATE_CODE = """
class Late:
    def step(self, t, inputs):
        out = {"drive": 0.0}
        if t >= 0.9:
            out["v"] = [t + i for i in range(200)]
        return out


class Roaming:
    def __init__(self):
        self.k = 0

    def step(self, t, inputs):
        self.k += 1
        return {"drive": 0.0, f"s{self.k}": 1.0}
"""


def test_the_width_check_charges_the_rows_to_come_and_sees_keys_that_come_and_go(tmp_path):
    """Signals that appear at 90 % of the run widen only the last tenth of the rows; one new
    key per job keeps every row narrow while the table gets a column per job."""
    import pytest

    from simparc.budget import ROW_VALUE_BYTES, MemoryBudgetError

    (tmp_path / "late.py").write_text(LATE_CODE)
    (tmp_path / "late.yaml").write_text(WIDE.replace("duration: 10 s", "duration: 1 s").replace("./wide.py:Wide", "./late.py:Late"))
    m = simparc.load(tmp_path / "late.yaml")
    base = estimate(m)
    narrow = base.bytes["rows"] // base.counts["rows"] // ROW_VALUE_BYTES
    # 900 rows narrow, 101 rows with the 200 more columns
    late = base.total - base.bytes["rows"] + (900 * narrow + 101 * (narrow + 200)) * ROW_VALUE_BYTES
    simparc.simulate(m, max_bytes=late + late // 10)  # the rows charged at the width all along would be 4x more
    with pytest.raises(MemoryBudgetError):
        simparc.simulate(m, max_bytes=late - late // 10)
    (tmp_path / "roam.yaml").write_text((tmp_path / "late.yaml").read_text().replace("./late.py:Late", "./late.py:Roaming"))
    roam = simparc.load(tmp_path / "roam.yaml")
    with pytest.raises(MemoryBudgetError, match=r"at t = 1\.02\d s the timeseries rows have \d+ columns"):
        simparc.simulate(roam.model_copy(update={"duration": 10**10}), max_bytes=20 * estimate(roam).total)


def test_study_and_margin_runs_stop_when_their_rows_turn_out_wider(tmp_path):
    """The study's workers and margin's runs check the width of their rows as ``simparc run``
    does: a run whose code returns 200 numbers fails alone (the narrow runs of the same sweep
    succeed), and margin stops on it with one line."""
    import pytest

    from simparc.margin import find_margin, parse_criterion
    from simparc.study import load_study, run_study

    (tmp_path / "wide.py").write_text(
        "class Wide:\n    def __init__(self, n=0):\n        self.n = n\n\n"
        "    def step(self, t, inputs):\n        return {'drive': 0.0, 'vec': [float(i) for i in range(int(self.n))]}\n"
    )
    (tmp_path / "loop.yaml").write_text(WIDE.replace('code: "./wide.py:Wide"', 'code: "./wide.py:Wide", params: {n: 0}'))
    m = simparc.load(tmp_path / "loop.yaml")
    limit = (estimate(m, "jobs").total + estimate(m, "jobs", columns=203).total) // 2
    (tmp_path / "s.yaml").write_text("architecture: loop.yaml\nvary:\n  tasks.ctl.params.n: [0, 200]\nmetrics: [tasks.ctl.jobs]\n")
    with ThreadPoolExecutor(1) as pool:
        done = run_study(load_study(tmp_path / "s.yaml"), tmp_path / "o", pool, max_bytes=limit)
    errors = {r["params"]["tasks.ctl.params.n"]: r["error"] for r in done.records}
    assert errors[0] is None, errors
    assert errors[200].startswith("MemoryBudgetError: at t = 0.001 s the timeseries rows have"), errors
    with pytest.raises(ValueError, match=r"^the run with tasks.ctl.params.n = 200(\.0)?, seed 0: at t = 0.001 s the timeseries rows have"):
        find_margin(tmp_path / "loop.yaml", "tasks.ctl.params.n", parse_criterion("tasks.ctl.jobs", "< 1"), "0", "200", max_bytes=limit)
