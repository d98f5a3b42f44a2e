# A reference loop: an integrator plant x' = u under proportional control u = -K x, sampled every
# 100 ms with K = 15 1/s; the command is written when the job completes, so the execution time is
# the loop delay tau: the sampled loop is stable iff K tau < 1 (and K h < 2 + 2 K tau), tau < 66.7 ms.
name: integrator_loop
duration: 30 s
cpus:
  - {name: cpu, scheduler: fixed_priority}
devices:
  - {name: sensor, kind: sensor, sensor: x, period: 100 ms}
  - {name: drive, kind: actuator, inputs: [u]}
tasks:
  - {name: controller, cpu: cpu, period: 100 ms, wcet: 20 ms, reads: [sensor], writes: [drive],
     code: "tasks.examples:Proportional", params: {gain: 15.0, signal: sensor, output: drive}}
plant:
  model: plant.reference:Integrator
  initial: {x: 1.0}
  sensors:
    x: {kind: state, signal: x}
  record: 100 ms
