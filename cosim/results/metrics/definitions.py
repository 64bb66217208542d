"""Every key of ``metrics.json``: its unit, the family that computes it, a one-line summary (the
report's table) and its definition (the user guide, ``docs/metrics.md``, generated from here).

A key that does not apply to a run is ``null`` in ``metrics.json``, never missing. The order here
is the order of the keys in ``metrics.json`` and in the report. Adding a metric is an entry here
and its computation in its family's module (``cosim/results/metrics/<family>.py``).
"""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Metric", "METRICS", "METRIC_KEYS", "FAMILIES", "definition"]


@dataclass(frozen=True)
class Metric:
    """One ``metrics.json`` key.

    ``unit`` is SI (``1`` for a ratio, empty for text, flags and structures); ``family`` names the
    module of :mod:`cosim.results.metrics` that computes it (``criteria``: the verdict of
    :mod:`cosim.results.criteria`); ``summary`` is the report's one line, ``definition`` the guide's.
    """
    key: str
    unit: str
    family: str
    summary: str
    definition: str


#: the families in the order they are computed (each module's ``compute`` fills its keys)
FAMILIES: tuple[str, ...] = ("run", "force", "tracking", "energy", "oscillation", "scan", "contact",
                             "limits", "criteria")

_E = "e = F_e − F_d along the normal"

