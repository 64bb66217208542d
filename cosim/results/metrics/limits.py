"""The robot's limits as the plant measured them: per joint, the largest utilisation of its torque
and velocity limit over the run (columns ``<utilisation prefix>[j]``, j = 1..7), and the time the
plant's limits clipped (``None`` without those columns)."""
from __future__ import annotations

from typing import Any

import numpy as np

from cosim.results.columns import vector
from cosim.results.metrics.signals import RunSignals

__all__ = ["compute"]

#: joints of the arm whose utilisations the plant records
JOINTS = 7


def compute(run: RunSignals) -> dict[str, Any]:
    m: dict[str, Any] = {}
    cols, cfg = run.cols, run.cfg
    for key, prefix in (("joint_torque_utilisation_max", cfg.torque_utilisation_prefix),
                        ("joint_velocity_utilisation_max", cfg.velocity_utilisation_prefix)):
        u = vector(cols, prefix, JOINTS)
        if u is not None and u.size:
            m[key] = [float(x) for x in np.nanmax(u, axis=0)]
    if cfg.time_saturated in cols and len(cols[cfg.time_saturated]):
        m["limits_time_saturated_s"] = float(cols[cfg.time_saturated][-1])
    return m
