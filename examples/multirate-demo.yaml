# Multi-rate demo of the master: a plant stepped every 1 ms, a sampled controller at 100 Hz
# (every 10 base steps), Gauss-Seidel with the controller first (the plant sees u(t_k) from y(t_k)).
name: multirate-demo
description: Mass on a spring (plant, 1 ms) under a sampled PD controller (100 Hz, zero-order hold).
system:
  components:
    controller:
      block: demoblocks:PD
      step_multiple: 10            # 10 x 1 ms = 100 Hz
      parameters: {kp: 50.0, kd: 5.0, x_ref: 0.05}
    plant:
      block: demoblocks:Mass
      step_multiple: 1
      parameters: {m: 1.0, k: 10.0, c: 0.5, x0: 0.0, v0: 0.0, substeps: 2}
  connections:
    - {from: plant.x, to: controller.x}
    - {from: plant.v, to: controller.v}
    - {from: controller.F, to: plant.F}
  order: [controller, plant]
  bonds:
    - {force: controller.F, velocity: plant.v, name: actuator}
experiment:
  start_time: 0.0
  stop_time: 3.0
  step_size: 0.001
  master: gauss-seidel
  extrapolation: constant
record: []                          # empty: every output of every component
