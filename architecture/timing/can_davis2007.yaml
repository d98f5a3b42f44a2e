# Davis, Burns, Bril & Lukkien (2007), "Controller Area Network (CAN) schedulability analysis:
# refuted, revisited and revised", section 3: three messages of 1 ms frames on a 125 kbit/s bus
# (7 data bytes: 55 + 10 * 7 = 125 bits of 8 us, worst-case stuffing). Tindell's original analysis
# gives message C a response time of 3 ms, within its 3.25 ms deadline; the second instance of C
# in the level-C busy period takes 3.5 ms: a deadline miss, found by the revised analysis and by
# the simulation of the synchronous release.
name: can_davis2007
duration: 35 ms
cpus:
  - {name: ecu_a, scheduler: fixed_priority}
  - {name: ecu_b, scheduler: fixed_priority}
  - {name: ecu_c, scheduler: fixed_priority}
  - {name: gateway, scheduler: fixed_priority}
buses:
  - {name: can0, kind: can, bandwidth: 125 kbit/s}
tasks:
  # each sender queues its message 1 us after its release, all at the same instant
  - {name: send_a, cpu: ecu_a, period: 2.5 ms, wcet: 1 us}
  - {name: send_b, cpu: ecu_b, period: 3.5 ms, wcet: 1 us}
  - {name: send_c, cpu: ecu_c, period: 3.5 ms, wcet: 1 us}
  - {name: sink, cpu: gateway, period: 2.5 ms, wcet: 1 us}
messages:
  - {name: A, from: send_a, to: sink, bus: can0, size: 7 B, priority: 1, deadline: 2.5 ms}
  - {name: B, from: send_b, to: sink, bus: can0, size: 7 B, priority: 2, deadline: 3.25 ms}
  - {name: C, from: send_c, to: sink, bus: can0, size: 7 B, priority: 3, deadline: 3.25 ms}
