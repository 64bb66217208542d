"""The barrier controller's tracking error e_1 (m) over the whole run and its margin to the
barrier gamma (tan-BLF, eq. 3-4): negative means the state constraint was violated."""
from __future__ import annotations

from typing import Any

import numpy as np

from cosim.results.columns import finite_or_none, vector_columns
from cosim.results.metrics.config import find_gamma
from cosim.results.metrics.signals import RunSignals

__all__ = ["compute"]


def compute(run: RunSignals) -> dict[str, Any]:
    """``barrier_margin_min_m`` is the ``margin`` column's minimum if recorded, else computed from
    e_1 and gamma (the scenario's ``blf.gamma[i]``, default 0.05 m, Table I)."""
    m: dict[str, Any] = {}
    cols, cfg = run.cols, run.cfg
    e1 = vector_columns(cols, cfg.e1_prefix)
    if e1:
        abs_e1 = np.abs(np.column_stack([cols[c] for c in e1]))
        m["tracking_error_max_m"] = finite_or_none(np.nanmax(abs_e1))
    if cfg.margin in cols:
        m["barrier_margin_min_m"] = finite_or_none(np.nanmin(cols[cfg.margin]))
    elif e1:
        gamma = np.array(find_gamma(run.scenario, len(e1)))
        m["barrier_margin_min_m"] = finite_or_none(np.nanmin(gamma[None, :] - abs_e1))
    return m
