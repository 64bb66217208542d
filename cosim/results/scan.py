"""Scan and actuator-limit metrics of a run (keys appended to ``METRIC_KEYS``; ``None`` where they do
not apply), computed from the results table only.

Sliding segment: the samples where the ``sliding_signal`` column (default
``controller.scan.sliding``, 1 while the planner is scanning) is above 0.5; ``scan_start_s`` and
``scan_end_s`` are its first and last sample times. Without that column, or if it never rises, every
``scan_*`` metric is ``None``. Within the segment:

* ``scan_force_rms_error_N``, ``scan_force_max_error_N``: RMS and maximum of ``|F_e - F_d|`` along
  the normal (N);
* in contact means ``|F| > contact_threshold_N`` (the contact force vector's norm, as for the other
  metrics); ``scan_contact_losses`` counts the transitions from contact to no contact,
  ``scan_contact_loss_time_s`` the time out of contact (s);
* sliding speed: the tip velocity's component tangential to the surface,
  ``|v - (v . n) n|`` with ``n`` the ``contact_normal_prefix`` columns (the whole speed without
  them); ``scan_speed_mean_m_s`` / ``scan_speed_max_m_s`` over the in-contact samples,
  ``scan_distance_m`` its integral over them (rectangle rule on the uniform grid, m).

Actuator limits (columns ``<utilisation prefix>[j]``, j = 1..7; ``None`` without them):
``joint_torque_utilisation_max`` and ``joint_velocity_utilisation_max`` are per-joint lists of the
maximum over the run, ``limits_time_saturated_s`` the last value of ``limits_time_saturated``
(s).
"""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np

__all__ = ["SCAN_KEYS", "compute_scan"]

SCAN_KEYS: tuple[str, ...] = (
    "scan_start_s", "scan_end_s", "scan_force_rms_error_N", "scan_force_max_error_N",
    "scan_distance_m", "scan_speed_mean_m_s", "scan_speed_max_m_s", "scan_contact_losses",
    "scan_contact_loss_time_s", "joint_torque_utilisation_max", "joint_velocity_utilisation_max",
    "limits_time_saturated_s",
)


def _vec(cols, prefix, n):
    names = [f"{prefix}[{i}]" for i in range(1, n + 1)]
    if not all(c in cols for c in names):
        return None
    return np.column_stack([np.asarray(cols[c], dtype=float) for c in names])


def compute_scan(cols: Mapping[str, np.ndarray], cfg: Any, contact_mag: np.ndarray | None) -> dict:
    """The :data:`SCAN_KEYS` metrics (see the module docstring); ``cfg`` is the run's
    :class:`cosim.results.metrics.MetricsConfig`, ``contact_mag`` the contact force magnitude (N)."""
    m: dict[str, Any] = {k: None for k in SCAN_KEYS}
    time = np.asarray(cols["time"], dtype=float)
    h = float(np.median(np.diff(time))) if time.size > 1 else 0.0

    for key, prefix in (("joint_torque_utilisation_max", cfg.torque_utilisation_prefix),
                        ("joint_velocity_utilisation_max", cfg.velocity_utilisation_prefix)):
        u = _vec(cols, prefix, 7)
        if u is not None and u.size:
            m[key] = [float(x) for x in np.nanmax(u, axis=0)]
    if cfg.time_saturated in cols and len(cols[cfg.time_saturated]):
        m["limits_time_saturated_s"] = float(cols[cfg.time_saturated][-1])

    sl = cols.get(cfg.sliding_signal)
    if sl is None:
        return m
    seg = np.asarray(sl, dtype=float) > 0.5
    if not seg.any():
        return m
    idx = np.flatnonzero(seg)
    m["scan_start_s"] = float(time[idx[0]])
    m["scan_end_s"] = float(time[idx[-1]])
    if cfg.force_measured in cols and cfg.force_desired in cols:
        e = np.abs(np.asarray(cols[cfg.force_measured]) - np.asarray(cols[cfg.force_desired]))[seg]
        m["scan_force_rms_error_N"] = float(np.sqrt(np.mean(e ** 2)))
        m["scan_force_max_error_N"] = float(np.max(e))
    if contact_mag is not None:
        inc = contact_mag[seg] > cfg.contact_threshold_N
        m["scan_contact_losses"] = int(np.count_nonzero(inc[:-1] & ~inc[1:]))
        m["scan_contact_loss_time_s"] = float(np.count_nonzero(~inc) * h)
    else:
        inc = np.ones(int(seg.sum()), bool)
    v = _vec(cols, cfg.velocity_prefix, 3)
    if v is not None:
        v = v[seg]
        n = _vec(cols, cfg.contact_normal_prefix, 3)
        if n is not None:
            n = n[seg]
            v = v - np.sum(v * n, axis=1, keepdims=True) * n
        s = np.linalg.norm(v, axis=1)[inc]
        if s.size:
            m["scan_speed_mean_m_s"] = float(np.mean(s))
            m["scan_speed_max_m_s"] = float(np.max(s))
            m["scan_distance_m"] = float(np.sum(s) * h)
        else:
            m["scan_distance_m"] = 0.0
    return m
