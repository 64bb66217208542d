# Paper case 1 (Fig. 4): stability of the adaptive DS in an unknown bounded force field.
# DS1 (eq. 34) or DS2 (eq. 35) from (3.0, 1.0) m towards the origin, through the radial field of
# eq. 36 (resolved: F = K_e (R_0 - r)^2 e_r for r < R_0, zero outside; K_e = 8 N/m^2, R_0 = 2 m),
# F_d = 8 N, ideal tracking. Gain sets (K_r, K_u) of the paper: small (0.15, 0.08),
# medium (0.5, 0.5, the default here), large (0.6, 1.1); choose with
#   cosim run case1 --set components.controller.parameters.adapt.K_r=0.15 \
#                   --set components.controller.parameters.adapt.K_u=0.08
# and DS2 with --set components.controller.parameters.ds.kind=ds2.
# Deviations from the paper: eq. 36 is garbled, so the field is the resolved radial one above;
# "ideal tracking" is a 0.5 kg probe on a stiff PD servo (20 kN/m, 200 N s/m, plant substeps 2);
# the contact threshold is 0.05 N so that F_d = 8 N is active on entering the field; the metrics are
# judged from first contact (settle_after_contact_s = 0, transient included). Planner at 100 Hz as
# in the paper. Full 10 s runs (RMS force error from first contact, settle time into 1 N):
#   DS1 (0.15, 0.08) 0.935 N, 0.42 s | (0.5, 0.5) 0.628 N, 0.14 s | (0.6, 1.1) 0.601 N, 0.12 s
#   DS2 (0.15, 0.08) 0.884 N, 0.34 s | (0.5, 0.5) 0.614 N, 0.12 s | (0.6, 1.1) 0.591 N, 0.11 s
# all stable, the small set with the larger error (as Fig. 4); tests/scenarios/test_paper_cases.py.
name: case1
description: "Paper case 1: DS1/DS2 through a bounded force field, F_d = 8 N, gain sets small/medium/large (ideal tracking)."
system:
  components:
    plant:
      fmu: fmus/PlantProbe.fmu
      block: plant.block:ProbePlant
      use: block
      step_multiple: 1
      parameters:
        tissue.environment: force_field
        tissue.field_gain: 8.0           # K_e, N/m^2
        tissue.field_radius: 2.0         # R_0, m
        tissue.field_center[1]: 0.0      # m
        tissue.field_center[2]: 0.0      # m
        probe.mass: 0.5                  # kg
        servo.stiffness: 20000.0         # N/m, stiff servo = ideal tracking
        servo.damping: 200.0             # N s/m
        probe.position_start[1]: 3.0     # m: start outside the field
        probe.position_start[2]: 1.0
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
        ds.kind: ds1                     # ds1 (eq. 34) | ds2 (eq. 35)
        ds.plane: xy
        adapt.K_r: 0.5                   # m/(N s)
        adapt.K_u: 0.5
        adapt.mask[1]: 1.0
        adapt.mask[2]: 1.0
        adapt.mask[3]: 0.0
        force.setpoints: "8"             # N
        force.setpoint_period: 1000.0    # s (a single setpoint)
        force.schedule_from_contact: false
        force.contact_threshold: 0.05    # N: the field is entered with F_d = 8 N active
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
  stop_time: 10.0
  step_size: 0.001
  master: gauss-seidel
  extrapolation: constant
record: []
metrics:
  settle_after_contact_s: 0.0      # judge the whole passage through the field, transient included
  contact_threshold_N: 0.05        # N
safety:                            # watched by the master every communication step (cosim/master/safety.py)
  max_contact_force_N: 30.0        # N, on plant.contact.force_normal (abdominal scanning: ~20-35 N)
  barrier_margin_min_m: 0.0        # m, on controller.blf.margin (tan-BLF feasibility)
  action: stop
criteria:                          # acceptance (cosim/results/criteria.py): `cosim run` exits 3 when one fails
  - {metric: force_settle_time_s, max: 0.5, why: "Fig. 4: into 1 N within 0.5 s of contact (0.11-0.42 s)"}
  - {metric: barrier_margin_min_m, min: 0.0, why: "eq. 3-4: the tan-BLF constraint |e_1| < gamma holds"}
  - {metric: max_contact_force_N, max: 30.0, why: "clinical: abdominal contact up to about 20-35 N"}
  - {metric: force_error_oscillation_amplitude_N, max: 0.5, why: "stable: no sustained force oscillation"}
