# Figure 18 of the paper: bottom following of a corner with y_d > r_min > 0 (a 45 deg rise rounded with a 150 m radius, then the slope), cost function.
# y_d = 400 m, u0 = 3 m/s, beta1 = -20 deg, beta2 = 10 deg, beta3 = 50 deg, y(0) = 400 m, theta(0) = 0 deg, k2 = 1, k_a = 0.15, k_e = 0.3.
# k1 (obstacle avoidance gain, not given in the paper) is y_d / 8 m where it is used.
# Run on a fast single CPU so that the figure shows the control design itself.
name: fig18_corner_400m
duration: 400 s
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
    params: {y_d: 400, u0: 3, k2: 1, k_e: 0.3, betas: [-20, 10, 50], mounts: [[-2.5, 0.5], [2.5, 0.5], [3.0, 0.3]], k1: 50, alpha: 0.5}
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
  initial: {altitude: 400 m, pitch: 0 deg, surge: 3 m/s}
  params:
    seabed:
      start: [0 m, 1500 m]
      segments:
        - {line: 300 m}
        - {arc: 150 m, angle: 45 deg}
        - {line: 1000 m}
  sensors:
    rear: {kind: altimeter, mount: [-2.5 m, 0.5 m], beam: -20 deg, max_range: 1000 m}
    front: {kind: altimeter, mount: [2.5 m, 0.5 m], beam: 10 deg, max_range: 1000 m}
    obstacle: {kind: altimeter, mount: [3.0 m, 0.3 m], beam: 50 deg, max_range: 1000 m}
    nav: {kind: state}
  metrics: {y_d: 400 m, tube: 50 m, settle: 0 s}
