# liver-scan without an F/T sensor: the controller closes its force loop on the Panda's own
# estimate of the external wrench (libfranka's O_F_ext_hat_K) instead of a flange F/T sensor.
# Everything else is liver-scan.yaml (its header explains the phases, the speeds, the tissue and
# the deviations from the paper); the differences:
# * sensor.model: franka-estimate (plant/sensor.py, docs/design.md, The F/T sensor and Franka's
#   estimate): white noise 0.5 N on the force (ten times liver-scan's F/T sensor), 0.05 N.m on the
#   torque, a constant bias of (0.5, -0.5, 0.7) N (0.99 N: "up to about 1 N"), the estimate's
#   filtering as one first-order 4 Hz stage, no quantisation, no delay, no random walk;
# * sensor.tare_time = 0.5 s (controller/tare.py): the controller holds the probe still for the
#   first 0.5 s, averages the estimate (its configured load's weight added back) and takes that
#   zero off every later reading, as one zeroes the Panda's estimate before a contact task; the
#   lift-off (scan.lift_off_time 12.5 s) and the stop (13.5 s) move by the same 0.5 s;
# * adapt.K_r = 0.05 m/(N s), half Table I's K_r: with K_r = 0.1 the estimate's noise, through the
#   torque loop, accelerates the wrist beyond its limit (joint 6 at 1.50 of it on seed 1) even with
#   the bias tared. A 2 Hz filter (sensor.cutoff) at K_r = 0.1 instead is another way; the lower
#   gain is the change that leaves the sensor as the robot delivers it.
#
# Verdict, over the noise seeds 1-5 (`cosim run liver-scan-franka --seeds 5`): PASS on every seed,
# every criterion: sliding RMS error 0.13-0.16 N (liver-scan's F/T sensor: 0.07-0.12), max 0.46 N
# worst, slid 15.7 cm, first-contact overshoot 0.37 N worst, joint 6 at 0.72 of its acceleration
# limit, joint 4 at 0.70 of its position range.
#
# Without the tare (--set components.controller.parameters.sensor.tare_time=0) it FAILS on every
# seed, 4 criteria, on the bias: the estimate reads 0.99 N at rest, so the contact threshold
# (force.contact_threshold = 1 N) is crossed in free space by the bias and the filtered noise; the
# planner ramps F_d and starts its slide in the air, and over the slide the tissue gets about
# 1.2 N less than F_d (scan_force_rms_error_N 1.75-1.85 N; scan_force_max_error_N and
# contact_transition_force_error_max_N 5 N, the whole F_d in the air; joint 4 at 0.89-0.91 of its
# position range, the slide reaching further). No gain or filter removes a bias: the loop holds
# the measured force at F_d, so the tissue gets F_d less the bias's normal part.
#
# What the tare leaves: this model's bias is constant, so the tare takes it off completely, less
# its average's noise. A real estimate's error changes with the pose and the arm's motion (its
# dynamics model's error); a tare at the start leaves that part, which this scenario does not
# simulate (docs/design.md, The F/T sensor and Franka's estimate). No criterion is loosened here.
# tests/scenarios/test_liver_scan_franka.py asserts this verdict, the fail without the tare and
# the wrist's acceleration at Table I's K_r.
name: liver-scan-franka
description: "liver-scan on the Panda's estimated external wrench instead of an F/T sensor (0.5 N noise, 0.99 N bias), tared at rest for 0.5 s: passes; without the tare it fails on the bias."
system:
  components:
    plant:
      fmu: fmus/PlantPanda.fmu
      block: plant.block:PandaPlant
      use: block
      step_multiple: 1
      parameters:
        tissue.environment: abdomen
        tissue.stiffness: 6000.0         # N/m^1.5, k0
        tissue.exponent: 1.5
        tissue.damping: 5.0              # s/m (Hunt-Crossley c; c_eff = c F_d = 15-35 N s/m)
        tissue.friction: 0.1
        tissue.abdomen_center[1]: 0.5    # m, cylinder axis (along y)
        tissue.abdomen_center[2]: 0.0
        tissue.abdomen_center[3]: -0.1
        tissue.abdomen_radius: 0.25      # m
        tissue.stiffness_variation: 0.3  # k(x) = k0 (1 + 0.3 sin(2 pi (x - 0.5) / 0.3))
        tissue.stiffness_wavelength: 0.3 # m
        tissue.breathing_amplitude: 0.008  # m, skin excursion along its normal, peak to peak (liver-scan's)
        tissue.breathing_rate: 0.25      # Hz, 15 breaths a minute
        tissue.breathing_rate_jitter: 0.1       # breath-to-breath relative std
        tissue.breathing_amplitude_jitter: 0.1  # breath-to-breath relative std
        sensor.model: franka-estimate    # no F/T sensor: the Panda's estimated external wrench (see header)
        sensor.seed: 1
        plant.substeps: 1
        robot.q_start[1]: 0.0681          # rad: tip at W (0.40, 0.05, 0.20) m, probe down
        robot.q_start[2]: 0.4222
        robot.q_start[3]: 0.0549
        robot.q_start[4]: -2.6092
        robot.q_start[5]: 0.0276
        robot.q_start[6]: 2.1873
        robot.q_start[7]: 0.78
    controller:
      fmu: fmus/Controller.fmu
      block: controller.block:ControllerBlock
      use: block
      step_multiple: 1                   # stepped at 1 kHz: the torque loop runs at controller.inner_rate, the planner at controller.rate
      parameters:
        controller.mode: torque
        sensor.load_mass: 0.4            # kg, the end-effector load configured in the robot: its weight taken off the estimate
        robot.load_mass: 0.4             # kg, the probe in the gravity torque (robot.load_com 0.1 m)
        sensor.tare_time: 0.5            # s, held still at the start: the estimate's zero averaged and taken off (see header)
        controller.rate: 100.0           # Hz
        ds.kind: line
        ds.goal[1]: 0.80                 # m, inside the body (see header)
        ds.goal[2]: 0.05
        ds.goal[3]: -0.05
        ds.approach_speed: 0.03          # m/s, nominal DS bound in free space
        ds.scan_speed: 0.012             # m/s, nominal DS bound in contact (slides at ~21 mm/s)
        ds.speed_max: 0.05               # m/s, bound of the planner output xi_a_dot
        scan.lift_off_time: 12.5         # s, liver-scan's 12 s after the tare's 0.5 s
        robot.q_start[1]: 0.0681         # rad, null-space posture = the start pose
        robot.q_start[2]: 0.4222
        robot.q_start[3]: 0.0549
        robot.q_start[4]: -2.6092
        robot.q_start[5]: 0.0276
        robot.q_start[6]: 2.1873
        robot.q_start[7]: 0.78
        ds.Q[1]: 3.0                     # 1/s
        ds.Q[2]: 3.0
        ds.Q[3]: 3.0
        adapt.K_r: 0.05                  # m/(N s), half Table I's K_f: the estimate's noise (see header)
        ds.accel_max: 0.2                # m/s^2, smooth switching at the start, contact and lift-off (see header)
        limits.rate_scale: 0.75          # commanded torque rate within 0.75 of the Panda's (see header)
        adapt.K_u: 0.5                   # Table I
        adapt.mask[1]: 1.0               # modulate x and z only
        adapt.mask[2]: 0.0
        adapt.mask[3]: 1.0
        force.setpoints: "5"             # N
        force.setpoint_period: 1000.0    # s
        force.contact_threshold: 1.0     # N
        force.ramp_time: 0.5             # s, F_d ramped from 0 after first contact (see header)
        force.direction: measured
  connections:
    - {from: "plant.sensor.force[*]", to: "controller.sensor.force[*]"}
    - {from: "plant.probe.position[*]", to: "controller.probe.position[*]"}
    - {from: "plant.probe.velocity[*]", to: "controller.probe.velocity[*]"}
    - {from: "plant.robot.q[*]", to: "controller.robot.q[*]"}
    - {from: "plant.robot.qd[*]", to: "controller.robot.qd[*]"}
    - {from: "controller.robot.tau[*]", to: "plant.robot.tau[*]"}
  order: [controller, plant]         # Gauss-Seidel: the plant steps on u(t_k) computed from y(t_k)
  init_order: [plant, controller]    # the controller starts from the plant's initial outputs (measured pose)
