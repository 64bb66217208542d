# Demo of the master: a two-mass oscillator split at a force-velocity port (power bond).
# mass1: m1 v1' = -k1 x1 - c1 v1 + F;  spring: d' = v2 - v1, F = kc d;  m2 v2' = -k2 x2 - c2 v2 - F.
name: two-mass
description: Two-mass oscillator split across two components (master demo and convergence test).
system:
  components:
    mass1:
      block: demoblocks:Mass
      parameters: {m: 1.0, k: 10.0, c: 0.1, x0: 0.1, v0: 0.0, substeps: 10}
    spring:
      block: demoblocks:SpringMass
      parameters: {kc: 20.0, m: 1.0, k: 10.0, c: 0.1, x0: 0.0, v0: 0.0, d0: -0.1, substeps: 10}
  connections:
    - {from: spring.F, to: mass1.F}
    - {from: mass1.v, to: spring.v_in}
  order: [mass1, spring]
  bonds:
    - {force: spring.F, velocity: mass1.v, name: coupling}
experiment:
  start_time: 0.0
  stop_time: 10.0
  step_size: 0.001
  master: gauss-seidel
  extrapolation: constant
  adaptive:
    enabled: false
    tolerance: 1.0e-4
    h_min: 0.0005
    h_max: 0.05
record:
  - mass1.*
  - spring.*
