# Liver ultrasound scan (paper Sec. V, Fig. 7-9) on the 7-DOF Franka Panda (standing in for Baxter).
# Straight-line DS (eq. 40, Q = diag(3,3,3)) from the start pose above the abdomen to a target below
# the skin; the adaptive DS modulates x and z only (as in the paper) so the probe presses with F_d
# along the surface normal and slides over the body. Table I gains unchanged (gamma, Delta_1,
# delta_p, delta_r, betas, nus, K_f = K_r = 0.1, K_u = 0.5), planner (control) at the paper's 100 Hz.
# F_d: 5 N by default; 3 and 7 N with --set components.controller.parameters.force.setpoints=3
#
# Deviations from the paper, and why (stability numbers: `cosim stability liver-scan --grid
# cutoff=2:30:8`, which models this F/T filter per 1 ms plant step; full runs with `cosim run`):
# * Target [0.66, 0.10, 0.03] m instead of [0.75, 0.16, 0.05]: the paper's target lies outside the
#   abdomen placed in the Panda's workspace (cylinder axis along y at x = 0.5 m, z = -0.1 m,
#   R = 0.25 m). This one is 4.4 cm below the skin, down the far flank of the body: the probe meets
#   the skin at x = 0.57 m and slides 11 cm over the body (to x = 0.69 m) through the stiffness
#   variation before it settles, as in the paper's Fig. 7 (approach, compliant slide, convergence).
# * Torque loop at 1 kHz (controller.inner_rate, block default): it stands for the robot's
#   joint-torque interface (Panda FCI 1 kHz; Baxter's torque mode likewise runs far above the
#   planner). The planner, which carries the paper's adaptive DS and Table I gains, stays at 100 Hz.
# * Tissue unchanged: Hunt-Crossley F = k d^n (1 + c d_dot), k0 = 6000 N/m^1.5, n = 1.5, c = 5 s/m,
#   so k_eff = 1.5 k0 d^0.5 = 714 / 847 / 947 N/m and c_eff = c F_d = 15 / 25 / 35 N s/m at
#   3 / 5 / 7 N (the published soft-tissue ranges 0.8-1.6 kN/m and 15-40 N s/m, docs/design.md);
#   stiffness varies +-30 % along the scan.
# * F/T low-pass 4 Hz (first order, sensor.cutoff): the planner samples the force at
#   100 Hz and the Hunt-Crossley damping makes the sampled force loop delayed velocity feedback
#   (K_r c_eff = 1.5-3.5 > 1). Unfiltered, the reduced loop (servo plant) at 100 Hz is unstable with
#   Table I K_r = 0.1: spectral radius 1.58 / 2.17 / 2.69 at 3 / 5 / 7 N, critical K_r 0.055 /
#   0.038 / 0.030 (Gauss-Seidel). With the low-pass the critical K_r is 0.22 / 0.14 / 0.10 at
#   20 Hz, 0.65 / 0.39 / 0.29 at 8 Hz and 1.09 / 0.85 / 0.61 at 4 Hz; as configured the spectral
#   radius is 0.94 (the tangential DS mode 1 - 2 Q H; the force mode lies well inside) at all three
#   forces. Under Jacobi (a whole planner-step delay) the 4 Hz critical K_r is 0.14 / 0.12 / 0.10.
#   The full Panda run is less forgiving than the reduced probe servo: at 20 Hz it oscillates
#   at the 50 Hz Nyquist (true force 0..13 N, RMS error 4.8 N), at 8 Hz it holds K_r = 0.1 but
#   oscillates at 50 Hz at K_r = 0.2 (7 N); at 4 Hz it holds K_r = 0.3 at 7 N (RMS 0.05 N), a gain margin of
#   >= 3 for Table I K_r. A real Mini45 is read through a filtered interface; 4 Hz is far above
#   the scan's force content (stiffness changes over 0.3 m at < 0.3 m/s; breathing in a real scan ~0.3 Hz).
#   Alternative with the 8 Hz filter: c = 3 s/m (c_eff 9-21 N s/m), margin ~2 at 7 N.
#   Noise 0.05 N, drift 0.02 N/sqrt(s) kept.
# * Contact transition: force.ramp_time = 0.5 s (controller parameter, default 0 = step): F_d rises
#   linearly from 0 over 0.5 s after first contact. The probe meets the skin at the DS speed; with a
#   step to F_d the impact peak reached 44 N at 5 N (4 Hz filter), over the 30 N safety limit;
#   with the ramp it is 7.7 / 7.7 / 9.1 N at 3 / 5 / 7 N.
# Full 6 s runs (`cosim run liver-scan [--set ...force.setpoints=3|7]`), from 1 s after first contact
# (0.30 s) to the end: RMS force error 0.075 / 0.078 / 0.079 N, max 0.14 / 0.15 / 0.16 N at
# 3 / 5 / 7 N; |e_1| <= 0.022 m < gamma = 0.05 m over the whole run (barrier margin >= 0.028 m);
# contact-force peak at first contact 8.4 / 9.0 / 13.9 N. tests/test_paper_cases.py (short: 4 s).
name: liver-scan
description: "Paper Sec. V: Panda scans a curved abdomen at F_d = 5 N (3 or 7 N by --set), tan-BLF control at 100 Hz."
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
        sensor.noise_std: 0.05           # N
        sensor.drift_rate: 0.02          # N/sqrt(s)
        sensor.cutoff: 4.0               # Hz, F/T low-pass (the damped contact sampled at 100 Hz needs it, see header)
        sensor.seed: 1
        plant.substeps: 1
    controller:
      fmu: fmus/Controller.fmu
      block: controller.block:ControllerBlock
      use: block
      step_multiple: 1                   # stepped at 1 kHz: the torque loop runs at controller.inner_rate, the planner at controller.rate
      parameters:
        controller.mode: torque
        controller.rate: 100.0           # Hz
        ds.kind: line
        ds.goal[1]: 0.66                 # m
        ds.goal[2]: 0.10
        ds.goal[3]: 0.03
        ds.Q[1]: 3.0                     # 1/s
        ds.Q[2]: 3.0
        ds.Q[3]: 3.0
        adapt.K_r: 0.1                   # m/(N s), Table I K_f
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
  stop_time: 6.0
  step_size: 0.001
  master: gauss-seidel
  extrapolation: constant
