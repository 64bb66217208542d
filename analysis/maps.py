"""Stability maps and boundaries: spectral radius on a grid, critical values by bisection."""
from __future__ import annotations

import math

import numpy as np

from analysis.config import StabilityConfig
from analysis.model import discrete_loop, linearise, spectral_radius

#: grid names accepted by the CLI -> config field
AXES = {"K_r": "K_r", "K_u": "K_u", "stiffness": "stiffness", "H": "step_size",
        "damping": "damping", "F_d": "F_d", "cutoff": "cutoff"}


def radius(cfg: StabilityConfig, master: str | None = None) -> float:
    """Spectral radius of the sampled loop (inf if no equilibrium)."""
    try:
        return spectral_radius(discrete_loop(linearise(cfg), master=master))
    except RuntimeError:
        return math.inf


def critical_value(cfg: StabilityConfig, name: str, master: str | None = None, lo: float = 0.0,
                   hi: float = 1e3, n_scan: int = 40, rtol: float = 1e-3) -> float | None:
    """Smallest value of parameter ``name`` in (lo, hi] at which the loop loses stability.

    Scans a geometric grid from the current stable point upward for the first unstable point, then
    bisects. Returns None if no loss of stability is found up to ``hi``; returns ``lo`` if the loop
    is already unstable at ``lo``.
    """
    field = AXES.get(name, name)

    def unstable(v):
        return radius(cfg.with_(**{field: v}), master) >= 1.0

    start = lo if lo > 0 else hi * 1e-6
    if unstable(start):
        return lo
    grid = np.geomspace(start, hi, n_scan)
    prev = start
    for v in grid[1:]:
        if unstable(v):
            a, b = prev, v
            while (b - a) > rtol * b:
                mid = 0.5 * (a + b)
                a, b = (a, mid) if unstable(mid) else (mid, b)
            return 0.5 * (a + b)
        prev = v
    return None


def grid_map(cfg: StabilityConfig, xname: str, xs, yname: str, ys, master: str | None = None):
    """Spectral radius on the (x, y) grid, shape (len(ys), len(xs))."""
    fx, fy = AXES[xname], AXES[yname]
    R = np.empty((len(ys), len(xs)))
    for j, yv in enumerate(ys):
        for i, xv in enumerate(xs):
            R[j, i] = radius(cfg.with_(**{fx: float(xv), fy: float(yv)}), master)
    return R


def boundary(cfg: StabilityConfig, xname: str, xs, yname: str, ys, master: str | None = None):
    """Critical x for each y grid line (bisection), None where the line never goes unstable."""
    fy = AXES[yname]
    hi = float(max(xs)) * 4
    return [critical_value(cfg.with_(**{fy: float(yv)}), xname, master, hi=hi) for yv in ys]
