"""Fixed-step, multi-rate co-simulation: the Jacobi and Gauss-Seidel algorithms, the input
extrapolation and the stepping loop they share.

Coupling (the exchange within one communication step):

* :class:`Jacobi`: at a communication point every due component gets its inputs from the outputs
  as they are *before* anyone steps, then all step. Every connection is delayed by one step.
* :class:`GaussSeidel`: due components step one after another in ``system.order``; a component sees
  the outputs its predecessors produced in this step (for them no delay).

Multi-rate: component ``c`` steps every ``m_c`` base steps (``h_c = m_c h``, in s) at base indices
``k % m_c == 0``; the time grid is counted, ``t_k = t0 + k h``. A component samples its inputs at the
start of its own step and they are held (zero-order hold) over it (FMUs here cannot interpolate).

Extrapolation: ``constant`` holds the source's newest sample. ``linear`` feeds the value of the line
through the source's last two samples at the *middle* of the receiver's step (the best constant
over a held step; FMUs here cannot interpolate inputs): for a delayed signal (Jacobi, or a
Gauss-Seidel successor) that is an extrapolation, for a same-rate source that has already stepped
over exactly this interval (Gauss-Seidel predecessor) the mean of its samples at t and t + h. Both
schemes become second order in H. A slower source that is ahead (a multi-rate controller whose
held output covers the step) is passed unchanged, keeping its zero-order hold.

The adaptive algorithm (:mod:`.adaptive`) uses these exchanges and :func:`extrapolated` too.
"""
from __future__ import annotations

from typing import Any, Sequence

from cosim.components import StepFailed
from cosim.master.algorithm import Algorithm
from cosim.master.native_loop import runner
from cosim.master.schemes import GAUSS_SEIDEL, JACOBI

__all__ = ["FixedStep", "Jacobi", "GaussSeidel", "extrapolated", "n_steps"]

#: the master's exchange primitives; an instance attribute of one of these (instrumentation, the
#: step watchdog) keeps the loop on them instead of their bound, inlined form
_PRIMITIVES = {"write_inputs", "step", "read"}


def n_steps(m) -> int:
    """Number of base steps of the fixed-step run (the last one covers the stop time)."""
    n = round((m.t_end - m.t0) / m.h)
    if n * m.h + m.t0 < m.t_end - 1e-9 * m.h:
        n += 1
    return n


def extrapolated(p, t: float, h: float, y, y_prev, t_last, t_prev) -> list[float]:
    """The ``linear`` inputs of slot ``p`` for its step ``[t, t + h]`` (s): each source's line
    through its last two samples (``y_prev`` at ``t_prev``, ``y`` at ``t_last``) at mid-step."""
    tm = t + 0.5 * h
    vals = list(p.in_get(y))
    eps = 1e-9 * h
    for j, (s, src) in enumerate(zip(p.in_slots, p.in_src)):
        ts, tq = t_last[src], t_prev[src]
        if tq is None or not ts > tq:
            continue
        if ts < tm - eps:          # delayed: extrapolate the last two samples to mid-step
            vals[j] = y[s] + (y[s] - y_prev[s]) * (tm - ts) / (ts - tq)
        elif abs(tq - t) <= eps and abs(ts - t - h) <= eps:
            vals[j] = 0.5 * (y[s] + y_prev[s])   # same-rate, already stepped: mid-step value
    return vals


