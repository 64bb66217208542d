"""Fixed-step, multi-rate co-simulation: the sweep orders, the input extrapolation and the loop.

Schemes (``scheme``):

* ``jacobi``: at a communication point every due component gets its inputs from the outputs as
  they are *before* anyone steps, then all step. Every connection is delayed by one step.
* ``gauss-seidel``: due components step one after another in ``system.order``; a component sees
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

The sweeps and :func:`extrapolated` serve the adaptive algorithm too (:mod:`.adaptive`).
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

from cosim.components import StepFailed
from cosim.master.native_loop import runner

if TYPE_CHECKING:
    from cosim.master.core import Master
    from cosim.master.plan import Slot

__all__ = ["FixedStep", "SWEEPS", "extrapolated", "n_steps", "advance"]


def jacobi(m: "Master", due: Sequence["Slot"], t: float, h: float) -> None:
    """Every due component gets its inputs, then all step, then all outputs are read."""
    for p in due:
        if p.in_port is not None:
            m._write_inputs(p, t, p.m * h)
    for p in due:
        m._step(p, t, p.m * h)
    for p in due:
        m._read(p, t + p.m * h)


def gauss_seidel(m: "Master", due: Sequence["Slot"], t: float, h: float) -> None:
    """Due components get their inputs, step and are read one after another."""
    if m.plain_sweep:
        _gauss_seidel_rows(m, _plain_rows(due), t, h)
        return
    for p in due:
        hp = p.m * h
        if p.in_port is not None:
            m._write_inputs(p, t, hp)
        m._step(p, t, hp)
        m._read(p, t + hp)


def _plain_rows(due: Sequence["Slot"]) -> list[tuple]:
    """The due slots with their components' calls bound, for :func:`_gauss_seidel_rows`."""
    return [(p, p.m, p.comp.write, p.comp.do_step, p.comp.read, p.in_port, p.in_get, p.read_port,
             p.a, p.b, p.index) for p in due]


def _gauss_seidel_rows(m: "Master", rows, t: float, h: float) -> None:
    """:func:`gauss_seidel` with ``Master._write_inputs``, ``_step`` and ``_read`` written out, for
    the plain configuration (:attr:`Master.plain_sweep`: constant extrapolation, no trace, no
    watchdog), over :func:`_plain_rows`: the same calls on the components, without three Python
    frames per component; the fixed-step loop binds the rows once per run."""
    y, t_last, t_prev = m.y, m.t_last, m.t_prev
    for p, mult, write, step, read, in_port, in_get, read_port, a, b, i in rows:
        hp = mult * h
        if in_port is not None:
            vals = p.held = in_get(y)
            try:
                write(in_port, vals)
            except StepFailed:
                raise
            except Exception as exc:  # noqa: BLE001 - as Master._write_inputs
                raise StepFailed(p.name, f"setReal(t={t:.9g})", f"{type(exc).__name__}: {exc}") from exc
        step(t, hp)
        p.steps += 1
        if read_port is not None:
            y[a:b] = read(read_port)
        t_prev[i] = t_last[i]
        t_last[i] = t + hp


#: scheme name -> sweep ``sweep(master, due, t, h)`` over one communication step
SWEEPS = {"jacobi": jacobi, "gauss-seidel": gauss_seidel}


def extrapolated(p: "Slot", t: float, h: float, y, y_prev, t_last, t_prev) -> list[float]:
    """The ``linear`` inputs of ``p`` for its step ``[t, t + h]`` (s): each source's line through
    its last two samples (``y_prev`` at ``t_prev``, ``y`` at ``t_last``) at mid-step."""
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


def n_steps(m: "Master") -> int:
    """Number of base steps of the fixed-step run (the last one covers the stop time)."""
    n = round((m.t_end - m.t0) / m.h)
    if n * m.h + m.t0 < m.t_end - 1e-9 * m.h:
        n += 1
    return n


def advance(m: "Master", count: int) -> None:
    """Do ``count`` base communication steps of the multi-rate schedule from the current one."""
    t0, h = m.t0, m.h
    n = n_steps(m)
    due, L = m.due, m.period
    every = m.record_every
    prog, pstep = m.progress, max(1, n // 100)
    record = m._record
    comm = m._comm_step
    k = m.steps
    m.plain_sweep = (m.extrapolation == "constant" and m.trace is None
                     and not {"_write_inputs", "_step", "_read"} & m.__dict__.keys())
    stop = min(n, k + count)
    native = runner(m) if m.plain_sweep and m._sweep is gauss_seidel else None
    if native is not None:       # every component an FMU on the C call path: the loop in C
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
    sweep = m._sweep
    if m.plain_sweep and sweep is gauss_seidel:   # the components' calls bound once for this run
        due = [_plain_rows(d) for d in due]
        m._sweep = _gauss_seidel_rows
    try:
        for k in range(k, stop):
            comm(t0 + k * h, due[k % L], h)
            k1 = k + 1
            m.steps = k1
            m.t = t0 + k1 * h
            if k1 % every == 0 or k1 == n:
                record(m.t)
            if prog is not None and k1 % pstep == 0:
                prog(m.t)
    finally:
        m._sweep = sweep


class FixedStep:
    """The fixed-step algorithm: base step ``h`` from ``t0`` to the stop time on a counted grid."""

    def run(self, m: "Master") -> tuple[float, float]:
        """Step to the stop time; returns the smallest and largest step used (s): ``h``, ``h``."""
        advance(m, n_steps(m) - m.steps)
        return m.h, m.h
