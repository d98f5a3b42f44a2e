# How fast must the altimeters ping, how fast must the bus be, how fast the low level, for the
# VORTEX controller to keep following corners and edges? Three parameters, three seeds each.
architecture: ../auv_vortex.yaml
set:
  duration: 200 s
vary:
  devices.alt_rear.period, devices.alt_front.period, devices.alt_obstacle.period: [100 ms, 500 ms, 2 s]
  buses.vme.bandwidth: [2 kbit/s, 20 kbit/s, 1 Mbit/s]
  tasks.low_level.period: {from: 20 ms, to: 500 ms, num: 3, scale: log}
combine: product
seeds: 3
metrics: [control.altitude_error_settled.rms, control.tube_violation_time, control.collided, control.min_altitude, messages.ranges.latency.max, tasks.low_level.deadline_misses]
