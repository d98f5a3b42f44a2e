# Figure 21 of the paper: a profile-varying sea bottom (slope breaks up to +-100 deg), switching between tasks.
# 3 sensors (2 contour following, 1 front for break detection), Gaussian noise sigma = 2 m, u0 = 3 m/s, y_d = 50 m, beta1 = beta2 = 0, beta3 = 60 deg.
# The profile is fig20's (see there).
# Run on a fast single CPU so that the figure shows the control design itself.
name: fig21_varying_switching
duration: 280 s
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
    params: {sensors: [alt_rear, alt_front, alt_obstacle], median: 3}
    reads: [alt_rear, alt_front, alt_obstacle]
  - name: task_function
    cpu: cpu
    trigger: acquisition
    deadline: 100 ms
    wcet: 10 us
    priority: 2
    code: tasks.bottom_following:SwitchingBottomFollower
    params: {y_d: 50, u0: 3, k2: 1, k_e: 0.3, betas: [0, 0, 60], mounts: [[-2.5, 0.5], [2.5, 0.5], [3.0, 0.3]], tau: 2, k: 2, tube: 10}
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
  - {name: valid, from: acquisition, to: task_function}
  - {name: setpoint, from: task_function, to: low_level}
plant:
  model: plant.auv:TorpedoAUV3DOF
  initial: {altitude: 50 m, pitch: 0 deg, surge: 3 m/s}
  params:
    seabed:
      start: [0 m, 300 m]
      segments:
        - {line: 150 m}
        - {break: 45 deg}
        - {line: 50 m}
        - {break: -100 deg}
        - {line: 60 m}
        - {break: 80 deg}
        - {line: 60 m}
        - {break: -55 deg}
        - {line: 55 m}
        - {break: 75 deg}
        - {line: 40 m}
        - {break: -45 deg}
        - {line: 60 m}
        - {arc: 100 m, angle: -30 deg}
        - {line: 50 m}
        - {break: 30 deg}
        - {line: 400 m}
  sensors:
    rear: {kind: altimeter, mount: [-2.5 m, 0.5 m], beam: 0 deg, max_range: 1000 m, noise: 2 m}
    front: {kind: altimeter, mount: [2.5 m, 0.5 m], beam: 0 deg, max_range: 1000 m, noise: 2 m}
    obstacle: {kind: altimeter, mount: [3.0 m, 0.3 m], beam: 60 deg, max_range: 1000 m, noise: 2 m}
    nav: {kind: state}
  metrics: {y_d: 50 m, tube: 10 m, settle: 20 s}
