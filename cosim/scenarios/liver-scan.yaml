# Liver ultrasound scan on the 7-DOF Franka Panda (standing in for the paper's Baxter), inside the
# Panda's limits: approach the skin, press F_d, slide over the curved abdomen across its stiffness
# variation at a clinical scanning speed with the probe along the skin's normal, lift off. F_d: 5 N
# by default; 3 and 7 N with
# --set components.controller.parameters.force.setpoints=3. The paper's own Sec. V set-up is
# paper-sec5.yaml.
#
# Phases (planner at 100 Hz, torque loop at 1 kHz, Table I gains gamma, Delta_1, delta_p, delta_r,
# betas, nus, K_r = 0.1, K_u = 0.5 unchanged):
# * start with the tip at W (0.452, 0.05, 0.1961) m, the probe along the inward normal of the
#   planned landing, 5 cm above it: the point x = 0.46 m of the registered (nominal) body, its
#   normal 9.2 deg from the vertical;
# * tare (sensor.tare_time = 0.5 s, controller/tare.py): the probe held still, the F/T reading's
#   average (its load's weight added back) taken off every later reading;
# * approach along that normal: the line DS (eq. 40, Q = diag(3,3,3)) towards its approach target
#   ds.goal + ds.approach_shift = (0.476, 0.05, 0.048) m, 10 cm inside the planned landing, bounded
#   to ds.approach_speed = 0.015 m/s (reached at ds.accel_max = 0.2 m/s^2) and the planner output to
#   ds.speed_max = 0.05 m/s: the probe meets the skin head-on at 15 mm/s (x = 0.460 m, t = 3.86 s,
#   tilted 0.1 deg from its normal); from the first contact the DS's target is ds.goal
#   (0.79, 0.05, -0.05) m inside the body (docs/design.md, The approach along the planned normal);
# * contact: F_d ramps over force.ramp_time = 0.5 s from the force met; in contact the nominal DS is
#   bounded to ds.scan_speed = 0.012 m/s. The modulation cancels its normal part (lambda_1 = 0 at
#   F_e = F_d) and doubles its tangential part (lambda_t = 1 + 1/|rho| = 2), so the probe slides
#   along +x over the top of the body at about 20 mm/s while the force loop presses F_d along the
#   measured normal. The planner's output across the normal moves at most at ds.accel_max over the contact
#   transition, along it the force loop acts unbounded (docs/design.md, Smooth switching);
# * the probe follows the skin (orient.follow, docs/design.md, The probe follows the skin): in
#   contact the held orientation turns towards the inward normal estimated from the measured F/T
#   force with the friction of orient.friction = 0.1 added back (the tissue's: a calibrated
#   coefficient), low-passed over orient.filter_time = 0.1 s (at 0.2 s the slide's start tilts
#   the probe 5.3 deg from the normal on seed 1 at 3 N), at most orient.rate_max = 0.25 rad/s;
#   the compliant orientation law (robot.K_orient = 20 N m/rad, robot.D_orient = 1 N m s/rad)
#   follows it. The plant's geometry is never read;
# * sliding segment (controller output scan.sliding, the report's shaded band): from the end of
#   the F_d ramp (scan.settle_time = 0, 4.63 s) until the path is covered: the measured tip
#   scan.length = 0.155 m in a straight line from the segment's start (at x = 0.621 m, 12.5-12.8
#   s), scan.lift_off_time = 15 s its latest end;
# * lift-off: the planner withdraws along the outward normal at scan.lift_off_speed = 0.01 m/s
#   with F_d = 0, its output reaching it at ds.accel_max, for scan.lift_off_distance = 0.03 m, then
#   holds the probe clear of the skin; the probe leaves the skin (breathing out towards it) by
#   13.85 / 14.00 / 14.11 s at 3 / 5 / 7 N; the run stops at 17 s.
#
# Deviations from the paper, and why:
# * Speed bounds (ds.approach_speed, ds.scan_speed, ds.speed_max): the unbounded line DS asks for
#   Q |goal - xi| ~ 1 m/s at the start; the Panda then needs joint rates up to 2x its limits and
#   torques up to 3x (joint 6), and the probe touches the skin at ~0.5 m/s. Robotic scans approach at
#   a few cm/s and slide at 10-30 mm/s (docs/design.md, The real robot); head-on, the approach's
#   speed is the impact's (see Target, start pose and timing).
# * Actuator limits in the controller: torques clipped to limits.torque_scale = 0.95 of tau_max,
#   their change to limits.rate_scale = 0.75 of 1000 N m/s over the robot's 1 ms cycle (within the
#   0.8 the criteria allow), BFNN weight laws frozen while a clip acts (docs/design.md, Actuator
#   limits and anti-windup).
# * Smooth switching, ds.accel_max = 0.2 m/s^2: the speed bound ramps from rest and from the
#   approach to the scan, the planner's output is slew-limited across the normal at contact and in
#   the lift-off; with steps the wrist accelerates beyond its limits.
# * Target, start pose and timing: the slide is >= 15 cm over the body's top and across the
#   stiffness variation's maximum (x = 0.46 .. 0.62 m: k from 0.78 k0 to 1.3 k0 at x = 0.575 m and
#   back to 1.17 k0). Both ends are bounds: the landing's normal within 10 deg of the probe over
#   the patients the certification covers, and beyond x = 0.633 m, with the probe tilted 30 deg,
#   the flange 0.2 m back along it takes the arm to the end of its reach, where the lift-off's
#   transient accelerates joints 2 and 4 beyond their limits. Hence the approach along the
#   planned landing's normal (a vertical approach along the line to ds.goal lands where the
#   patient's height and radius put the skin, 0.42-0.51 m over the certified set, so the first
#   touch tilts up to 17 deg and the far end lies beyond the reach), the path's end by its length
#   (scan.length) and the null-space posture (the controller's robot.q_start) a probe-down pose
#   over the slide's far half, tip at (0.55, 0.05, 0.1229) m, held at robot.K_null = 12 N m/rad:
#   with the start pose at the default 3 N m/rad the lift-off at the far end reaches 2.4 times
#   joint 4's acceleration limit; the posture's pull at the start is joint 7's largest
#   acceleration (0.79). The approach at 15 mm/s head-on: at 30 mm/s along the normal the impact
#   takes the wrist (joint 6) to 1.24 of its acceleration limit, at 20 mm/s to 1.14.
# * Torque loop at 1 kHz (controller.inner_rate): the robot's joint-torque interface (Panda FCI
#   1 kHz); the planner stays at the paper's 100 Hz.
# * Probe: a rigid 0.4 kg probe and holder on the flange (the plant's probe.mass default), whose
#   weight the flange F/T sensor reads; the controller takes it off (sensor.load_mass) and carries
#   it in its gravity torque (robot.load_mass) (docs/design.md, The probe's mass).
# * Tissue: Hunt-Crossley F = k d^n (1 + c d_dot), k0 = 6000 N/m^1.5, n = 1.5, c = 5 s/m, so
#   k_eff = 1.5 k0 d^0.5 = 714 / 847 / 947 N/m and c_eff = c F_d = 15 / 25 / 35 N s/m at 3 / 5 / 7 N
#   (published soft-tissue ranges 0.8-1.6 kN/m, 15-40 N s/m); stiffness varies +-30 % along x.
# * F/T low-pass 4 Hz (sensor.cutoff): the planner samples the force at 100 Hz and the Hunt-Crossley
#   damping makes the sampled force loop delayed velocity feedback (K_r c_eff = 1.5-3.5 > 1);
#   unfiltered the reduced loop (`cosim stability liver-scan`, at first contact, 5 N) is unstable
#   with K_r = 0.1 (spectral radius 2.56) and the run rings; with 4 Hz it is stable up to K_r 0.37
#   in the small, and first contact through the torque-rate limit rings from K_r 0.207 by the model
#   (a still patient and a massless probe: 0.244, while runs over seeds 1-3 ring from 0.18-0.20: on
#   the approach along the planned normal the model is not conservative) (docs/design.md,
#   Stability analysis of a scenario).
#   Noise 0.05 N, drift 0.02 N/sqrt(s); the rest from the sensor class sensor.model = ati-mini45
#   (plant/sensor.py): quantisation to 1/16 N and 1/752 N m, torque noise 1/1504 N m, no bias, no
#   delay (tared).
# * Breathing (docs/design.md, A breathing patient): the skin moves out along its normal by up to
#   tissue.breathing_amplitude = 8 mm (peak to peak) at 0.25 Hz, +-10 % from breath to breath, in
#   the 5-15 mm at 12-20 breaths a minute reported for the abdomen; the controller does not know
#   it, its force loop follows it. Off: --set components.plant.parameters.tissue.breathing_amplitude=0.
# * Energy: the robot has given the tissue 0.023-0.028 / 0.041-0.044 / 0.059-0.062 J at 3 / 5 / 7 N
#   by the end (at 5 N up to 0.087 J during the scan): friction over the slide dissipates 0.082 J,
#   the breathing surface's work the rest; the criteria ask for it within a budget of 0.5 J
#   (passivity.budget_J, docs/design.md, Passivity with storage).
# Full runs over the noise seeds 1-5 (`cosim run liver-scan --seeds 5 [--set
# ...force.setpoints=3|7]`), 3 / 5 / 7 N, breathing, the 0.4 kg probe, the ATI sensor, every seed
# passing every criterion: contact at 3.86 s (x = 0.460 m), sliding segment 4.62-4.63 s to
# 12.5-12.8 s (the path covered); force error over it RMS mean 0.075 / 0.086 / 0.099 N (worst seed
# 0.113 / 0.125 / 0.138 N), max worst 0.25 / 0.41 / 0.55 N; slid 15.5 cm (net chord) at 19-20 mm/s
# mean, no contact loss; first-contact overshoot worst 0.22 / 0.35 / 0.53 N; impact 15 mm/s;
# largest utilisations: torque 0.67 (joint 2), torque rate 0.75 (the clip), joint acceleration
# 0.85 (joint 6 in the force ramp; joint 7 0.79 at the start, the posture's pull), velocity 0.27,
# joint position 0.75 (joint 4, the start pose). The probe's tilt from the skin normal while in
# contact (probe_tilt_max_deg, criterion <= 10 deg; plant.probe.axis against plant.contact.normal)
# is 0.1 deg at the first touch and at most 4.70 / 4.09 / 3.78 deg (seed 1, as the slide starts;
# the other seeds 1.6-3.2 deg); held at its start orientation (orient.follow false) it reaches 39
# deg at the slide's far end and fails on the tilt alone (tests/controller/test_follow_skin.py).
# `cosim certify liver-scan` over the patients of its uncertainty: section: docs/scenarios.md,
# Certification of liver-scan.
# The same verdict on every criterion at steps of 2, 1, 0.5 and 0.25 ms (docs/design.md, Results
# under step refinement). tests/scenarios/test_liver_scan*.py.
name: liver-scan
description: "Panda scans a curved abdomen within its limits: approach along the skin normal at 15 mm/s, press F_d = 5 N (3 or 7 N by --set), slide 15.5 cm at ~20 mm/s over the top of a breathing abdomen, the probe along the skin normal, lift off."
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
        tissue.breathing_amplitude: 0.008  # m, skin excursion along its normal, peak to peak (see header)
        tissue.breathing_rate: 0.25      # Hz, 15 breaths a minute
        tissue.breathing_rate_jitter: 0.1       # breath-to-breath relative std
        tissue.breathing_amplitude_jitter: 0.1  # breath-to-breath relative std
        sensor.model: ati-mini45         # the class's bias, quantisation (1/16 N, 1/752 N m) and delay; the three below override it
        sensor.noise_std: 0.05           # N
        sensor.drift_rate: 0.02          # N/sqrt(s)
        sensor.cutoff: 4.0               # Hz, F/T low-pass (the damped contact sampled at 100 Hz needs it, see header)
        sensor.seed: 1
        plant.substeps: 1
        robot.q_start[1]: 0.0592          # rad: tip at W (0.452, 0.05, 0.1961) m, the probe along the planned landing's inward normal, 5 cm above it (see header)
        robot.q_start[2]: 0.3772
        robot.q_start[3]: 0.0603
        robot.q_start[4]: -2.6301
        robot.q_start[5]: 0.0053
        robot.q_start[6]: 2.4131
        robot.q_start[7]: 0.78
    controller:
      fmu: fmus/Controller.fmu
      block: controller.block:ControllerBlock
      use: block
      step_multiple: 1                   # stepped at 1 kHz: the torque loop runs at controller.inner_rate, the planner at controller.rate
      parameters:
        controller.mode: torque
        sensor.load_mass: 0.4            # kg, the probe below the flange F/T sensor: its weight taken off the reading
        robot.load_mass: 0.4             # kg, the probe in the gravity torque (robot.load_com 0.1 m)
        controller.rate: 100.0           # Hz
        ds.kind: line
        ds.goal[1]: 0.79                 # m, inside the body (see header)
        ds.goal[2]: 0.05
        ds.goal[3]: -0.05
        ds.approach_shift[1]: -0.314     # m: the approach's target ds.goal + this, 10 cm inside the planned landing along its normal (see header)
        ds.approach_shift[2]: 0.0
        ds.approach_shift[3]: 0.098
        ds.approach_speed: 0.015         # m/s, nominal DS bound in free space: the probe meets the skin head-on at 15 mm/s
        ds.scan_speed: 0.012             # m/s, nominal DS bound in contact (slides at ~21 mm/s)
        ds.speed_max: 0.05               # m/s, bound of the planner output xi_a_dot
        sensor.tare_time: 0.5            # s, held still at the start: the sensor's zero averaged and taken off (see header)
        scan.length: 0.155               # m, the path: lift off once the tip is this far from the slide's start (see header)
        scan.lift_off_time: 15.0         # s, the scan's latest end
        scan.lift_off_speed: 0.01        # m/s, along the outward normal (see header)
        scan.lift_off_distance: 0.03     # m, then the probe is held clear of the skin
        scan.settle_time: 0.0            # s, the sliding segment from the end of the F_d ramp (see header)
        robot.q_start[1]: 0.055          # rad, null-space posture: the tip at W (0.55, 0.05, 0.1229) m, probe down, the slide's far half (see header)
        robot.q_start[2]: -0.0953
        robot.q_start[3]: 0.0361
        robot.q_start[4]: -2.1961
        robot.q_start[5]: -0.0046
        robot.q_start[6]: 2.2914
        robot.q_start[7]: 0.78
        robot.K_null: 12.0               # N m/rad, the posture held against the tilted probe's reach (see header)
        orient.follow: true              # the probe follows the skin normal estimated from the measured force
        orient.friction: 0.1             # the friction the estimate adds back (the tissue's 0.1: a calibrated coefficient)
        orient.filter_time: 0.1          # s, the normal estimate's low-pass: the tilt within 5 deg as the slide starts (see header)
        ds.Q[1]: 3.0                     # 1/s
        ds.Q[2]: 3.0
        ds.Q[3]: 3.0
        adapt.K_r: 0.1                   # m/(N s), Table I K_f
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
  stop_time: 17.0
  step_size: 0.001
  master: gauss-seidel
  extrapolation: constant
