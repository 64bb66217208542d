"""The master's statistics in ``metrics.json``: status, scheme, step, simulated and wall time, steps,
the start-up's wall time (from ``stats.json``; derived from the time column where the statistics
are absent, the start-up then unknown)."""
from __future__ import annotations

from typing import Any

import numpy as np

from cosim.results.columns import finite_or_none
from cosim.results.metrics.signals import RunSignals

__all__ = ["compute"]


def compute(run: RunSignals) -> dict[str, Any]:
    stats, time = run.stats, run.time
    m: dict[str, Any] = {"status": stats.get("status"),
                         "master": stats.get("master", stats.get("algorithm")),
                         "step_size_s": finite_or_none(stats.get("step_size_s"))}
    if m["step_size_s"] is None and time is not None and time.size > 1:
        m["step_size_s"] = float(np.median(np.diff(time)))
    m["sim_time_s"] = finite_or_none(stats.get("sim_time_s"))
    if m["sim_time_s"] is None and time is not None:
        m["sim_time_s"] = float(time[-1] - time[0])
    m["wall_time_s"] = finite_or_none(stats.get("wall_time_s"))
    m["realtime_factor"] = finite_or_none(stats.get("realtime_factor"))
    m["setup_wall_s"] = finite_or_none(stats.get("setup_wall_s"))
    if m["realtime_factor"] is None and m["sim_time_s"] is not None and m["wall_time_s"]:
        m["realtime_factor"] = m["sim_time_s"] / m["wall_time_s"]
    steps = stats.get("steps")
    if steps is None and time is not None:
        steps = int(time.size - 1)
    m["steps"] = int(steps) if steps is not None else None
    return m
