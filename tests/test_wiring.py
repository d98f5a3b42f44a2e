"""The wiring model: one derivation of who activates whom, read by the kernel, the ideal loop and
the analysis."""

from __future__ import annotations

import numpy as np

from simparc.config import loads
from simparc.kernel.record import JOB_ABORTED, JOB_MISSED, finished
from simparc.kernel.sim import Simulator, priority_ranks
from simparc.wiring import message_priority, wiring

MODEL = """
duration: 100 ms
cpus:
  - {name: a, scheduler: fixed_priority}
  - {name: b, scheduler: fixed_priority}
buses:
  - {name: can0, kind: can, bandwidth: 500 kbit/s}
memory:
  - {name: dpram, cpus: [a, b], latency: 3 us}
devices:
  - {name: s1, kind: sensor, period: 10 ms, irq: rx}
  - {name: s2, kind: sensor, latency: 1 ms}
  - {name: act, kind: actuator}
interrupts:
  - {name: rx, cpu: a, handler: 10 us, activates: [t1]}
  - {name: tick, cpu: b, handler: 5 us, period: 20 ms}
tasks:
  - {name: t1, cpu: a, wcet: 1 ms, deadline: 10 ms, reads: [s1], writes: [s2, act]}
  - {name: t2, cpu: a, trigger: t1, wcet: 1 ms, deadline: 10 ms}
  - {name: t3, cpu: b, trigger: m1, wcet: 1 ms, deadline: 5 ms}
  - {name: t4, cpu: b, trigger: tick, wcet: 1 ms, deadline: 20 ms}
  - {name: t5, cpu: a, period: 50 ms, wcet: 1 ms}
messages:
  - {name: m1, from: t1, to: t3, bus: can0, size: 8 B}
  - {name: m2, from: t2, to: t3, bus: can0, size: 8 B, priority: 9}
  - {name: m3, from: t5, to: t3, size: 8 B, irq: tick}
"""


def test_structure() -> None:
    m = loads(MODEL)
    w = wiring(m)
    t1 = w.task("t1")
    assert t1.sources == (("interrupt", "rx"),)
    assert t1.followers == ("t2",)
    assert t1.in_devices == ("s1",) and t1.in_messages == ()
    assert t1.out_messages == ("m1",) and t1.out_devices == ("s2", "act")
    assert t1.outputs == ("m1", "act") and t1.output_inputs == ((), ())
    assert t1.requests == ("s2",)
    assert w.task("t3").sources == (("message", "m1"),)
    assert w.task("t3").in_messages == ("m1", "m2", "m3")
    assert w.task("t4").sources == (("interrupt", "tick"),)
    assert w.interrupt("tick").activates == ("t4",) and w.interrupt("tick").messages == ("m3",)
    assert w.interrupt("rx").devices == ("s1",)
    assert w.message("m1").triggers == ("t3",)
    assert (w.message("m1").memory, w.message("m1").latency) == (None, 0)  # on a bus
    assert (w.message("m3").memory, w.message("m3").latency) == ("dpram", 3000)  # a -> b, no bus
    assert [x.priority for x in w.messages] == [0, 9, 2]
    assert message_priority(None, 4) == 4 and message_priority(7, 4) == 7
    assert w.device("s1").feeds == ("t1",) and w.device("act").writers == ("t1",)
    assert w.probe_sensors == ("s1", "s2") and w.probe_tasks == ()
    assert w.kind_of("m2") == "message" and w.kind_of("rx") == "interrupt" and w.kind_of("t5") == "task"
    assert w.ranks == priority_ranks(m)


def test_kernel_uses_the_wiring() -> None:
    m = loads(MODEL)
    sim = Simulator(m)
    w = sim.wiring
    for t, tw in zip(sim.tasks, w.tasks):
        assert [f.name for f in t.followers] == list(tw.followers)
        assert [x.name for x in t.in_msgs] == list(tw.in_messages)
        assert [x.name for x in t.out_msgs] == list(tw.out_messages)
        assert [d.name for d in t.out_devs] == list(tw.out_devices)
        assert t.out_names == list(tw.outputs)
        assert t.rank == tw.rank
    for q, qw in zip(sim.irqs, w.interrupts):
        assert [t.name for t in q.activates] == list(qw.activates)
    for x, xw in zip(sim.msgs, w.messages):
        assert x.priority == xw.priority and [t.name for t in x.triggers] == list(xw.triggers)
    r = sim.run()
    assert r.summary["tasks"]["t3"]["completed"] > 0


def test_finished_predicate() -> None:
    finish = np.array([5, -1, 7, 9])
    flags = np.array([0, 0, JOB_ABORTED, JOB_MISSED])
    assert finished(finish, flags).tolist() == [True, False, False, True]
    assert finished(5, 0) and not finished(-1, 0) and not finished(5, JOB_ABORTED)