record: []
seeds: [components.plant.parameters.sensor.seed]   # the noise seeds of `cosim run --seeds N`
metrics:
  setpoint_step_min_N: 0.5         # N: the F_d ramp (<= 0.14 N per 10 ms planner sample) is not a setpoint change
uncertainty:                       # the patients `cosim certify liver-scan` certifies over (docs/scenarios.md, Certification)
  parameters:
    components.plant.parameters.tissue.stiffness:
      dist: "uniform(4500, 12000)"     # N/m^1.5
      why: "k_eff = 1.5 k0^(2/3) F^(1/3) = 0.69-1.3 kN/m at 5 N, within the published soft-tissue contact stiffness 0.8-1.6 kN/m (header) and below it for a soft patient"
    components.plant.parameters.tissue.damping:
      dist: "uniform(3, 8)"            # s/m
      why: "c_eff = c F_d = 15-40 N s/m at 5 N: the published soft-tissue damping range (header)"
    components.plant.parameters.tissue.friction:
      dist: "uniform(0.05, 0.15)"
      why: "gel-lubricated skin: friction coefficients of wet or lubricated skin against smooth probes of about 0.05-0.15 (the nominal 0.1)"
    components.plant.parameters.tissue.abdomen_radius:
      dist: "uniform(0.22, 0.28)"      # m
      why: "adult abdomen: the cylinder's radius +-3 cm about the nominal 0.25 m"
    components.plant.parameters.tissue.abdomen_center[1]:
      dist: "uniform(0.49, 0.51)"      # m
      why: "the patient placed on the table to +-1 cm along the scan"
    components.plant.parameters.tissue.abdomen_center[3]:
      dist: "uniform(-0.11, -0.09)"    # m
      why: "the patient's height above the table to +-1 cm"
    components.plant.parameters.tissue.breathing_amplitude:
      dist: "uniform(0.005, 0.012)"    # m, peak to peak
      why: "abdominal skin excursion 5-15 mm in calm breathing (header); to 12 mm: a patient asked to breathe calmly"
    components.plant.parameters.tissue.breathing_rate:
      dist: "uniform(0.2, 0.333)"      # Hz
      why: "12-20 breaths a minute at rest (header)"
    components.plant.parameters.sensor.noise_std:
      dist: "uniform(0.03, 0.08)"      # N
      why: "F/T sensor noise about the nominal 0.05 N (a wrist F/T sensor's resolution 0.02-0.1 N)"
    components.plant.parameters.probe.mass:
      dist: "uniform(0.37, 0.43)"      # kg
      why: "the probe and holder weighed to +-30 g: the plant's mass against the 0.4 kg the controller carries (robot.load_mass, sensor.load_mass)"
    components.plant.parameters.sensor.force_bias[1]:
      dist: "uniform(-0.3, 0.3)"       # N
      why: "an F/T sensor's zero off by a few tenths of a newton between tares (thermal drift, a mounting load); the controller's tare takes a constant one off"
    components.plant.parameters.sensor.force_bias[2]:
      dist: "uniform(-0.3, 0.3)"       # N
      why: "as force_bias[1]"
    components.plant.parameters.sensor.force_bias[3]:
      dist: "uniform(-0.3, 0.3)"       # N
      why: "as force_bias[1]"
    components.plant.parameters.sensor.delay:
      dist: "choice(0, 1, 2)"          # plant steps of 1 ms
      why: "the reading arriving in the same 1 kHz cycle or one or two later (an F/T sensor read over a fieldbus beside the robot's own 1 kHz loop)"
  seeds: [components.plant.parameters.sensor.seed, components.plant.parameters.tissue.breathing_seed]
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
  - {metric: probe_tilt_max_deg, max: 10.0, why: "imaging: the probe's axis within 10 deg of the skin normal while in contact"}
  - {metric: withdrawal_force_excess_max_N, max: 1.0, why: "lift-off unloads the tissue: it never presses harder than the scan"}