record: []
metrics:
  setpoint_step_min_N: 0.5         # N: the F_d ramp (<= 0.14 N per 10 ms planner sample) is not a setpoint change
safety:                            # watched by the master every communication step (cosim/master/safety.py)
  max_contact_force_N: 30.0        # N, on plant.contact.force_normal (abdominal scanning ~20-35 N, docs/design.md)
  barrier_margin_min_m: 0.0        # m, on controller.blf.margin (tan-BLF feasibility)
  action: retract                  # withdraw along the outward normal (controller input safety.retract) ...
  retract_time_s: 0.5              # ... for 0.5 s, then stop
criteria:                          # acceptance (cosim/results/criteria.py): `cosim run` exits 3 when one fails
  - {metric: force_rms_error_N, max: 1.0, why: "Fig. 8-9: F_d tracked within 1 N during the slide"}
  - {metric: force_within_1N_fraction, min: 0.95, why: "Fig. 8-9: force error within 1 N"}
  - {metric: force_error_oscillation_amplitude_N, max: 0.5, why: "stable: no sustained force oscillation"}
  - {metric: force_error_sign_change_rate_Hz, max: 5.0, why: "stable: the error does not alternate like a limit cycle"}
  - {metric: passivity_verdict, equals: passive, why: "passive at the probe-tissue port: delivered energy within the tank budget (docs/design.md)"}
  - {metric: barrier_margin_min_m, min: 0.0, why: "eq. 3-4, Table I gamma: the tan-BLF constraint holds"}
  - {metric: max_contact_force_N, max: 20.0, why: "clinical: abdominal scans at 20-35 N at most; the lower end"}
