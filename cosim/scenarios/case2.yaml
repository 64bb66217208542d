# Paper case 2 (Fig. 5): dynamic force tracking around an irregular object.
# Limit-cycle DS (eq. 37-38) around the object's centre; F_d steps 5 -> 9 -> 13 -> 17 N every 10 s.
# The object (eq. 39 is garbled) is a superellipse |x/a|^m + |y/b|^m = 1 with a linear contact law
# F = k d along the radial direction (the paper's "force proportional to the distance").
# Ideal tracking: the probe body follows xi_a through a stiff servo.
# Deviations from the paper: the object shape (eq. 39 garbled: superellipse, semi-axes 0.30/0.27 m,
# exponent 2.5) and the contact law (linear, 850 N/m, no damping) are our resolution; gains K_r = 0.2,
# K_u = 0.02 and the limit cycle (K_a = 4, r_0 = 0.25 m, theta_dot = 0.5 rad/s) as in the paper,
# planner at 100 Hz. Full 40 s run: after each change (5, 9, 13, 17 N) the error is within 1 N after
# 0.042-0.045 s, within 0.5 N from 0.05-0.09 s after it, and from 1 s after the change to the next
# one within 0.26 / 0.28 / 0.29 / 0.30 N (RMS 0.15-0.17 N); the paper asks for 1 N. tests/test_paper_cases.py (short: 22 s).
name: case2
description: "Paper case 2: limit-cycle DS around an irregular object, F_d 5 -> 9 -> 13 -> 17 N every 10 s (ideal tracking)."
system:
  components:
    plant:
      fmu: fmus/PlantProbe.fmu
      block: plant.block:ProbePlant
      use: block
      step_multiple: 1
      parameters:
        tissue.environment: irregular
        tissue.stiffness: 850.0          # N/m (linear: exponent 1)
        tissue.exponent: 1.0
        tissue.damping: 0.0              # s/m
        tissue.friction: 0.0
        tissue.object_axes[1]: 0.30      # m, semi-axis along x
        tissue.object_axes[2]: 0.27      # m, semi-axis along y
        tissue.object_exponent: 2.5
        tissue.object_center[1]: 0.0
        tissue.object_center[2]: 0.0
        probe.mass: 0.5                  # kg
        servo.stiffness: 20000.0         # N/m, stiff servo = ideal tracking
        servo.damping: 200.0             # N s/m
        probe.position_start[1]: 0.45    # m: start outside the object
        probe.position_start[2]: 0.0
        probe.position_start[3]: 0.0
        sensor.noise_std: 0.0
        sensor.drift_rate: 0.0
        plant.substeps: 2
    controller:
      fmu: fmus/Controller.fmu
      block: controller.block:ControllerBlock
      use: block
      step_multiple: 10                  # 100 Hz at the 1 ms base step
      parameters:
        controller.mode: ideal
        controller.rate: 100.0           # Hz
        ds.kind: limit_cycle
        ds.plane: xy
        ds.center[1]: 0.0
        ds.center[2]: 0.0
        ds.center[3]: 0.0
        ds.K_a: 4.0                      # 1/s
        ds.r0: 0.25                      # m
        ds.theta_dot: 0.5                # rad/s
        adapt.K_r: 0.2                   # m/(N s)
        adapt.K_u: 0.02
        adapt.mask[1]: 1.0
        adapt.mask[2]: 1.0
        adapt.mask[3]: 0.0
        force.setpoints: "5,9,13,17"     # N
        force.setpoint_period: 10.0      # s
        force.schedule_from_contact: false
        force.contact_threshold: 1.0     # N
        force.direction: measured
  connections:
    - {from: "plant.sensor.force[*]", to: "controller.sensor.force[*]"}
    - {from: "plant.probe.position[*]", to: "controller.probe.position[*]"}
    - {from: "plant.probe.velocity[*]", to: "controller.probe.velocity[*]"}
    - {from: "controller.probe.position_cmd[*]", to: "plant.probe.position_cmd[*]"}
    - {from: "controller.probe.velocity_cmd[*]", to: "plant.probe.velocity_cmd[*]"}
  order: [controller, plant]         # Gauss-Seidel: the plant steps on u(t_k) computed from y(t_k)
  init_order: [plant, controller]    # the controller starts from the plant's initial outputs (measured pose)
experiment:
  start_time: 0.0
  stop_time: 40.0
  step_size: 0.001
  master: gauss-seidel
  extrapolation: constant
record: []
safety:                            # watched by the master every communication step (cosim/master/safety.py)
  max_contact_force_N: 30.0        # N, on plant.contact.force_normal (abdominal scanning: ~20-35 N)
  barrier_margin_min_m: 0.0        # m, on controller.blf.margin (tan-BLF feasibility)
  action: stop
criteria:                          # acceptance (cosim/results/criteria.py): `cosim run` exits 3 when one fails
  - {metric: force_abs_error_p95_N, max: 1.0, why: "Fig. 5: force error within 1 N"}
  - {metric: force_within_1N_fraction, min: 0.95, why: "Fig. 5: force error within 1 N (transients after each step excepted)"}
  - {metric: force_settle_time_s, max: 0.5, why: "Fig. 5: each F_d step tracked within 0.5 s"}
  - {metric: force_error_oscillation_amplitude_N, max: 0.5, why: "stable: no sustained force oscillation"}
  - {metric: force_error_sign_change_rate_Hz, max: 5.0, why: "stable: the error does not alternate like a limit cycle"}
  - {metric: passivity_verdict, equals: passive, why: "passive at the probe-tissue port: delivered energy within the tank budget (docs/design.md)"}
  - {metric: barrier_margin_min_m, min: 0.0, why: "eq. 3-4: the tan-BLF constraint holds"}
  - {metric: max_contact_force_N, max: 30.0, why: "clinical: contact up to about 20-35 N"}
