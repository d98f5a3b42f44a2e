# Figure 15 of the paper: passing an abrupt corner (r_min = 0) with a 45 deg slope break, minimisation of a cost function.
# y_d = 25 m, u0 = 3 m/s, beta1 = beta2 = 0 deg (contour following), beta3 = 50 deg (obstacle avoidance), k2 = 1, k_a = 0.15, k_e = 0.3.
# k1 (obstacle avoidance gain, not given in the paper) is y_d / 8 m where it is used.
# Run on a fast single CPU so that the figure shows the control design itself.
name: fig15_corner_costfn
duration: 200 s
seed: 1
cpus:
  - {name: cpu, scheduler: fixed_priority}
devices:
  - {name: alt_rear, kind: sensor, sensor: rear, period: 100 ms}
  - {name: alt_front, kind: sensor, sensor: front, period: 100 ms}
  - {name: alt_obstacle, kind: sensor, sensor: obstacle, period: 100 ms}
  - {name: nav, kind: sensor, sensor: nav, period: 20 ms}
  - {name: thrusters, kind: actuator, inputs: [axial, vert_fore, vert_aft]}
tasks:
  - name: acquisition
    cpu: cpu
    period: 100 ms
    wcet: 10 us
    priority: 1
    code: tasks.acquisition:Altimeters
    params: {sensors: [alt_rear, alt_front, alt_obstacle], median: 1}
    reads: [alt_rear, alt_front, alt_obstacle]
  - name: task_function
    cpu: cpu
    trigger: acquisition
    deadline: 100 ms
    wcet: 10 us
    priority: 2
    code: tasks.bottom_following:CostFunctionBottomFollower
    params: {y_d: 25, u0: 3, k2: 1, k_e: 0.3, betas: [0, 0, 50], mounts: [[-2.5, 0.5], [2.5, 0.5], [3.0, 0.3]], k1: 3.125, alpha: 0.5}
    reads: [nav]
  - name: low_level
    cpu: cpu
    period: 20 ms
    wcet: 10 us
    priority: 0
    code: tasks.lowlevel:FeedbackLinearization
    params: {u0: 3, k_a: 0.15}
    reads: [nav]
    writes: [thrusters]
messages:
  - {name: ranges, from: acquisition, to: task_function}
  - {name: setpoint, from: task_function, to: low_level}
plant:
  model: plant.auv:TorpedoAUV3DOF
  initial: {altitude: 25 m, pitch: 0 deg, surge: 3 m/s}
  params:
    seabed:
      start: [0 m, 150 m]
      segments:
        - {line: 250 m}
        - {break: 45 deg}
        - {line: 120 m}
        - {break: -45 deg}
        - {line: 400 m}
  sensors:
    rear: {kind: altimeter, mount: [-2.5 m, 0.5 m], beam: 0 deg, max_range: 1000 m}
    front: {kind: altimeter, mount: [2.5 m, 0.5 m], beam: 0 deg, max_range: 1000 m}
    obstacle: {kind: altimeter, mount: [3.0 m, 0.3 m], beam: 50 deg, max_range: 1000 m}
    nav: {kind: state}
  metrics: {y_d: 25 m, tube: 5 m, settle: 30 s}