experiment:
  start_time: 0.0
  stop_time: 13.5
  step_size: 0.001
  master: gauss-seidel
  extrapolation: constant
record: []
seeds: [components.plant.parameters.sensor.seed]   # the noise seeds of `cosim run --seeds N`
metrics:
  setpoint_step_min_N: 0.5         # N: the F_d ramp (<= 0.14 N per 10 ms planner sample) is not a setpoint change
safety:                            # watched by the master every communication step (cosim/master/safety.py)
  max_contact_force_N: 30.0        # N, on plant.contact.force_normal (abdominal scanning ~20-35 N, docs/design.md)
  barrier_margin_min_m: 0.0        # m, on controller.blf.margin (tan-BLF feasibility)
  action: retract                  # withdraw along the outward normal (controller input safety.retract) ...
  retract_time_s: 0.5              # ... for 0.5 s, then stop
passivity:                         # docs/design.md, Passivity with storage
  budget_J: 0.5                    # J: the robot gives the tissue energy by design (friction over the
                                   # slide, the indentation); the claim is a bounded energy, not passivity
criteria:                          # acceptance (cosim/results/criteria.py): `cosim run` exits 3 when one fails
  - {metric: force_rms_error_N, max: 1.0, why: "Fig. 8-9: F_d tracked within 1 N during the slide"}
  - {metric: force_within_1N_fraction, min: 0.95, why: "Fig. 8-9: force error within 1 N"}
  - {metric: force_error_oscillation_amplitude_N, max: 0.5, why: "stable: no sustained force oscillation"}
  - {metric: force_error_sign_change_rate_Hz, max: 5.0, why: "stable: the error does not alternate like a limit cycle"}
  - {metric: passivity_margin_min_J, min: 0.0, why: "the energy given the tissue and the robot's motion within the stated budget (docs/design.md, Passivity with storage)"}
  - {metric: barrier_margin_min_m, min: 0.0, why: "eq. 3-4, Table I gamma: the tan-BLF constraint holds"}
  - {metric: max_contact_force_N, max: 20.0, why: "clinical: abdominal scans at 20-35 N at most; the lower end"}
  - {metric: scan_force_rms_error_N, max: 0.2, why: "clinical scan: force RMS below 0.2 N while sliding"}
  - {metric: scan_force_max_error_N, max: 0.6, why: "clinical scan: force error below 0.6 N while sliding"}
  - {metric: scan_distance_m, min: 0.15, why: "the scan slides at least 15 cm over the abdomen"}
  - {metric: scan_speed_mean_m_s, min: 0.010, max: 0.030, why: "clinical scanning speed 10-30 mm/s"}
  - {metric: scan_contact_losses, max: 0, why: "the probe keeps contact while sliding"}
  # the robot's limits (docs/design.md, The robot's limits at its own rate): those Franka's torque
  # interface enforces (the torque rate) and the robot's reflexes watch (joint position, velocity,
  # torque, the Cartesian speeds) at <= 0.8; the accelerations at <= 1.0; jerk is reported (it bounds
  # Franka's motion generators; under torque control it follows from the torque rate)
  - {metric: joint_torque_utilisation_max, max: 0.8, why: "Franka: within the joint torque limits with a margin"}
  - {metric: joint_torque_rate_utilisation_max, max: 0.8, why: "Franka: the torque interface aborts beyond the torque rate limit"}
  - {metric: joint_velocity_utilisation_max, max: 0.8, why: "Franka: the joint velocity reflex"}
  - {metric: joint_position_utilisation_max, max: 0.8, why: "Franka: the joint position reflex; away from the range's ends"}
  - {metric: cartesian_velocity_utilisation_max, max: 0.8, why: "Franka: within the Cartesian speed limit with a margin"}
  - {metric: rotation_velocity_utilisation_max, max: 0.8, why: "Franka: within the rotational speed limit with a margin"}
  - {metric: joint_acceleration_utilisation_max, max: 1.0, why: "Franka: within the joint acceleration limits"}
  - {metric: cartesian_acceleration_utilisation_max, max: 1.0, why: "Franka: within the Cartesian acceleration limit"}
  - {metric: rotation_acceleration_utilisation_max, max: 1.0, why: "Franka: within the rotational acceleration limit"}
  # what the patient feels of the contact
  - {metric: impact_speed_m_s, max: 0.05, why: "clinical: the probe meets the skin slowly (a few cm/s at most)"}
  - {metric: first_contact_overshoot_N, max: 2.0, why: "clinical: the first contact presses at most 2 N beyond F_d"}
  - {metric: contact_transition_force_error_max_N, max: 2.0, why: "approach and ramp: the force error stays within 2 N"}
  - {metric: indentation_max_m, max: 0.02, why: "clinical: the abdomen indented by at most 2 cm"}
  - {metric: tangential_force_max_N, max: 2.0, why: "clinical: the shear on the skin stays below 2 N"}
  - {metric: withdrawal_force_excess_max_N, max: 1.0, why: "lift-off unloads the tissue: it never presses harder than the scan"}
