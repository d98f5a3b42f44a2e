"""The estimate of what a run records, and the refusal of a run that would not fit."""

from __future__ import annotations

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
