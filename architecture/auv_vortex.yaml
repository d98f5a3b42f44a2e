# The bottom-following mission on a VORTEX-like two-processor controller:
# - an I/O CPU takes the altimeters' data-ready interrupts and runs the acquisition,
# - a control CPU runs the task function (on new ranges) and the 50 Hz low level,
# - a shared VME-like bus carries the ranges from one to the other.
# Three altimeters (two for contour following, one looking 50 deg ahead) over corners and edges.
# The altimeters ping at 10 Hz; each answer arrives after the sound's round trip (2 range / c).
# Compare with the ideal loop: simparc run architecture/auv_vortex.yaml --ideal
name: auv_vortex
duration: 600 s
seed: 1
cpus:
  - {name: io, scheduler: fixed_priority, context_switch: 20 us}
  - {name: ctrl, scheduler: fixed_priority, context_switch: 20 us}
buses:
  - {name: vme, kind: shared, bandwidth: 1 Mbit/s, overhead: 50 us, arbitration: priority}
devices:
  - {name: alt_rear, kind: sensor, sensor: rear, period: 100 ms, irq: alt_ready}
  - {name: alt_front, kind: sensor, sensor: front, period: 100 ms, offset: 40 ms, irq: alt_ready}
  - {name: alt_obstacle, kind: sensor, sensor: obstacle, period: 100 ms, offset: 80 ms, irq: alt_ready}
  - {name: nav, kind: sensor, sensor: nav, period: 20 ms}
  - {name: thrusters, kind: actuator, inputs: [axial, vert_fore, vert_aft], delay: 2 ms, lag: 50 ms}
interrupts:
  - {name: alt_ready, cpu: io, handler: 30 us, priority: 0, activates: [acquisition]}
tasks:
  - name: acquisition
    cpu: io
    deadline: 50 ms
    priority: 1
    wcet: 400 us
    execution_time: {distribution: uniform, min: 200 us, max: 400 us}
    code: tasks.acquisition:Altimeters
    params: {sensors: [alt_rear, alt_front, alt_obstacle]}
    reads: [alt_rear, alt_front, alt_obstacle]
  - {name: housekeeping, cpu: io, period: 50 ms, wcet: 5 ms, priority: 2}
  - name: low_level
    cpu: ctrl
    period: 20 ms
    priority: 1
    wcet: 5 ms
    execution_time: {distribution: normal, mean: 3.5 ms, std: 0.5 ms, min: 2.5 ms}
    code: tasks.lowlevel:FeedbackLinearization
    params: {u0: 3, k_a: 0.15}
    reads: [nav]
    writes: [thrusters]
  - name: task_function
    cpu: ctrl
    trigger: ranges
    deadline: 100 ms
    priority: 2
    wcet: 20 ms
    execution_time: {distribution: uniform, min: 10 ms, max: 20 ms}
    code: tasks.bottom_following:CostFunctionBottomFollower
    params: {y_d: 25, u0: 3, k2: 1, k_e: 0.3, betas: [0, 0, 50], mounts: [[-2.5, 0.5], [2.5, 0.5], [3.0, 0.3]], k1: 1, alpha: 0.5}
    reads: [nav]
messages:
  - {name: ranges, from: acquisition, to: task_function, bus: vme, size: 24 B}
  - {name: setpoint, from: task_function, to: low_level}
chains:
  - {name: sense_to_setpoint, tasks: [acquisition, task_function]}
plant:
  model: plant.auv:TorpedoAUV3DOF
  initial: {altitude: 25 m, pitch: 0 deg, surge: 3 m/s}
  params:
    seabed:
      start: [0 m, 120 m]
      segments:
        - {line: 250 m}
        - {break: 45 deg}
        - {line: 120 m}
        - {break: -45 deg}
        - {line: 200 m}
        - {break: -45 deg}
        - {line: 150 m}
        - {break: 45 deg}
        - {line: 200 m}
        - {arc: 150 m, angle: 20 deg}
        - {line: 100 m}
        - {arc: 150 m, angle: -20 deg}
        - {line: 800 m}
  sensors:
    rear: {kind: altimeter, mount: [-2.5 m, 0.5 m], beam: 0 deg, max_range: 500 m, noise: 0.2 m}
    front: {kind: altimeter, mount: [2.5 m, 0.5 m], beam: 0 deg, max_range: 500 m, noise: 0.2 m}
    obstacle: {kind: altimeter, mount: [3.0 m, 0.3 m], beam: 50 deg, max_range: 500 m, noise: 0.2 m}
    nav: {kind: state}
  metrics: {y_d: 25 m, tube: 5 m, settle: 60 s}
