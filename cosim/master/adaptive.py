"""Adaptive macro step by step doubling, with an optional energy-residual criterion.

For fixed-rate systems (every step multiple 1). The macro step ``H`` lies on a counted grid of
``h_min`` units (s). Each step is done as one step of ``H`` and, from the restored state, two of
``H/2``. The difference on the chosen outputs (relative, ``tolerance``) and optionally the energy
residual at the power bonds (J, ``energy_tolerance``) decide acceptance; a rejected step rolls back
every component with get/set state. The accepted path is the two halves. The next ``H`` follows
the usual controller ``safety * err ** (-1 / (p + 1))`` with ``p`` the coupling order (1 for
``constant``, 2 for ``linear`` extrapolation), bounded by ``max_growth``, 0.2, ``h_max``.

Energy residual of a bond (force F out of component B into A, velocity v out of A into B), per step:
``|integral(u_F v - F u_v) dt|`` (trapezoid) where ``u_F``, ``u_v`` are the held inputs: zero for an
exact coupling, a measure of the energy the coupling creates or destroys (ECCO, Sadjina et al. 2017).
"""
from __future__ import annotations

import math
from typing import Any, Sequence

from cosim.errors import InputError
from cosim.master.algorithm import Algorithm
from cosim.master.fixed_step import FixedStep

__all__ = ["Adaptive"]


class Adaptive(Algorithm):
    """The adaptive algorithm for an :class:`~cosim.scenario.schema.AdaptiveSpec` ``spec``, each of
    its communication steps the exchange of the fixed-step algorithm ``coupling``."""

    def __init__(self, spec, coupling: FixedStep):
        self.spec, self.coupling = spec, coupling
        self.name = coupling.name

    def setup(self, m) -> None:
        """Adaptive mode steps every component by the same macro step."""
        bad = [n for n, k in m.system.multiples.items() if k != 1]
        if bad:
            raise InputError(f"experiment.adaptive: multi-rate components {bad} are not "
                             f"supported in adaptive mode (step_multiple must be 1)")

    def exchange(self, m, due: Sequence[Any], t: float, h: float) -> None:
        self.coupling.exchange(m, due, t, h)

    def advance(self, m, count: int) -> None:
        raise NotImplementedError("the adaptive step runs to the stop time (run)")

    def _grid(self, m) -> tuple[float, int]:
        """The grid unit (s) and the run length in units."""
        unit = self.spec.h_min if self.spec.h_min is not None else m.h
        n_end = round((m.t_end - m.t0) / unit)
        if abs(n_end * unit - (m.t_end - m.t0)) > 1e-9 * unit * max(1, n_end):
            raise InputError(f"experiment.adaptive.h_min: the run length {m.t_end - m.t0!r} s "
                             f"is no integer multiple of h_min {unit!r} s")
        return unit, n_end

    def _error_slots(self, m) -> list[int]:
        """Positions in ``y`` whose step-doubling difference is the error (default: all)."""
        if not self.spec.variables:
            return list(range(m.nslots))
        out = []
        for v in self.spec.variables:
            c, _, var = v.partition(".")
            if (c, var) not in m.slot:
                raise InputError(f"experiment.adaptive.variables: {v!r} is not a connected or recorded output")
            out.append(m.slot[(c, var)])
        return out

    def run(self, m) -> tuple[float, float]:
        """Step to the stop time; returns the smallest and largest step used (s)."""
        a = self.spec
        unit, n_end = self._grid(m)
        m_max = max(2, int((a.h_max if a.h_max is not None else 1000 * unit) / unit + 1e-9))
        k = round((a.h_initial if a.h_initial is not None else 2 * unit) / unit)   # H in units
        k = max(2, min(m_max, k - (k % 2)))
        p = 2 if m.extrapolation == "linear" else 1
        expo = 1.0 / (p + 1)
        err_slots = self._error_slots(m)
        tol, etol = a.tolerance, a.energy_tolerance
        plans = m.order_plans
        used_min, used_max = math.inf, 0.0
        n = 0
        prog, last_p = m.progress, 0
        while n < n_end:
            t = m.t0 + n * unit
            m.t = t
            if n_end - n < 2:   # one unit left: a plain step of h_min
                m.communication_step(t, plans, unit)
                n += 1
                m.steps += 1
                m.t = m.t0 + n * unit
                m.point_reached(m.t)
                used_min = min(used_min, unit)
                continue
            k = min(k, (n_end - n) - ((n_end - n) % 2))
            H = k * unit
            s0 = m.save_state()
            m.communication_step(t, plans, H)
            big = [m.y[s] for s in err_slots]
            m.restore_state(s0)
            m.step_residual = 0.0
            half = (k // 2) * unit
            m.communication_step(t, plans, half)
            y_mid, t_mid = list(m.y), m.t0 + (n + k // 2) * unit
            m.communication_step(t_mid, plans, half)
            y = m.y
            err = 0.0
            for s, yb in zip(err_slots, big):
                e = abs(y[s] - yb) / (tol * (1.0 + abs(y[s])))
                if e > err:
                    err = e
            if etol is not None:
                err = max(err, m.step_residual / etol)
            if err <= 1.0 or k <= 2:
                m.free_state(s0)
                y_end = list(y)
                m.y[:] = y_mid
                m.point_reached(t_mid)
                m.y[:] = y_end
                n += k
                m.steps += 2
                m.t = m.t0 + n * unit
                m.point_reached(m.t)
                used_min, used_max = min(used_min, half), max(used_max, half)
                fac = a.max_growth if err == 0 else min(a.max_growth, a.safety * err ** -expo)
            else:
                m.restore_state(s0)
                m.free_state(s0)
                m.rejected += 1
                fac = max(0.2, a.safety * err ** -expo)
            k = int(k * fac)
            k = max(2, min(m_max, k - (k % 2)))
            if prog is not None and n - last_p >= n_end // 100:
                last_p = n
                prog(m.t)
        return used_min, used_max
