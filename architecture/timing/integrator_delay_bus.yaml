# The continuous-time delay margin: an integrator x' = u, u = -K x(t - tau), sampled every 10 ms,
# the delay tau being the propagation delay of the link between the sensing CPU and the control
# CPU. Stable iff K tau < pi / 2: with K = 1 1/s, tau < 1.5708 s (sampling every 10 ms adds about
# h / 2 = 5 ms of effective delay: the sampled limit is 0.3 % lower).
name: integrator_delay_bus
duration: 60 s
cpus:
  - {name: a, scheduler: fixed_priority}
  - {name: b, scheduler: fixed_priority}
buses:
  - {name: link, kind: shared, bandwidth: 1 Gbit/s, propagation: 1 s}
devices:
  - {name: sensor, kind: sensor, sensor: x, period: 10 ms}
  - {name: drive, kind: actuator, inputs: [u]}
tasks:
  - {name: sense, cpu: a, period: 10 ms, wcet: 10 us, reads: [sensor], code: "tasks.examples:Proportional",
     params: {gain: -1.0, signal: sensor, output: measure}}
  - {name: control, cpu: b, trigger: measure, deadline: 10 ms, wcet: 10 us, writes: [drive],
     code: "tasks.examples:Proportional", params: {gain: 1.0, signal: measure, output: drive}}
messages:
  - {name: measure, from: sense, to: control, bus: link, size: 8 B}
plant:
  model: plant.reference:Integrator
  initial: {x: 1.0}
  sensors:
    x: {kind: state, signal: x}
  record: 50 ms