METRICS: tuple[Metric, ...] = (
    # -- the master's statistics
    Metric("status", "", "run", "ok or failed", "`ok` or `failed`"),
    Metric("master", "", "run", "coupling scheme", "`gauss-seidel` or `jacobi`"),
    Metric("step_size_s", "s", "run", "communication step", "the base communication step"),
    Metric("sim_time_s", "s", "run", "simulated time", "simulated time"),
    Metric("wall_time_s", "s", "run", "wall-clock time of the run",
           "wall-clock time of the simulation loop"),
    Metric("realtime_factor", "1", "run", "simulated s per wall s", "simulated s per wall s"),
    Metric("setup_wall_s", "s", "run", "wall-clock time of the run's start-up",
           "wall-clock time from the run's start to the simulation loop's: loading the scenario, the "
           "stability prediction when asked, building and checking the system"),
    Metric("steps", "", "run", "communication steps", "communication steps done"),
    # -- force tracking over the evaluation window
    Metric("force_rms_error_N", "N", "force", "RMS of F_e − F_d along the normal, evaluation window",
           f"sqrt(mean(e²)) of {_E}, evaluation window"),
    Metric("force_abs_error_p95_N", "N", "force", "95th percentile of |F_e − F_d|, evaluation window",
           "95th percentile of abs(e), evaluation window"),
    Metric("force_settle_time_s", "s", "force", "per setpoint change: time until |error| ≤ band and stays",
           "one per setpoint change of F_d (a jump beyond `setpoint_step_min_N`; the start of a "
           "ramp from 0, F_d set at contact to the force met, is none): time until abs(e) ≤ `settle_band_N` and stays "
           "(null: never)"),
    Metric("force_within_1N_fraction", "1", "force", "fraction of window samples with |F_e − F_d| ≤ 1 N",
           "fraction of window samples with abs(e) ≤ 1 N"),
    Metric("contact_transition_force_error_max_N", "N", "force",
           "max |F_e − F_d| from first contact to the sliding segment (impact and force ramp)",
           "max of abs(e) over the contact transition (phase 1: from first contact to the sliding "
           "segment, the impact and the force ramp)"),
    Metric("first_contact_overshoot_N", "N", "force",
           "max F_e over the contact transition less the first setpoint",
           "max of F_e over the contact transition less F_d at its end (the first setpoint): how far "
           "the first contact presses beyond the force asked for"),
    Metric("withdrawal_force_excess_max_N", "N", "force",
           "max of F_e − F_d before the lift-off, during the withdrawal",
           "max over the withdrawal (phase 3: the commanded lift-off or a safety retract) of "
           "F_e − F_d,0, F_d,0 the desired force just before it (0 when it only unloads)"),
    # -- the BLF's tracking error
    Metric("tracking_error_max_m", "m", "tracking", "max over run and axes of |e₁|",
           "max over run and axes of abs(e_1) (BLF tracking error)"),
    Metric("barrier_margin_min_m", "m", "tracking", "min over run and axes of γ − |e₁| (< 0: violated)",
           "min over run and axes of γ_i − abs(e_1i); < 0: the barrier was violated"),
    # -- energy: the observer's view, then the true port
    Metric("po_energy_J", "J", "energy",
           "the observer's view: ∫P_tot dt (eq. 28: commanded velocities, filtered force, planner rate)",
           "**the observer's view**: ∫ P_tot dt of the controller's passivity observer (eq. 27–28: "
           "commanded velocities, filtered force, planner rate); not a physical energy"),
    Metric("max_contact_force_N", "N", "force", "max |F| of the tissue contact force",
           "max over the run of abs(F) of the tissue force"),
    Metric("port_energy_delivered_J", "J", "energy",
           "true port energy the probe delivered to the tissue, −∫ξ̇·F_e dt, at the end",
           "E_out(T) = −∫ ξ̇·F_e dt: true energy the probe delivered to the tissue (plant's velocity "
           "and contact force, integrated at the plant's step)"),
    Metric("port_energy_delivered_max_J", "J", "energy", "its maximum over the run",
           "max over t of E_out(t)"),
    Metric("robot_kinetic_energy_max_J", "J", "energy", "max kinetic energy of robot and probe",
           "max over t of T(t), the kinetic energy of robot and probe (`plant.energy.kinetic`)"),
    Metric("environment_stored_energy_J", "J", "energy", "tissue's elastic energy at the end",
           "the tissue's elastic energy at the end (`plant.contact.stored_energy`)"),
    Metric("environment_dissipated_J", "J", "energy", "dissipated by friction and the tissue's damping",
           "friction plus the tissue's damping, each integrated by the plant from its own term"),
    Metric("environment_friction_J", "J", "energy", "dissipated by friction on the skin",
           "energy friction dissipated (`plant.contact.friction_energy`)"),
    Metric("environment_damping_J", "J", "energy", "dissipated by the tissue's damping",
           "energy the tissue's damping dissipated (`plant.contact.damping_energy`)"),
    Metric("environment_field_work_J", "J", "energy",
           "work of the tissue's non-conservative part on the probe",
           "work of the tissue's non-conservative part on the probe (`plant.contact.field_work`): a "
           "stiffness that varies along the surface, or a force that is no gradient (case 2's object)"),
    Metric("environment_breathing_work_J", "J", "energy",
           "energy the breathing skin gave the contact",
           "energy the patient's breathing gave the contact (`plant.contact.breathing_work`, the "
           "trapezoid of F_n s_dot; 0 for a still patient)"),
    Metric("energy_balance_residual_J", "J", "energy", "what the tissue's energy balance leaves",
           "W + breathing work − Δstored − friction − damping + field work at the end: the "
           "integration's error, a figure to read, not zero by construction"),
    Metric("passivity_budget_J", "J", "energy", "B: the energy budget the scenario states (0: none)",
           "B, the energy budget the scenario states (`passivity.budget_J`, 0 by default)"),
    Metric("passivity_margin_min_J", "J", "energy",
           "min over t of S(0) + B − S(t) − W(t) (< 0: the claim fails)",
           "min over t of S(0) + B − S(t) − W(t), S = kinetic energy of robot and probe + the "
           "controller's tank level (0 with the tank off), W the energy delivered to the tissue"),
    Metric("passivity_verdict", "", "energy", "passive, or within / beyond an energy budget of B J",
           "`passive` if that margin never falls below 0 with B = 0 (`not passive` else); with B > 0 "
           "`within an energy budget of B J` or `beyond an energy budget of B J`; null without the "
           "kinetic energy"),
    Metric("force_below_desired_fraction", "1", "energy", "fraction of contact samples with F_e < F_d",
           "fraction of contact samples (from first contact) with F_e < F_d; near equilibrium the "
           "observer's P_tot ≈ −K_r F_d e_f is positive exactly there, so this is *not* a passivity figure"),
    # -- oscillation of the force error over the evaluation window
    Metric("force_error_dominant_frequency_Hz", "Hz", "oscillation",
           "largest spectral peak of F_e − F_d, evaluation window",
           "frequency of the largest peak of the amplitude spectrum of e (mean removed, Hann window), "
           "evaluation window"),
    Metric("force_error_oscillation_amplitude_N", "N", "oscillation", "amplitude of that peak",
           "amplitude of that peak (a sine of amplitude A reads A)"),
    Metric("force_error_peak_to_floor", "1", "oscillation",
           "that peak over the spectrum around it (a clean limit cycle: 100 and more)",
           "that amplitude over the median amplitude from a quarter to four times the peak's "
           "frequency: a clean limit cycle stands two to three orders of magnitude above its "
           "surroundings, the loop's response to sensor noise one, a loop gone broadly unstable "
           "may be low too (its size shows in the amplitude)"),
    Metric("force_error_noise_N", "N", "oscillation", "RMS of F_e − F_d besides the dominant line",
           "RMS of e with the dominant peak's band (0.8 to 1.25 times its frequency) removed, "
           "evaluation window"),
    Metric("force_error_sign_change_rate_Hz", "1/s", "oscillation",
           "sign changes of F_e − F_d per s (hysteresis scaled to the noise)",
           "sign changes of e per s, with a hysteresis of ±3 force_error_noise_N held within 0.1 to "
           "0.5 N: twice the frequency of a sustained oscillation that stands out of the noise, near "
           "0 for noise"),
    # -- the sliding segment of a scan
    Metric("scan_start_s", "s", "scan", "start of the sliding segment (shaded in the plots)",
           "start of the sliding segment: where `controller.scan.sliding` is 1 (shaded in the "
           "report's force plots)"),
    Metric("scan_end_s", "s", "scan", "end of the sliding segment", "end of the sliding segment"),
    Metric("scan_force_rms_error_N", "N", "scan", "RMS of F_e − F_d along the normal while sliding",
           "RMS of abs(F_e − F_d) over the sliding segment"),
    Metric("scan_force_max_error_N", "N", "scan", "max |F_e − F_d| while sliding",
           "max of abs(F_e − F_d) over the sliding segment"),
    Metric("scan_distance_m", "m", "scan", "net progress while sliding in contact (start to end)",
           "straight distance between the tip's positions at the first and the last in-contact sample "
           "of the segment: the net progress, a lower bound of the arc scanned, which jitter does not "
           "lengthen"),
    Metric("scan_speed_mean_m_s", "m/s", "scan", "mean tangential tip speed in contact while sliding",
           "mean tangential sliding speed in the segment"),
    Metric("scan_speed_max_m_s", "m/s", "scan", "max tangential tip speed in contact while sliding",
           "max tangential sliding speed in the segment"),
    Metric("scan_contact_losses", "1", "scan", "contact losses while sliding",
           "number of contact losses in the segment"),
    Metric("scan_contact_loss_time_s", "s", "scan", "time out of contact while sliding",
           "total duration of contact losses in the segment"),
    # -- what the patient feels of the contact
    Metric("impact_speed_m_s", "m/s", "contact", "tip speed into the surface at first contact",
           "max(0, −v·n) at the first in-contact sample (n the outward normal; the whole speed "
           "without normal columns)"),
    Metric("indentation_max_m", "m", "contact", "largest indentation of the tissue",
           "max over the run of the tissue's indentation (`plant.contact.penetration`)"),
    Metric("tangential_force_max_N", "N", "contact", "largest shear force on the skin",
           "max over the in-contact samples of abs(F − (F·n) n), the contact force tangential to the "
           "surface"),
    Metric("probe_tilt_max_deg", "deg", "contact", "largest tilt of the probe from the skin's normal",
           "max over the in-contact samples before the commanded withdrawal of the angle between "
           "the probe's axis (`plant.probe.axis`, flange to tip) and the inward surface normal"),
    # -- the robot's limits
    Metric("joint_position_utilisation_max", "1", "limits",
           "per joint: max |q − middle| / half range (1 at an end)",
           "per joint, max over the run of abs(q − middle of its range) / half its range: 1 at an end "
           "(the Panda's limits, `robots/panda.py`)"),
    Metric("joint_velocity_utilisation_max", "1", "limits", "per joint: max |q̇| / q̇_max (Panda limits)",
           "per joint, max over the run of abs(qd)/qd_max (the Panda's limits, `robots/panda.py`)"),
    Metric("joint_acceleration_utilisation_max", "1", "limits",
           "per joint: max |q̈| / q̈_max over the robot's cycle",
           "per joint, max over the run of abs(qdd)/qdd_max, qdd over the robot's 1 ms cycle"),
    Metric("joint_jerk_utilisation_max", "1", "limits", "per joint: max jerk / jerk_max over the robot's cycle",
           "per joint, max over the run of abs(jerk)/jerk_max over the robot's cycle (bounds Franka's "
           "motion generators; under torque control it follows from the torque rate)"),
    Metric("joint_torque_utilisation_max", "1", "limits", "per joint: max |τ| / τ_max (Panda limits)",
           "per joint, max over the run of abs(tau)/tau_max (the Panda's limits, `robots/panda.py`)"),
    Metric("joint_torque_rate_utilisation_max", "1", "limits",
           "per joint: max |τ̇| / τ̇_max over the robot's cycle",
           "per joint, max over the run of abs(tau(t) − tau(t − T)) / (T tau_rate_max), T the robot's "
           "1 ms cycle: the rate Franka's torque interface checks, whatever the co-simulation step"),
    Metric("cartesian_velocity_utilisation_max", "1", "limits", "max tip speed / 1.7 m/s",
           "max over the run of the tip's speed over Franka's Cartesian limit"),
    Metric("cartesian_acceleration_utilisation_max", "1", "limits", "max tip acceleration / 13 m/s²",
           "max over the run of the tip's acceleration over the robot's cycle, over its limit"),
    Metric("cartesian_jerk_utilisation_max", "1", "limits", "max tip jerk / 6500 m/s³",
           "max over the run of the tip's jerk over the robot's cycle, over its limit"),
    Metric("rotation_velocity_utilisation_max", "1", "limits", "max flange angular speed / 2.5 rad/s",
           "max over the run of the flange's angular speed over its limit"),
    Metric("rotation_acceleration_utilisation_max", "1", "limits",
           "max flange angular acceleration / 25 rad/s²",
           "max over the run of the flange's angular acceleration over the robot's cycle, over its limit"),
    Metric("rotation_jerk_utilisation_max", "1", "limits", "max flange angular jerk / 12500 rad/s³",
           "max over the run of the flange's angular jerk over the robot's cycle, over its limit"),
    Metric("limits_time_saturated_s", "s", "limits",
           "time with a torque or torque-rate clip in the plant (saturate mode)",
           "time the plant's limits clipped (`limits.mode: saturate`)"),
    # -- the scenario's acceptance criteria
    Metric("verdict", "", "criteria", "the scenario's acceptance criteria: pass, fail or null (none)",
           "the scenario's acceptance criteria: `pass`, `fail`, or null (no criteria, or `--no-criteria`)"),
    Metric("criteria", "", "criteria", "each criterion: value, bounds, passed",
           "per criterion: `metric`, `value`, `min`, `max`, `equals`, `why`, `passed` and `margin` "
           "(signed, normalised: 0 at its bound, positive inside, in units of the bound; null for "
           "`equals`) (null without criteria)"),
    Metric("margin", "1", "criteria", "the run's worst criterion margin (0 at its bound, > 0 inside)",
           "the run's margin: its worst criterion's `margin` (0 at the bound, positive inside, in "
           "units of the bound; a criterion failing without a number counts -1) (null without "
           "criteria)"),
)

#: every key of ``metrics.json`` that the metrics compute, in order
METRIC_KEYS: tuple[str, ...] = tuple(m.key for m in METRICS)
_BY_KEY = {m.key: m for m in METRICS}


def definition(key: str) -> Metric | None:
    """The :class:`Metric` of ``key``, or None for a key the metrics do not define."""
    return _BY_KEY.get(key)
