"""The plain fixed-step Gauss-Seidel loop run in C when every component is an FMU on the C call path
or an in-process block.

:meth:`cosim.master.fixed_step.GaussSeidel.advance` hands a run to :func:`runner` when the
master's loop is plain (constant extrapolation, no trace, no watchdog, no power bonds, every
recorded column a Real signal, no retract in progress, nothing wrapped on the instances, no
observer beyond the recorder and the safety monitor) and every component is a
:class:`cosim.components.fmu.CCallPath` or a :class:`cosim.components.inprocess.BlockComponent`
whose inputs are Real inputs, none with its calls wrapped on the instance.
``cosim_fmi2_call.run_rows`` (``cosim/fmi/native/fmi2_call.c``) then does, per base step, what the
Gauss-Seidel exchange and :meth:`Master.communication_step` with those two observers do: each due
FMU's fmi2SetReal of its inputs gathered from ``y``, fmi2DoStep and fmi2GetReal into ``y`` (a
block's inputs written into its ``values`` as floats, its ``do_step`` called and its outputs read
back), the sum of ``y`` and the safety limits, and the recorder's row, for many steps per call.
The same calls with the same values in the same order: results are bit for bit those of the
Python loop.

Whatever needs Python returns to it: a failed FMI call or a block's exception (raised as the
StepFailed the Python loop raises; a NaN among a block's inputs, which its write refuses, blames
the NaN's producer as there), a step whose signals must be checked (a non-finite sum or a crossed
limit: the master's own checks then run on it), a full recorder chunk, the progress callback, a signal (Ctrl-C). The
master's own state (``y``, the slots' step counts, held inputs and sample times) is written back
whenever the loop returns, with interrupts held (:mod:`cosim.master.interrupts`), so a signal
that lands meanwhile cannot leave the recorder's rows ahead of the master's count.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from cosim.components import StepFailed
from cosim.fmi.runtime import call_module
from cosim.master.interrupts import holding_interrupts

__all__ = ["runner"]

_CALLS = ("setReal", "doStep", "getReal")
#: calls that, wrapped on an instance (instrumentation, tests), keep the loop in Python
_WRAPPED_CALLS = {"write", "do_step", "read"}
_WRAPPED_MASTER = {"communication_step", "_check_outputs", "point_reached"}


def runner(m) -> Callable[[int], None] | None:
    """``run(k_stop)``: the plain Gauss-Seidel loop's base steps from ``m.steps`` to ``k_stop`` in
    C, or None when the loop must stay in Python (see the module docstring)."""
    mon = m._monitor
    plan = m.plan
    if (m.bonds or plan.int_cols or m.extra_observers
            or mon._retract_until is not None
            or _WRAPPED_MASTER & m.__dict__.keys()
            or not all(_on_c_path(p) for p in m.plans)):
        return None
    loop = m.__dict__.get("_native_loop")
    if loop is None:        # built once per master: its components, ports and limits are fixed
        mod = call_module()     # None without a C compiler (then no FMU is on the C call path)
        if mod is None:
            return None
        loop = m._native_loop = _Loop(m, mod)
    return loop.run


def _on_c_path(p) -> bool:
    """Whether ``run_rows`` can do slot ``p``'s exchange: an FMU on the C call path, or an
    in-process block whose connected inputs are all Real inputs; nothing wrapped on the instance."""
    from cosim.components.fmu import CCallPath
    from cosim.components.inprocess import BlockComponent

    c = p.comp
    if _WRAPPED_CALLS & vars(c).keys():
        return False
    if isinstance(c, CCallPath):
        return True
    return type(c) is BlockComponent and (p.in_port is None or p.in_port.real_inputs)


class _Loop:
    """The arrays ``run_rows`` reads and writes, and the write-back into the master."""

    def __init__(self, m, mod):
        from cosim.components.inprocess import BlockComponent

        self.m, self.mod = m, mod
        slots = m.plans
        R = len(slots)
        self.rows_ptr = np.zeros((R, 8), dtype=np.uint64)
        self.rows_int = np.zeros((R, 6), dtype=np.int64)
        ins: list[int] = []
        #: per block row: (block, input indices, the inputs last written, output indices); the
        #: arrays' addresses are in rows_ptr, so they live as long as the loop
        self.blocks: dict[int, tuple] = {}
        for r, p in enumerate(slots):
            c = p.comp
            ip, rp = p.in_port, p.read_port
            if isinstance(c, BlockComponent):
                b = (c.block, np.array(list(ip) if ip else [0], dtype=np.int64),
                     np.zeros(max(len(ip) if ip else 0, 1)),
                     np.array(list(rp) if rp else [0], dtype=np.int64))
                self.blocks[r] = b
                self.rows_ptr[r] = (0, 0, 0, id(b[0]), b[1].ctypes.data, b[2].ctypes.data,
                                    b[3].ctypes.data, 0)
                self.rows_int[r] = (len(ip) if ip else 0, len(ins), len(rp) if rp else 0, p.a,
                                    p.m, 0)
            else:
                self.rows_ptr[r] = (c._set_fn, c._get_fn, c._step_fn, c._c,
                                    ip.vr_addr if ip else 0, ip.val_addr if ip else 0,
                                    rp.vr_addr if rp else 0, rp.val_addr if rp else 0)
                self.rows_int[r] = (ip.n if ip else 0, len(ins), rp.n if rp else 0, p.a, p.m,
                                    (1 if c.no_set_prior else 0) | (2 if c.in_python else 0))
            ins += p.in_slots
        self.in_slots = np.array(ins or [0], dtype=np.int64)
        pos = {id(p): r for r, p in enumerate(slots)}
        off, due = [0], []
        for d in m.due:
            due += [pos[id(p)] for p in d]
            off.append(len(due))
        self.due_off = np.array(off, dtype=np.int64)
        self.due_rows = np.array(due or [0], dtype=np.int64)
        self.y = np.zeros(max(m.nslots, 1))
        lims = m._limits
        self.lim_slot = np.array([s for s, *_ in lims] or [0], dtype=np.int64)
        self.lim_lo = np.array([-math.inf if lo is None else lo for _, lo, *_ in lims] or [0.0])
        self.lim_hi = np.array([math.inf if hi is None else hi for _, _, hi, *_ in lims] or [0.0])
        self.n_limits = len(lims)
        self.rec_map = np.array(m.plan.rec_slots or [0], dtype=np.int64)
        self.t_last = np.zeros(R)
        self.t_prev = np.zeros(R)
        self.counts = np.zeros(R, dtype=np.int64)
        self.state = np.zeros(6, dtype=np.int64)
        self.slots = slots

    def _spec(self, chunk) -> tuple:
        m = self.m
        a = lambda x: x.ctypes.data   # noqa: E731
        return (a(self.rows_ptr), a(self.rows_int), a(self.in_slots), a(self.due_off),
                a(self.due_rows), a(self.y), m.nslots, a(self.lim_slot), a(self.lim_lo),
                a(self.lim_hi), self.n_limits, a(self.rec_map), chunk.ctypes.data,
                chunk.shape[0], chunk.shape[1], a(self.t_last), a(self.t_prev), a(self.counts),
                a(self.state), m.period)

    def run(self, k_stop: int) -> bool:
        """Base steps ``m.steps .. k_stop - 1``; the master's state is current on return and on
        any exception. False: a retract began, the rest of the run is the Python loop's."""
        m = self.m
        rec = m.recorder
        self.y[:m.nslots] = m.y
        for r, p in enumerate(self.slots):
            tp = m.t_prev[p.index]
            self.t_last[r], self.t_prev[r] = m.t_last[p.index], math.nan if tp is None else tp
        for r, (_, _, held, _) in self.blocks.items():
            p = self.slots[r]
            if p.in_port is not None and p.held is not None and len(p.held) == len(p.in_port):
                held[:len(p.held)] = p.held
        self.counts[:] = 0
        while m.steps < k_stop:
            chunk, row = rec.native_chunk()
            self.state[:] = (m.steps, row, 0, 0, 0, 0)
            raised = None
            try:
                code = self.mod.run_rows(self, self._spec(chunk), m.t0, m.h, k_stop, m.n_steps(),
                                         m.record_every)
            except Exception as exc:  # noqa: BLE001 - a block's, raised below as the Python loop does
                raised = exc
            finally:
                with holding_interrupts():     # the counts, rows and held values agree
                    self._write_back()
            if raised is not None:
                self._block_raised(raised)
            if code == 1:
                self._failed()
            elif code == 2:
                self._check_in_python()
                if m._monitor._retract_until is not None:   # checked every step from now on
                    return False
        return True

    def _write_back(self) -> None:
        m, st = self.m, self.state
        k = int(st[0])
        m.y[:] = self.y[:m.nslots].tolist()
        m.recorder.native_rows(int(st[2]))
        for r, p in enumerate(self.slots):
            n = int(self.counts[r])
            if r in self.blocks:
                if p.in_port is not None and (n or p.held is not None):
                    p.held = self.blocks[r][2][:len(p.in_port)].tolist()
            elif p.in_port is not None:    # the values last written (by this loop or before it)
                p.held = p.in_port.doubles.tolist()
            if n:
                p.steps += n
                i = p.index
                m.t_last[i] = float(self.t_last[r])
                tp = float(self.t_prev[r])
                m.t_prev[i] = None if math.isnan(tp) else tp
        self.counts[:] = 0
        m.steps = k
        m.t = m.t0 + k * m.h

    def _failed(self) -> None:
        """The FMI call that failed, raised as the Python loop raises it (a NaN that reached this
        component blamed on its producer first)."""
        m, st = self.m, self.state
        r = int(st[3])
        p = self.slots[r]
        call = int(st[4])
        t = m.t0 + int(st[0]) * m.h
        if r in self.blocks:    # its inputs refused, as its write refuses them (a NaN among them)
            exc = StepFailed(p.name, f"setReal(t={t:.9g})", "non-finite or misplaced inputs")
        else:
            what = (f"doStep(t={t:.9g}, h={p.m * m.h:.9g})" if call == 1 else _CALLS[call])
            exc = StepFailed(p.name, what, p.comp._reason())
        m._nonfinite(t, m.h, exc)
        raise exc

    def _block_raised(self, exc: Exception) -> None:
        """An exception out of ``run_rows``: a block's do_step raised (state: its row, call 1,
        status -1), raised as the StepFailed of :meth:`BlockComponent.do_step`; anything else as
        it is."""
        m, st = self.m, self.state
        r = int(st[3])
        if not (st[5] == -1 and st[4] == 1 and r in self.blocks):
            raise exc
        p = self.slots[r]
        t = m.t0 + int(st[0]) * m.h
        failed = p.comp.step_failed(t, p.m * m.h, exc)
        m._nonfinite(t, m.h, failed)
        raise failed from exc

    def _check_in_python(self) -> None:
        """Step ``m.steps``'s exchange is done: the master's checks, then its count and row."""
        m = self.m
        k = m.steps
        m._check_outputs(m.t0 + k * m.h, m.h)
        k1 = k + 1
        m.steps = k1
        m.t = m.t0 + k1 * m.h
        if k1 % m.record_every == 0 or k1 == m.n_steps():
            m.point_reached(m.t)
