"""What every metric family reads of one run: the columns, the scenario's ``metrics:`` section, the
master's statistics, and the windows derived once from them.

Windows
-------
* *first contact* ``t_contact``: the first time ``|F|`` exceeds ``contact_threshold_N`` (default
  0.1 N), where ``|F|`` is the Euclidean norm of the contact force vector (or ``abs(force_measured)``
  if the vector columns are absent).
* *phases* (``phase_signal``, default ``controller.scan.phase``): 0 free space (the approach),
  1 contact transition (first contact to the sliding segment: the impact and the force ramp),
  2 sliding, 3 withdrawal (the commanded lift-off or a safety retract). Without the column the
  run is in free space before first contact and in the transition after it.
* *evaluation window* (force and oscillation metrics): ``evaluation_start`` = ``"contact"``
  (default): from ``t_contact + settle_after_contact_s`` (default 1 s) to the end; ``"start"``: the
  whole run; a number: from that absolute time (s) to the end; in each case without the
  withdrawal, whose commanded force is zero by design. If ``"contact"`` is asked for and no
  contact happens, there is no window and the force metrics are ``None``.
* *contact phase* (``force_below_desired_fraction``): from ``t_contact`` to the end (the whole run
  if no contact signal exists).

Samples are on the master's uniform communication grid, so a fraction or mean over samples equals a
fraction or mean over time.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from cosim.phases import PHASE_CONTACT, PHASE_FREE, PHASE_SLIDING, PHASE_WITHDRAWAL
from cosim.results.columns import vector_columns
from cosim.results.metrics.config import MetricsConfig

__all__ = ["RunSignals", "first_contact_time", "contact_force_magnitude", "PHASE_FREE",
           "PHASE_CONTACT", "PHASE_SLIDING", "PHASE_WITHDRAWAL"]


def contact_force_magnitude(cols: Mapping[str, np.ndarray], cfg: MetricsConfig) -> np.ndarray | None:
    """Euclidean norm of the contact force vector (N), or ``abs(force_measured)``; ``None`` if absent."""
    vec = vector_columns(cols, cfg.contact_force_prefix)
    if vec:
        return np.sqrt(sum(np.nan_to_num(cols[c]) ** 2 for c in vec))
    if cfg.force_measured in cols:
        return np.abs(np.nan_to_num(cols[cfg.force_measured]))
    return None


def first_contact_time(cols: Mapping[str, np.ndarray], cfg: MetricsConfig) -> float | None:
    """First time (s) the contact force magnitude exceeds ``cfg.contact_threshold_N``; ``None`` if
    never or if no contact-force signal exists."""
    mag = contact_force_magnitude(cols, cfg)
    if mag is None:
        return None
    idx = np.flatnonzero(mag > cfg.contact_threshold_N)
    return float(cols["time"][idx[0]]) if idx.size else None


@dataclass
class RunSignals:
    """One run as the metric families read it.

    ``time`` is None for a table without samples; ``force_error`` (``F_e - F_d`` along the normal,
    N) is None without both force columns; ``phase`` holds the phase code of every sample;
    ``window`` is the evaluation window's sample mask (finite errors only), None where there is
    none (see the module docstring).
    """
    cols: Mapping[str, np.ndarray]
    cfg: MetricsConfig
    scenario: Mapping[str, Any]
    stats: Mapping[str, Any]
    time: np.ndarray | None
    t_contact: float | None
    contact_magnitude: np.ndarray | None
    force_error: np.ndarray | None
    window: np.ndarray | None
    phase: np.ndarray | None = None

    def in_phase(self, code: int) -> np.ndarray:
        """The samples of phase ``code``."""
        return self.phase == code

    @classmethod
    def of(cls, cols: Mapping[str, np.ndarray], cfg: MetricsConfig, scenario: Mapping[str, Any],
           stats: Mapping[str, Any]) -> "RunSignals":
        time = cols.get("time")
        if time is not None and time.size == 0:
            time = None
        if time is None:
            return cls(cols, cfg, scenario, stats, None, None, None, None, None)
        t_contact = first_contact_time(cols, cfg)
        if cfg.phase_signal in cols:
            phase = np.rint(np.nan_to_num(np.asarray(cols[cfg.phase_signal], dtype=float))).astype(int)
        else:
            phase = np.full(time.size, PHASE_FREE)
            if t_contact is not None:
                phase[time >= t_contact] = PHASE_CONTACT
        err = window = None
        if cfg.force_measured in cols and cfg.force_desired in cols:
            err = cols[cfg.force_measured] - cols[cfg.force_desired]
            if cfg.evaluation_start == "start":
                t0: float | None = float(time[0])
            elif cfg.evaluation_start == "contact":
                t0 = None if t_contact is None else t_contact + cfg.settle_after_contact_s
            else:
                t0 = float(cfg.evaluation_start)
            if t0 is not None:
                w = (time >= t0 - 1e-12) & np.isfinite(err) & (phase != PHASE_WITHDRAWAL)
                window = w if w.any() else None
        return cls(cols, cfg, scenario, stats, time, t_contact, contact_force_magnitude(cols, cfg),
                   err, window, phase)
