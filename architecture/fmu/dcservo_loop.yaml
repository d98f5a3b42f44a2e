# A sampled position loop around an FMU: the DC servo of plant/reference.py written as an FMI 2.0
# model (dcservo/dcservo.c, dcservo/modelDescription.xml) and co-simulated with its own solver
# (the exact solution for a held input) between the kernel's I/O instants.
#
# Build the FMU once, then run:
#   python scripts/build_fmu.py                       # -> architecture/fmu/dcservo.fmu
#   simparc run architecture/fmu/dcservo_loop.yaml
#   simparc run architecture/fmu/dcservo_loop.yaml --set plant.interface=model-exchange
#
# The controller samples the angle every 10 ms and commands u = -20 theta (A) 2 ms later:
# J theta'' + b theta' + K 20 theta = 0 has wn = 10 rad/s, zeta = 0.5 in continuous time.
name: dcservo_fmu
duration: 2 s
cpus:
  - {name: cpu, scheduler: fixed_priority}
devices:
  - {name: angle, kind: sensor, sensor: angle, period: 10 ms}
  - {name: motor, kind: actuator, inputs: [u]}
tasks:
  - {name: position, cpu: cpu, period: 10 ms, wcet: 2 ms, reads: [angle], writes: [motor],
     code: "tasks.examples:Proportional", params: {gain: 20.0, signal: angle, output: motor}}
plant:
  fmu: dcservo.fmu                  # relative to this file
  interface: co-simulation          # the FMU's own solver; model-exchange: simparc's RK4
  parameters: {inertia: 0.01, friction: 0.1, torque_constant: 0.05}
  initial: {theta: 60 deg}          # converted to the FMU's unit (rad)
  sensors:
    angle: {kind: variable, variable: theta}
  integrator: {step: 1 ms}
  record: 1 ms
  metrics:
    - {signal: theta, kind: step, reference: 0.0}
