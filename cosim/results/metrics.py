"""Run metrics: the ``metrics.json`` of a run (docs/design.md, Contracts), computed from the results table.

:func:`compute` returns exactly the keys of :data:`METRIC_KEYS`; a metric whose signals are absent
(or that does not apply, e.g. no setpoint change, no contact) is ``None`` (``null`` in JSON), never
missing. All values are SI.

Signals (defaults; each can be overridden by the scenario's optional ``metrics:`` section, loaded
strictly by :func:`load_config`):

========================  ========================================  ==================================
key                       default column(s)                         meaning
========================  ========================================  ==================================
``force_measured``        ``plant.contact.force_normal``            F_e along the outward normal (N),
                                                                    the *true* tissue force
``force_desired``         ``controller.force.desired_normal``       F_d along the normal (N)
``e1_prefix``             ``controller.blf.e1`` -> ``[1]..[3]``     BLF tracking error e_1 (m)
``margin``                ``controller.blf.margin``                 min_i(gamma_i - abs(e_1i)) (m)
``po_power``              ``controller.po.power``                   P_tot of eq. 28 (W)
``po_energy``             ``controller.po.energy``                  integral of P_tot (J)
``contact_force_prefix``  ``plant.contact.force`` -> ``[1]..[3]``   tissue force vector (N, W)
========================  ========================================  ==================================

Windows
-------
* *first contact* ``t_c``: the first time ``|F|`` exceeds ``contact_threshold_N`` (default 0.1 N),
  where ``|F|`` is the Euclidean norm of the contact force vector (or ``abs(force_measured)`` if the
  vector columns are absent).
* *evaluation window* (force metrics): ``evaluation_start`` = ``"contact"`` (default): from
  ``t_c + settle_after_contact_s`` (default 1 s) to the end; ``"start"``: the whole run; a number:
  from that absolute time (s) to the end. If ``"contact"`` is asked for and no contact happens, the
  force metrics are ``None``.
* *contact phase* (passivity-observer fraction): from ``t_c`` to the end (the whole run if no contact
  signal exists).

Samples are on the master's uniform communication grid, so a fraction or mean over samples equals a
fraction or mean over time.

Besides these keys metrics.json carries ``safety_events`` and ``prediction`` (the stability
prediction made before the run, :mod:`cosim.prediction`; absent when it was skipped), written by
:mod:`cosim.results.run_folder`, not computed from the results.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, fields
from typing import Any, Mapping

import numpy as np

from cosim.errors import InputError
from cosim.results import oscillation, passivity
from cosim.results.scan import SCAN_KEYS

METRIC_KEYS: tuple[str, ...] = (
    "status", "master", "step_size_s", "sim_time_s", "wall_time_s", "realtime_factor", "steps",
    "force_rms_error_N", "force_abs_error_p95_N", "force_settle_time_s", "force_within_1N_fraction",
    "tracking_error_max_m", "barrier_margin_min_m", "po_energy_J",
    "max_contact_force_N",
    # physical passivity at the port (cosim.results.passivity), oscillation of the force error
    # (cosim.results.oscillation), the verdict of the scenario's criteria (cosim.results.criteria)
    "port_energy_delivered_J", "port_energy_delivered_max_J", "environment_stored_energy_J",
    "environment_dissipated_J", "passivity_budget_J", "passivity_margin_min_J",
    "passivity_verdict", "force_below_desired_fraction",
    "force_error_dominant_frequency_Hz", "force_error_oscillation_amplitude_N",
    "force_error_sign_change_rate_Hz",
    # the sliding segment of a scan and the robot's limit utilisation (cosim.results.scan)
    *SCAN_KEYS,
    "verdict", "criteria",
)

DEFAULT_GAMMA_M = 0.05  # Table I: gamma_i = 0.05 m


@dataclass(frozen=True)
class MetricsConfig:
    """The scenario's ``metrics:`` section (all optional).

    Attributes
    ----------
    force_measured, force_desired : str
        Columns of F_e and F_d along the normal (N).
    e1_prefix : str
        Prefix of the e_1 columns; ``<prefix>[1]``, ``[2]``, ``[3]`` (m).
    margin : str
        Column of the barrier margin min_i(gamma_i - abs(e_1i)) (m).
    po_power, po_energy : str
        Columns of P_tot (W) and its integral (J).
    contact_force_prefix : str
        Prefix of the contact force vector columns (N).
    contact_threshold_N : float
        ``|F|`` above which the probe is in contact (N).
    settle_after_contact_s : float
        Delay after first contact before the evaluation window starts (s).
    settle_band_N : float
        Half-width of the band the error must re-enter and stay in after a setpoint change (N).
    setpoint_step_min_N : float
        A jump of F_d between consecutive samples larger than this is a setpoint change (N).
    evaluation_start : str | float
        ``"contact"``, ``"start"`` or an absolute time in s (see module docstring).
    """

    force_measured: str = "plant.contact.force_normal"
    force_desired: str = "controller.force.desired_normal"
    e1_prefix: str = "controller.blf.e1"
    margin: str = "controller.blf.margin"
    po_power: str = "controller.po.power"
    po_energy: str = "controller.po.energy"
    contact_force_prefix: str = "plant.contact.force"
    contact_threshold_N: float = 0.1
    settle_after_contact_s: float = 1.0
    settle_band_N: float = 1.0
    setpoint_step_min_N: float = 0.1
    evaluation_start: Any = "contact"
    # scan and actuator-limit metrics (cosim.results.scan)
    sliding_signal: str = "controller.scan.sliding"
    velocity_prefix: str = "plant.probe.velocity"
    contact_normal_prefix: str = "plant.contact.normal"
    torque_utilisation_prefix: str = "plant.limits.tau_utilisation"
    velocity_utilisation_prefix: str = "plant.limits.qd_utilisation"
    time_saturated: str = "plant.limits.time_saturated"


#: the keys that name columns (the str-typed fields)
_STR_KEYS = {f.name for f in fields(MetricsConfig) if f.type in (str, "str")}


def load_config(section: Mapping[str, Any] | None, source: str = "scenario") -> MetricsConfig:
    """Load a ``metrics:`` section strictly.

    Parameters
    ----------
    section : mapping or None
        The section; ``None`` gives the defaults.
    source : str
        Name of the file (for messages).

    Raises
    ------
    InputError
        On an unknown key, or a value of the wrong type, naming the key and the source.
    """
    if section is None:
        return MetricsConfig()
    if not isinstance(section, Mapping):
        raise InputError(f"{source}: 'metrics' must be a mapping, got {type(section).__name__}")
    known = {f.name for f in fields(MetricsConfig)}
    values: dict[str, Any] = {}
    for key, val in section.items():
        if key not in known:
            raise InputError(f"{source}: unknown key 'metrics.{key}'; known: {', '.join(sorted(known))}")
        if key in _STR_KEYS:
            if not isinstance(val, str) or not val:
                raise InputError(f"{source}: 'metrics.{key}' must be a column name, got {val!r}")
        elif key == "evaluation_start":
            if not (val in ("contact", "start") or (_is_number(val) and math.isfinite(val))):
                raise InputError(f"{source}: 'metrics.evaluation_start' must be 'contact', 'start' "
                                 f"or a time in s, got {val!r}")
            val = val if isinstance(val, str) else float(val)
        else:
            if not _is_number(val) or not math.isfinite(val) or val < 0:
                raise InputError(f"{source}: 'metrics.{key}' must be a number >= 0, got {val!r}")
            val = float(val)
        values[key] = val
    return MetricsConfig(**values)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


# ----------------------------------------------------------------------------------- helpers
def as_columns(results: Any) -> dict[str, np.ndarray]:
    """Results (dict of arrays or a ``pyarrow.Table``) as a dict of float arrays where possible."""
    if hasattr(results, "column_names") and hasattr(results, "column"):
        out = {}
        for name in results.column_names:
            out[name] = _to_array(results.column(name).to_numpy(zero_copy_only=False))
        return out
    return {str(k): _to_array(np.asarray(v)) for k, v in dict(results).items()}


def _to_array(a: np.ndarray) -> np.ndarray:
    if a.dtype.kind in "biuf":
        return a.astype(float)
    return a


def vector_columns(cols: Mapping[str, np.ndarray], prefix: str) -> list[str]:
    """Columns ``<prefix>[1]``, ``<prefix>[2]``, ... present in ``cols``, in index order."""
    pat = re.compile(re.escape(prefix) + r"\[(\d+)\]$")
    found = sorted((int(m.group(1)), name) for name in cols if (m := pat.match(name)))
    return [name for _, name in found]


def find_gamma(scenario: Mapping[str, Any] | None, n: int = 3) -> list[float]:
    """gamma_i (m) from any ``blf.gamma[i]`` / ``blf.gamma`` entry of the (nested) scenario;
    :data:`DEFAULT_GAMMA_M` for each index not given."""
    gamma = [DEFAULT_GAMMA_M] * n
    for key, val in flatten(scenario or {}).items():
        m = re.search(r"blf\.gamma(?:\[(\d+)\])?$", key)
        if not m:
            continue
        if m.group(1) is not None:
            i = int(m.group(1)) - 1  # FMI arrays are 1-based
            if 0 <= i < n and _is_number(val):
                gamma[i] = float(val)
        elif _is_number(val):
            gamma = [float(val)] * n
        elif isinstance(val, list) and all(_is_number(v) for v in val):
            for i, v in enumerate(val[:n]):
                gamma[i] = float(v)
    return gamma


def flatten(obj: Any, prefix: str = "") -> dict[str, Any]:
    """Flatten nested mappings/lists to ``{"a.b.0": value}``; list items get their 0-based index."""
    out: dict[str, Any] = {}
    if isinstance(obj, Mapping):
        if not obj and prefix:
            out[prefix] = {}
        for k, v in obj.items():
            out.update(flatten(v, f"{prefix}.{k}" if prefix else str(k)))
    elif isinstance(obj, (list, tuple)) and any(isinstance(v, (Mapping, list, tuple)) for v in obj):
        for i, v in enumerate(obj):
            out.update(flatten(v, f"{prefix}.{i}" if prefix else str(i)))
    elif isinstance(obj, (list, tuple)):
        out[prefix] = list(obj)  # a flat list of scalars stays one value
    else:
        out[prefix] = obj
    return out


def _finite(x: float | None) -> float | None:
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def first_contact_time(cols: Mapping[str, np.ndarray], cfg: MetricsConfig) -> float | None:
    """First time (s) the contact force magnitude exceeds ``cfg.contact_threshold_N``; ``None`` if
    never or if no contact-force signal exists."""
    mag = contact_force_magnitude(cols, cfg)
    if mag is None:
        return None
    idx = np.flatnonzero(mag > cfg.contact_threshold_N)
    return float(cols["time"][idx[0]]) if idx.size else None


def contact_force_magnitude(cols: Mapping[str, np.ndarray], cfg: MetricsConfig) -> np.ndarray | None:
    """Euclidean norm of the contact force vector (N), or ``abs(force_measured)``; ``None`` if absent."""
    vec = vector_columns(cols, cfg.contact_force_prefix)
    if vec:
        return np.sqrt(sum(np.nan_to_num(cols[c]) ** 2 for c in vec))
    if cfg.force_measured in cols:
        return np.abs(np.nan_to_num(cols[cfg.force_measured]))
    return None


def setpoint_changes(time: np.ndarray, f_d: np.ndarray, step_min: float) -> list[int]:
    """Sample indices where F_d jumps by more than ``step_min`` from the previous sample; a change
    spread over consecutive samples (rate-limited step) counts once, at its first sample."""
    jump = np.abs(np.diff(f_d)) > step_min
    idx = np.flatnonzero(jump) + 1
    return [int(i) for k, i in enumerate(idx) if k == 0 or idx[k - 1] != i - 1]


def settle_times(time: np.ndarray, err: np.ndarray, changes: list[int], band: float) -> list[float | None]:
    """Settle time (s) after each setpoint change.

    For a change at sample ``c`` (time ``t_c``) and the next change at ``n`` (or the end), the settle
    time is ``t_s - t_c`` where ``t_s`` is the earliest time in ``[t_c, t_n)`` from which
    ``abs(err) <= band`` holds at every sample up to ``n``. It is 0 if the error never leaves the band,
    and ``None`` if the error is outside the band at the last sample before ``n``.
    """
    out: list[float | None] = []
    bounds = list(changes) + [len(time)]
    for c, n in zip(bounds[:-1], bounds[1:]):
        seg = np.abs(err[c:n])
        bad = np.flatnonzero(~(seg <= band))  # NaN counts as outside
        if bad.size == 0:
            out.append(0.0)
        elif bad[-1] == seg.size - 1:
            out.append(None)
        else:
            out.append(float(time[c + bad[-1] + 1] - time[c]))
    return out


# ----------------------------------------------------------------------------------- compute
def compute(results: Any, scenario: Mapping[str, Any] | None = None,
            stats: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Compute the metrics of a run.

    Parameters
    ----------
    results : dict[str, numpy.ndarray] or pyarrow.Table
        The results table: ``time`` (s) and ``<component>.<variable>`` columns (SI).
    scenario : dict or cosim.scenario.schema.Scenario, optional
        The resolved scenario (an object with ``to_dict()`` is converted); its optional ``metrics`` section is loaded by :func:`load_config`
        (unknown key -> :class:`InputError`), and ``blf.gamma[i]`` entries are used if the margin
        column is absent.
    stats : dict, optional
        The master's statistics (``stats.json``): ``status``, ``master``, ``step_size_s``,
        ``sim_time_s``, ``wall_time_s``, ``steps``.

    Returns
    -------
    dict
        Exactly the keys of :data:`METRIC_KEYS`:

        ``status`` (str)
            ``stats["status"]`` (``"ok"`` or ``"failed"``); ``None`` if not recorded.
        ``master`` (str)
            the master algorithm (``stats["master"]``, e.g. ``"jacobi"``, ``"gauss-seidel"``).
        ``step_size_s`` (s)
            communication step; from stats, else the median spacing of ``time``.
        ``sim_time_s`` (s)
            simulated time; from stats, else ``time[-1] - time[0]``.
        ``wall_time_s`` (s)
            wall-clock time of the simulation loop (stats only).
        ``realtime_factor`` (1)
            simulated seconds per wall second, ``sim_time_s / wall_time_s`` unless stats give it.
        ``steps`` (int)
            communication steps done; from stats, else ``len(time) - 1``.
        ``force_rms_error_N`` (N)
            ``sqrt(mean(e^2))`` of ``e = F_e - F_d`` (along the normal) over the evaluation window.
        ``force_abs_error_p95_N`` (N)
            95th percentile (linear interpolation) of ``abs(e)`` over the evaluation window.
        ``force_settle_time_s`` (list of s or None)
            one entry per setpoint change of F_d over the whole run (see :func:`setpoint_changes`,
            :func:`settle_times`, band ``settle_band_N``); ``[]`` if F_d never changes; ``None`` if
            the force signals are absent.
        ``force_within_1N_fraction`` (1)
            fraction of evaluation-window samples with ``abs(e) <= 1 N``.
        ``tracking_error_max_m`` (m)
            ``max_t max_i abs(e_1i)`` over the whole run.
        ``barrier_margin_min_m`` (m)
            ``min_t min_i (gamma_i - abs(e_1i))`` over the whole run: the ``margin`` column if
            present, else computed from e_1 and gamma (scenario ``blf.gamma[i]``, default 0.05 m).
            Negative means the barrier constraint was violated.
        ``po_energy_J`` (J)
            the passivity *observer's* view (eq. 28: desired velocities, filtered force, planner
            rate): the integral of P_tot at the end of the run, the last value of the
            ``po_energy`` column, else the trapezoidal integral of ``po_power`` over the run.
            Not a physical energy; physical passivity is :mod:`cosim.results.passivity`.
        passivity keys
            :data:`cosim.results.passivity.PASSIVITY_KEYS` (port energy, stored and dissipated
            energy, budget, margin, verdict, ``force_below_desired_fraction``).
        oscillation keys
            :data:`cosim.results.oscillation.OSCILLATION_KEYS` over the evaluation window.
        ``verdict``, ``criteria``
            :func:`cosim.results.criteria.evaluate` of the scenario's ``criteria:`` section
            (both ``None`` without one).
        ``max_contact_force_N`` (N)
            maximum over the run of the contact force magnitude (vector norm, else ``abs(F_e)``).
    """
    if scenario is not None and not isinstance(scenario, Mapping) and hasattr(scenario, "to_dict"):
        scenario = scenario.to_dict()  # a cosim.scenario.schema.Scenario
    scenario = scenario or {}
    stats = dict(stats or {})
    cfg = load_config(scenario.get("metrics") if isinstance(scenario, Mapping) else None)
    cols = as_columns(results)
    m: dict[str, Any] = {k: None for k in METRIC_KEYS}

    time = cols.get("time")
    if time is not None and time.size == 0:
        time = None

    # ---- master statistics
    m["status"] = stats.get("status")
    m["master"] = stats.get("master", stats.get("algorithm"))
    m["step_size_s"] = _finite(stats.get("step_size_s"))
    if m["step_size_s"] is None and time is not None and time.size > 1:
        m["step_size_s"] = float(np.median(np.diff(time)))
    m["sim_time_s"] = _finite(stats.get("sim_time_s"))
    if m["sim_time_s"] is None and time is not None:
        m["sim_time_s"] = float(time[-1] - time[0])
    m["wall_time_s"] = _finite(stats.get("wall_time_s"))
    m["realtime_factor"] = _finite(stats.get("realtime_factor"))
    if m["realtime_factor"] is None and m["sim_time_s"] is not None and m["wall_time_s"]:
        m["realtime_factor"] = m["sim_time_s"] / m["wall_time_s"]
    steps = stats.get("steps")
    if steps is None and time is not None:
        steps = int(time.size - 1)
    m["steps"] = int(steps) if steps is not None else None

    if time is None:
        return _with_verdict(m, scenario)

    t_contact = first_contact_time(cols, cfg)

    # ---- force tracking along the normal
    if cfg.force_measured in cols and cfg.force_desired in cols:
        f_e, f_d = cols[cfg.force_measured], cols[cfg.force_desired]
        err = f_e - f_d
        if cfg.evaluation_start == "start":
            t0: float | None = float(time[0])
        elif cfg.evaluation_start == "contact":
            t0 = None if t_contact is None else t_contact + cfg.settle_after_contact_s
        else:
            t0 = float(cfg.evaluation_start)
        if t0 is not None:
            w = (time >= t0 - 1e-12) & np.isfinite(err)
            if w.any():
                e = err[w]
                m["force_rms_error_N"] = float(np.sqrt(np.mean(e ** 2)))
                m["force_abs_error_p95_N"] = float(np.percentile(np.abs(e), 95))
                m["force_within_1N_fraction"] = float(np.mean(np.abs(e) <= 1.0))
                m.update(oscillation.compute(time[w], e))
        changes = setpoint_changes(time, np.nan_to_num(f_d), cfg.setpoint_step_min_N)
        m["force_settle_time_s"] = settle_times(time, err, changes, cfg.settle_band_N)

    # ---- BLF tracking error and margin
    e1 = vector_columns(cols, cfg.e1_prefix)
    if e1:
        abs_e1 = np.abs(np.column_stack([cols[c] for c in e1]))
        m["tracking_error_max_m"] = _finite(np.nanmax(abs_e1))
    if cfg.margin in cols:
        m["barrier_margin_min_m"] = _finite(np.nanmin(cols[cfg.margin]))
    elif e1:
        gamma = np.array(find_gamma(scenario, len(e1)))
        m["barrier_margin_min_m"] = _finite(np.nanmin(gamma[None, :] - abs_e1))

    # ---- passivity observer (the controller's view) and physical passivity at the port
    m.update(passivity.compute(cols, scenario, cfg, t_contact))
    if cfg.po_energy in cols:
        en = cols[cfg.po_energy][np.isfinite(cols[cfg.po_energy])]
        m["po_energy_J"] = float(en[-1]) if en.size else None
    elif cfg.po_power in cols and time.size > 1:
        p = np.nan_to_num(cols[cfg.po_power])
        m["po_energy_J"] = float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(time)))

    # ---- contact force
    mag = contact_force_magnitude(cols, cfg)
    if mag is not None and mag.size:
        m["max_contact_force_N"] = _finite(np.max(mag))

    # ---- sliding segment and actuator limits
    from cosim.results.scan import compute_scan
    m.update(compute_scan(cols, cfg, mag))
    return _with_verdict(m, scenario)


def _with_verdict(m: dict[str, Any], scenario: Mapping[str, Any]) -> dict[str, Any]:
    """``verdict`` and ``criteria`` of the scenario's ``criteria:`` section over ``m``."""
    from cosim.results.criteria import CriterionSpec, evaluate
    from cosim.typed import load_typed

    section = scenario.get("criteria") if isinstance(scenario, Mapping) else None
    specs = load_typed(list[CriterionSpec], section or [], "scenario", "criteria")
    m["verdict"], m["criteria"] = evaluate(to_json_safe(m), specs)
    return m


def to_json_safe(metrics: Mapping[str, Any]) -> dict[str, Any]:
    """Metrics with NaN/inf replaced by ``None`` (strict JSON)."""
    def fix(v: Any) -> Any:
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, (list, tuple)):
            return [fix(x) for x in v]
        if isinstance(v, np.generic):
            return fix(v.item())
        return v
    return {k: fix(v) for k, v in metrics.items()}
