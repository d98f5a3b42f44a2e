"""Bus membership and shared memory: who may talk to whom, and what a memory link costs."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

import simparc
from simparc.analysis import analyze
from simparc.cli import main

TWO_CPUS = """
duration: 100 ms
cpus: [{name: io, scheduler: fixed_priority}, {name: ctrl, scheduler: fixed_priority}]
memory: [{name: dpram, cpus: [io, ctrl], latency: 2 us}]
tasks:
  - {name: acq, cpu: io, period: 10 ms, wcet: 300 us}
  - {name: law, cpu: ctrl, trigger: sample, wcet: 1 ms}
messages:
  - {name: sample, from: acq, to: law}
"""


def test_a_memory_link_delivers_after_its_latency_and_the_analysis_agrees():
    m = simparc.loads(TWO_CPUS, "two.yaml")
    r = simparc.simulate(m)
    jobs = r.jobs
    law = jobs["task"] == [t.name for t in m.tasks].index("law")
    acq = ~law
    # acq finishes at k*10 ms + 300 us (alone on io); the sample is readable 2 us later
    expected = np.arange(10) * 10_000_000 + 300_000 + 2_000
    assert list(jobs["release"][law]) == list(expected)
    assert list(jobs["finish"][acq] + 2_000) == list(jobs["release"][law])
    # the analysis: the message's latency is the memory's, a constant (no jitter added); with a
    # release jitter of 1 ms on acq, its bound from acq's nominal release grows by that jitter
    b = analyze(m).get("message", "sample")
    assert (b.bound, b.bound_nominal, b.jitter, b.resource, b.method) == (2_000, 2_000, 0, "dpram", "memory latency")
    b = analyze(simparc.loads(TWO_CPUS.replace("wcet: 300 us}", "wcet: 300 us, jitter: 1 ms}"), "j.yaml")).get("message", "sample")
    assert (b.bound, b.bound_nominal, b.jitter) == (2_000, 1_002_000, 1_000_000)
    sent, delivered = r.messages["sent"], r.messages["delivered"]
    assert set(delivered - sent) == {2_000}


@pytest.mark.parametrize(
    "edit, where, message",
    [
        (("memory: [{name: dpram, cpus: [io, ctrl], latency: 2 us}]\n", ""), "messages.sample.bus", "are on different CPUs"),
        (("cpus: [io, ctrl]", "cpus: [io, ctl]"), "memory.dpram.cpus[1]", "no cpu named 'ctl'"),
        (("cpus: [io, ctrl]", "cpus: [io, io]"), "memory.dpram.cpus[1]", "listed twice"),
    ],
)
def test_bad_memory_links_are_located_errors(tmp_path, edit, where, message):
    f = tmp_path / "two.yaml"
    f.write_text(TWO_CPUS.replace(*edit))
    res = CliRunner().invoke(main, ["validate", str(f)])
    assert res.exit_code == 2, res.output
    assert f" {where}: " in res.output and message in res.output, res.output


ON_BUS = """
duration: 100 ms
cpus: [{name: a, scheduler: fixed_priority}, {name: b, scheduler: fixed_priority}, {name: c, scheduler: fixed_priority}]
buses: [{name: can0, kind: can, bandwidth: 500 kbit/s, cpus: [a, b]}]
tasks:
  - {name: tx, cpu: a, period: 10 ms, wcet: 1 ms}
  - {name: rx, cpu: b, trigger: m, wcet: 1 ms}
messages:
  - {name: m, from: tx, to: rx, bus: can0, size: 8 B}
"""


def test_a_bus_carries_only_its_cpus():
    simparc.loads(ON_BUS, "bus.yaml")  # a and b are on can0
    res_text = ON_BUS.replace("{name: rx, cpu: b", "{name: rx, cpu: c")
    with pytest.raises(simparc.ConfigError) as e:
        simparc.loads(res_text, "bus.yaml")
    (issue,) = e.value.issues
    assert issue.path == "messages.m.to" and "cpu 'c', which is not on bus 'can0'" in issue.message
    with pytest.raises(simparc.ConfigError) as e:
        simparc.loads(ON_BUS.replace("cpus: [a, b]", "cpus: [a, d]"), "bus.yaml")
    assert any(i.path == "buses.can0.cpus[1]" and "no cpu named 'd'" in i.message for i in e.value.issues)


def test_one_cpu_needs_no_bus_nor_memory():
    text = TWO_CPUS.replace("memory: [{name: dpram, cpus: [io, ctrl], latency: 2 us}]\n", "").replace("cpu: ctrl", "cpu: io")
    r = simparc.simulate(simparc.loads(text, "one.yaml"))
    law = r.jobs["task"] == 1
    assert list(r.jobs["release"][law][:2]) == [300_000, 10_300_000]  # delivered at once
