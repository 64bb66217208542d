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
FAMILIES: tuple[str, ...] = ("run", "force", "tracking", "energy", "oscillation", "scan", "limits",
                             "criteria")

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
    Metric("steps", "", "run", "communication steps", "communication steps done"),
    # -- force tracking over the evaluation window
    Metric("force_rms_error_N", "N", "force", "RMS of F_e − F_d along the normal, evaluation window",
           f"sqrt(mean(e²)) of {_E}, evaluation window"),
    Metric("force_abs_error_p95_N", "N", "force", "95th percentile of |F_e − F_d|, evaluation window",
           "95th percentile of abs(e), evaluation window"),
    Metric("force_settle_time_s", "s", "force", "per setpoint change: time until |error| ≤ band and stays",
           "one per setpoint change of F_d: time until abs(e) ≤ `settle_band_N` and stays (null: never)"),
    Metric("force_within_1N_fraction", "1", "force", "fraction of window samples with |F_e − F_d| ≤ 1 N",
           "fraction of window samples with abs(e) ≤ 1 N"),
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
    Metric("environment_stored_energy_J", "J", "energy", "tissue's elastic energy at the end",
           "the tissue's elastic energy at the end (`plant.contact.stored_energy`)"),
    Metric("environment_dissipated_J", "J", "energy",
           "delivered − change of stored: the tissue's dissipation (or field work)",
           "E_out(T) − (stored(T) − stored(t0)): what the tissue dissipated (for a non-conservative "
           "field, e.g. case 2's object, dissipation plus the field's work)"),
    Metric("passivity_budget_J", "J", "energy", "S(0): initial kinetic energy + energy-tank budget",
           "S(0) = initial kinetic energy (`passivity.initial_storage_J`) + the energy tank's first value"),
    Metric("passivity_margin_min_J", "J", "energy",
           "min over t of S(0) − delivered(t) (< 0: not passive)", "min over t of S(0) − E_out(t)"),
    Metric("passivity_verdict", "", "energy", "passive if the margin never falls below 0",
           "`passive` if that margin is never below 0 (storage S = kinetic energy + tank), else "
           "`not passive`"),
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
    Metric("force_error_sign_change_rate_Hz", "1/s", "oscillation",
           "sign changes of F_e − F_d per s (±0.1 N hysteresis)",
           "sign changes of e per s, with ±0.1 N hysteresis; about twice the frequency of a sustained "
           "oscillation"),
    # -- the sliding segment of a scan
    Metric("scan_start_s", "s", "scan", "start of the sliding segment (shaded in the plots)",
           "start of the sliding segment: where `controller.scan.sliding` is 1 (shaded in the "
           "report's force plots)"),
    Metric("scan_end_s", "s", "scan", "end of the sliding segment", "end of the sliding segment"),
    Metric("scan_force_rms_error_N", "N", "scan", "RMS of F_e − F_d along the normal while sliding",
           "RMS of abs(F_e − F_d) over the sliding segment"),
    Metric("scan_force_max_error_N", "N", "scan", "max |F_e − F_d| while sliding",
           "max of abs(F_e − F_d) over the sliding segment"),
    Metric("scan_distance_m", "m", "scan", "distance slid in contact (tangential tip speed integrated)",
           "tangential tip speed integrated while in contact during the segment"),
    Metric("scan_speed_mean_m_s", "m/s", "scan", "mean tangential tip speed in contact while sliding",
           "mean tangential sliding speed in the segment"),
    Metric("scan_speed_max_m_s", "m/s", "scan", "max tangential tip speed in contact while sliding",
           "max tangential sliding speed in the segment"),
    Metric("scan_contact_losses", "1", "scan", "contact losses while sliding",
           "number of contact losses in the segment"),
    Metric("scan_contact_loss_time_s", "s", "scan", "time out of contact while sliding",
           "total duration of contact losses in the segment"),
    # -- the robot's limits
    Metric("joint_torque_utilisation_max", "1", "limits", "per joint: max |τ| / τ_max (Panda limits)",
           "per joint, max over the run of abs(tau)/tau_max (the Panda's limits, `robots/panda.py`)"),
    Metric("joint_velocity_utilisation_max", "1", "limits", "per joint: max |q̇| / q̇_max (Panda limits)",
           "per joint, max over the run of abs(qd)/qd_max (the Panda's limits, `robots/panda.py`)"),
    Metric("limits_time_saturated_s", "s", "limits",
           "time with a torque or torque-rate clip in the plant (saturate mode)",
           "time the plant's limits clipped (`limits.mode: saturate`)"),
    # -- the scenario's acceptance criteria
    Metric("verdict", "", "criteria", "the scenario's acceptance criteria: pass, fail or null (none)",
           "the scenario's acceptance criteria: `pass`, `fail`, or null (no criteria, or `--no-criteria`)"),
    Metric("criteria", "", "criteria", "each criterion: value, bounds, passed",
           "per criterion: `metric`, `value`, `min`, `max`, `equals`, `why`, `passed` (null without "
           "criteria)"),
)

#: every key of ``metrics.json`` that the metrics compute, in order
METRIC_KEYS: tuple[str, ...] = tuple(m.key for m in METRICS)
_BY_KEY = {m.key: m for m in METRICS}


def definition(key: str) -> Metric | None:
    """The :class:`Metric` of ``key``, or None for a key the metrics do not define."""
    return _BY_KEY.get(key)
