# A VORTEX-like two-processor controller, timing only: an I/O CPU takes the altimeter
# interrupts and runs the acquisition, a control CPU runs the task function and the low level,
# a shared VME-like bus carries the ranges between them.
name: vortex-2cpu
duration: 10 s
seed: 1
cpus:
  - {name: io, scheduler: fixed_priority, context_switch: 20 us}
  - {name: ctrl, scheduler: edf, context_switch: 10 us}
buses:
  - {name: vme, kind: shared, bandwidth: 40 Mbit/s, overhead: 5 us, arbitration: priority}
devices:
  - {name: alt_front, kind: sensor, period: 100 ms, latency: 130 ms, irq: alt_ready}
  - {name: thrusters, kind: actuator, delay: 2 ms}
interrupts:
  - {name: alt_ready, cpu: io, handler: 30 us, priority: 0}
  - {name: tick, cpu: ctrl, handler: 5 us, period: 1 ms}
tasks:
  - name: acquisition
    cpu: io
    trigger: alt_ready
    deadline: 10 ms
    wcet: 400 us
    execution_time: {distribution: uniform, min: 200 us, max: 400 us}
    reads: [alt_front]
  - {name: housekeeping, cpu: io, period: 50 ms, wcet: 5 ms}
  - {name: task_function, cpu: ctrl, trigger: ranges, deadline: 20 ms, wcet: 2 ms,
     execution_time: {distribution: normal, mean: 1.5 ms, std: 0.2 ms, min: 1 ms}}
  - {name: low_level, cpu: ctrl, period: 20 ms, wcet: 1 ms, writes: [thrusters]}
messages:
  - {name: ranges, from: acquisition, to: task_function, bus: vme, size: 24 B}
chains:
  - {name: sense_to_command, tasks: [acquisition, task_function]}
