# The delay margin of a sampled integrator loop whose delay is the controller's execution time.
architecture: ../timing/integrator_loop.yaml
vary:
  tasks.controller.wcet: {from: 10 ms, to: 90 ms, num: 9}
seeds: 1
metrics: [control.growth, control.final, tasks.controller.response_time.max]