class FixedStep(Algorithm):
    """Base step ``h`` from ``t0`` to the stop time on a counted grid; the coupling's
    :meth:`exchange` within each communication step."""

    def run(self, m) -> tuple[float, float]:
        """Step to the stop time; returns the smallest and largest step used (s): ``h``, ``h``."""
        self.advance(m, n_steps(m) - m.steps)
        return m.h, m.h

    def plain(self, m) -> bool:
        """The master's plain configuration: constant extrapolation, no trace, no primitive
        replaced on the instance; the exchange may then call the components directly."""
        return (m.extrapolation == "constant" and m.trace is None
                and not _PRIMITIVES & m.__dict__.keys())

    def bound_exchange(self, m, due: Sequence[Any]):
        """``(exchange, due)`` for the loop: by default this algorithm's :meth:`exchange` on the
        slots themselves; a coupling may bind the components' calls once per run instead."""
        return self.exchange, due

    def advance(self, m, count: int) -> None:
        """Do ``count`` base communication steps of the multi-rate schedule from the current one."""
        t0, h = m.t0, m.h
        n = n_steps(m)
        due, period = m.due, m.period
        every = m.record_every
        prog, pstep = m.progress, max(1, n // 100)
        point = m.point_reached
        comm = m.communication_step
        k = m.steps
        stop = min(n, k + count)
        native = runner(m) if isinstance(self, GaussSeidel) and self.plain(m) else None
        if native is not None:       # every component on the C loop's path (native_loop): the loop in C
            while m.steps < stop:
                k1 = m.steps
                nxt = min(stop, (k1 // pstep + 1) * pstep) if prog is not None else stop
                more = native(nxt)
                if prog is not None and m.steps % pstep == 0:
                    prog(m.t)
                if not more:
                    break
            k = m.steps
            if k >= stop:
                return
        exchange = m.exchange
        bound, due = self.bound_exchange(m, due) if self.plain(m) else (self.exchange, due)
        m.exchange = bound
        try:
            for k in range(k, stop):
                comm(t0 + k * h, due[k % period], h)
                k1 = k + 1
                m.steps = k1
                m.t = t0 + k1 * h
                if k1 % every == 0 or k1 == n:
                    point(m.t)
                if prog is not None and k1 % pstep == 0:
                    prog(m.t)
        finally:
            m.exchange = exchange


class Jacobi(FixedStep):
    """Every due component gets its inputs, then all step, then all outputs are read."""
    name = JACOBI

    def exchange(self, m, due: Sequence[Any], t: float, h: float) -> None:
        for p in due:
            if p.in_port is not None:
                m.write_inputs(p, t, p.m * h)
        for p in due:
            m.step(p, t, p.m * h)
        for p in due:
            m.read(p, t + p.m * h)


class GaussSeidel(FixedStep):
    """Due components get their inputs, step and are read one after another."""
    name = GAUSS_SEIDEL

    def exchange(self, m, due: Sequence[Any], t: float, h: float) -> None:
        for p in due:
            hp = p.m * h
            if p.in_port is not None:
                m.write_inputs(p, t, hp)
            m.step(p, t, hp)
            m.read(p, t + hp)

    def bound_exchange(self, m, due):
        """The plain loop's exchange with ``write_inputs``, ``step`` and ``read`` written out, over
        each due list's slots with their components' calls bound once per run: the same calls on
        the components, without three Python frames per component."""
        return _gauss_seidel_bound, [_bound_rows(d) for d in due]


def _bound_rows(due: Sequence[Any]) -> list[tuple]:
    """The due slots with their components' calls bound, for :func:`_gauss_seidel_bound`."""
    return [(p, p.m, p.comp.write, p.comp.do_step, p.comp.read, p.in_port, p.in_get, p.read_port,
             p.a, p.b, p.index) for p in due]


def _gauss_seidel_bound(m, rows, t: float, h: float) -> None:
    """:meth:`GaussSeidel.exchange` over :func:`_bound_rows` (as ``Master.write_inputs``, ``step``
    and ``read`` do it in the plain configuration)."""
    y, t_last, t_prev = m.y, m.t_last, m.t_prev
    for p, mult, write, step, read, in_port, in_get, read_port, a, b, i in rows:
        hp = mult * h
        if in_port is not None:
            vals = p.held = in_get(y)
            try:
                write(in_port, vals)
            except StepFailed:
                raise
            except Exception as exc:  # noqa: BLE001 - as Master.write_inputs
                raise StepFailed(p.name, f"setReal(t={t:.9g})", f"{type(exc).__name__}: {exc}") from exc
        step(t, hp)
        p.steps += 1
        if read_port is not None:
            y[a:b] = read(read_port)
        t_prev[i] = t_last[i]
        t_last[i] = t + hp
