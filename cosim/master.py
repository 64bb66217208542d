"""The co-simulation master: owns time and component state, exchanges signals, knows no physics.

Schemes (``scheme``):

* ``jacobi``: at a communication point every due component gets its inputs from the outputs as
  they are *before* anyone steps, then all step. Every connection is delayed by one step.
* ``gauss-seidel``: due components step one after another in ``system.order``; a component sees
  the outputs its predecessors produced in this step (for them no delay).

Multi-rate: component ``c`` steps every ``m_c`` base steps (``h_c = m_c h``) at base indices
``k % m_c == 0``; the time grid is counted, ``t_k = t0 + k h``. A component samples its inputs at the
start of its own step and they are held (zero-order hold) over it (FMUs here cannot interpolate).

Extrapolation: ``constant`` holds the source's newest sample. ``linear`` feeds the value of the line
through the source's last two samples at the *middle* of the receiver's step (the best constant
over a held step; FMUs here cannot interpolate inputs): for a delayed signal (Jacobi, or a
Gauss-Seidel successor) that is an extrapolation, for a same-rate source that has already stepped
over exactly this interval (Gauss-Seidel predecessor) the mean of its samples at t and t + h. Both
schemes become second order in H. A slower source that is ahead (a multi-rate controller whose
held output covers the step) is passed unchanged, keeping its zero-order hold.

Adaptive mode (fixed-rate systems): macro step H on a counted grid of ``h_min`` units; each step is
done as one step of H and, from the restored state, two of H/2 (step doubling). The difference on
the connected outputs, and optionally the energy residual at the power bonds, decide acceptance;
a rejected step rolls back every component with get/set state. The accepted path is the two halves.

Energy residual of a bond (force F out of component B into A, velocity v out of A into B), per step:
``|integral(u_F v - F u_v) dt|`` (trapezoid) where ``u_F``, ``u_v`` are the held inputs: zero for an
exact coupling, a measure of the energy the coupling creates or destroys (ECCO, Sadjina et al. 2017).
"""
from __future__ import annotations

import math
import sys
import time as _time
from dataclasses import dataclass, field
from fnmatch import fnmatchcase
from math import gcd
from operator import itemgetter
from pathlib import Path
from typing import Any, Callable, Sequence

from cosim.components import StepFailed
from cosim.errors import InputError
from cosim.results.recorder import Column, Recorder
from cosim.safety import SafetyStop, resolved_limits
from cosim.system import System

__all__ = ["Master", "RunResult", "run_scenario", "select_columns", "note_interrupt"]

#: reasons noted by signal handlers (``cosim run``): a signal raised inside an FMU's Python code
#: surfaces as a failed FMI call of that FMU, which is then reported as the interrupt it was.
_INTERRUPTS: list[str] = []


def note_interrupt(reason: str) -> None:
    """Called by a signal handler before it raises KeyboardInterrupt (see ``cosim run``)."""
    _INTERRUPTS.append(reason)


@dataclass
class RunResult:
    status: str                          # "ok" | "failed"
    master: str
    step_size_s: float
    sim_time_s: float                    # simulated time reached
    wall_time_s: float
    realtime_factor: float | None
    steps: int                           # accepted communication steps (base grid points advanced)
    rejected_steps: int = 0
    component_steps: dict[str, int] = field(default_factory=dict)   # doStep calls (incl. trials)
    energy_residual_J: dict[str, float] = field(default_factory=dict)  # sum over steps of |residual|
    energy_residual_signed_J: dict[str, float] = field(default_factory=dict)
    adaptive: bool = False
    h_used_min_s: float | None = None
    h_used_max_s: float | None = None
    failed_time_s: float | None = None
    failed_component: str | None = None
    reason: str | None = None
    safety_events: list = field(default_factory=list)   # breaches: {time_s, signal, value, ...}
    recorder: Recorder | None = None
    out_dir: Path | None = None

    def stats(self) -> dict[str, Any]:
        keys = ("status", "master", "step_size_s", "sim_time_s", "wall_time_s", "realtime_factor",
                "steps", "rejected_steps", "component_steps", "energy_residual_J",
                "energy_residual_signed_J", "adaptive", "h_used_min_s", "h_used_max_s",
                "failed_time_s", "failed_component", "reason", "safety_events")
        return {k: getattr(self, k) for k in keys}

    def data(self) -> dict:
        """Recorded columns as NumPy arrays (``time`` plus ``comp.var``)."""
        return self.recorder.data() if self.recorder is not None else {}


def select_columns(system: System, patterns: Sequence[str], file: str = "") -> list[tuple[str, str]]:
    """(component, variable) pairs matching ``comp.var`` fnmatch patterns; empty = all outputs."""
    out: list[tuple[str, str]] = []
    if not patterns:
        for n, c in system.components.items():
            out += [(n, v.name) for v in c.outputs() if v.type != "String"]
        return out
    seen = set()
    for i, p in enumerate(patterns):
        hit = False
        for n, c in system.components.items():
            for v in c.variables.values():
                if v.type == "String":
                    continue
                full = f"{n}.{v.name}"
                if full == p or (any(ch in p for ch in "*?[") and fnmatchcase(full, p)
                                 and v.causality != "parameter"):
                    hit = True
                    if full not in seen:
                        seen.add(full)
                        out.append((n, v.name))
        if not hit:
            raise InputError(f"{file + ': ' if file else ''}record[{i}]: {p!r} matches no variable")
    return out


class _C:
    """Per-component plan of the master (prepared once)."""
    __slots__ = ("name", "comp", "index", "m", "a", "b", "read_port", "in_port", "in_slots",
                 "in_get", "in_src", "in_vars", "held", "int_vrs", "bool_vrs", "steps")


class Master:
    """Fixed-step / multi-rate / adaptive master over a built :class:`System`.

    Parameters
    ----------
    system : the components and connections.
    start_time, stop_time, step_size : seconds; ``step_size`` is the base communication step (and
        ``h_min``'s default in adaptive mode).
    scheme : ``jacobi`` | ``gauss-seidel``.
    extrapolation : ``constant`` | ``linear``.
    record : list of (component, variable) to record (default: all outputs).
    adaptive : a :class:`cosim.scenario.schema.AdaptiveSpec` with ``enabled`` True, or None.
    trace : a list to append ``(event, component, t, h)`` events to (step-order tests).
    progress : called as ``progress(t)`` about every 1 % of the run.
    step_timeout : seconds one component call (doStep) may take; see :mod:`cosim.watchdog`.
    safety : a :class:`cosim.safety.SafetySpec` (limits watched after every communication step).

    Faults (any of them ends the run as ``failed`` naming component, time and reason): a failed
    or raising doStep/setReal/getReal, a non-finite (NaN/inf) output read by the master (a failure
    of the component that produced it), a step timeout, Ctrl-C/SIGTERM, a safety stop.
    """

    def __init__(self, system: System, *, start_time: float = 0.0, stop_time: float,
                 step_size: float, scheme: str = "gauss-seidel", extrapolation: str = "constant",
                 record: Sequence[tuple[str, str]] | None = None, adaptive=None,
                 trace: list | None = None, progress: Callable[[float], None] | None = None,
                 record_every: int = 1, step_timeout: float | None = None, safety=None):
        if scheme not in ("jacobi", "gauss-seidel"):
            raise InputError(f"master: unknown scheme {scheme!r} (jacobi | gauss-seidel)")
        if extrapolation not in ("constant", "linear"):
            raise InputError(f"extrapolation: unknown {extrapolation!r} (constant | linear)")
        if not (step_size > 0 and math.isfinite(step_size)):
            raise InputError(f"step_size: must be positive, got {step_size!r}")
        if not stop_time > start_time:
            raise InputError(f"stop_time: must exceed start_time, got {stop_time!r}")
        self.system = system
        self.t0, self.t_end, self.h = float(start_time), float(stop_time), float(step_size)
        self.scheme, self.extrapolation = scheme, extrapolation
        self.trace = trace
        self.progress = progress
        self.record_every = int(record_every)
        self.adaptive = adaptive if adaptive is not None and adaptive.enabled else None
        if self.adaptive is not None:
            bad = [n for n, m in system.multiples.items() if m != 1]
            if bad:
                raise InputError(f"experiment.adaptive: multi-rate components {bad} are not "
                                 f"supported in adaptive mode (step_multiple must be 1)")
        comps = system.components
        names = list(comps)
        for c in comps.values():        # adaptive: rejected steps are rolled back with setFMUstate
            c.no_set_prior = self.adaptive is None
        self.record_pairs = list(record) if record is not None else select_columns(system, [])
        if step_timeout is not None and not (step_timeout > 0 and math.isfinite(step_timeout)):
            raise InputError(f"experiment.step_timeout_s: must be positive, got {step_timeout!r}")
        self.step_timeout = step_timeout
        self._cur = None
        self._watchdog = None
        limits = []
        for i, lim in enumerate(resolved_limits(safety)):
            c, _, v = lim.signal.partition(".")
            key = f"safety: limit on {lim.signal!r}"
            if c not in comps:
                raise InputError(f"{key}: unknown component {c!r}; known: {', '.join(comps)}")
            vi = comps[c].var(v, key)
            if vi.type != "Real":
                raise InputError(f"{key}: {vi.type} variable; only Real signals can be watched")
            limits.append((c, v, lim))
        self.safety = safety if limits else None
        self.safety_events: list[dict] = []
        self._retract_until = None
        self._breach_t = None
        if self.safety is not None and safety.action == "retract":
            c, _, v = safety.retract_input.partition(".")
            key = f"safety.retract_input: {safety.retract_input!r}"
            if c not in comps:
                raise InputError(f"{key}: unknown component {c!r}; known: {', '.join(comps)}")
            vi = comps[c].var(v, key)
            if vi.causality not in ("input", "parameter") or vi.type != "Real":
                raise InputError(f"{key}: must be a Real input, is a {vi.type} {vi.causality}")
            self._retract = (comps[c], vi.vr)
        # -- slots: per component a contiguous slice of y with every Real it must read ---------
        reads: dict[str, list[str]] = {n: [] for n in names}

        def need(n, v):
            if v not in reads[n]:
                reads[n].append(v)

        for c in system.connections:
            need(c.src, c.src_var)
        for c, v, _ in limits:
            need(c, v)
        for b in system.bonds:
            need(*b.force)
            need(*b.velocity)
        int_rec: dict[str, list[str]] = {n: [] for n in names}
        for n, v in self.record_pairs:
            t = comps[n].var(v).type
            if t == "Real":
                need(n, v)
            else:
                int_rec[n].append(v)
        self.plans: list[_C] = []
        self.slot: dict[tuple[str, str], int] = {}
        pos = 0
        for i, n in enumerate(names):
            p = _C()
            p.name, p.comp, p.index, p.m, p.steps = n, comps[n], i, system.multiples[n], 0
            vrs = [comps[n].var(v).vr for v in reads[n]]
            p.a, p.b = pos, pos + len(vrs)
            for j, v in enumerate(reads[n]):
                self.slot[(n, v)] = pos + j
            pos += len(vrs)
            p.read_port = comps[n].real_port(vrs) if vrs else None
            p.int_vrs = [(v, comps[n].var(v)) for v in int_rec[n]]
            self.plans.append(p)
        self.nslots = pos
        self._slot_owner = [(p, v) for p in self.plans for v in reads[p.name]]
        self._limits = [(self.slot[(c, v)], lim.min, lim.max, lim.signal, c) for c, v, lim in limits]
        self.y = [0.0] * pos
        self.y_prev = [0.0] * pos
        self.t_last = [start_time] * len(names)
        self.t_prev: list[float | None] = [None] * len(names)
        self.src_index = {n: i for i, n in enumerate(names)}
        for p in self.plans:
            ins = [c for c in system.connections if c.dst == p.name]
            p.in_vars = [c.dst_var for c in ins]
            p.in_slots = [self.slot[(c.src, c.src_var)] for c in ins]
            p.in_src = [self.src_index[c.src] for c in ins]
            p.in_port = p.comp.real_port([p.comp.var(c.dst_var).vr for c in ins]) if ins else None
            if len(ins) == 1:
                s0 = p.in_slots[0]
                p.in_get = lambda y, s0=s0: (y[s0],)
            elif ins:
                p.in_get = itemgetter(*p.in_slots)
            else:
                p.in_get = None
            p.held = [c.initial if c.initial is not None else p.comp.var(c.dst_var).start or 0.0
                      for c in ins]
        self.order_plans = [self.plans[self.src_index[n]] for n in system.order]
        self.init_plans = [self.plans[self.src_index[n]] for n in (system.init_order or system.order)]
        # -- multi-rate schedule: due components per residue of k modulo the lcm -------------------
        L = 1
        for m in system.multiples.values():
            L = L * m // gcd(L, m)
        self.period = L
        self.due = [[p for p in self.order_plans if k % p.m == 0] for k in range(L)]
        # -- recording --------------------------------------------------------------------------
        cols = []
        for n, v in self.record_pairs:
            vi = comps[n].var(v)
            cols.append(Column(f"{n}.{v}", vi.unit, vi.description, vi.type))
        self.recorder = Recorder(cols)
        real_idx = []
        self._int_cols = []   # (column index, plan, vi)
        for j, (n, v) in enumerate(self.record_pairs):
            vi = comps[n].var(v)
            if vi.type == "Real":
                real_idx.append((j, self.slot[(n, v)]))
            else:
                self._int_cols.append((j, self.plans[self.src_index[n]], vi))
        self._all_real_in_order = (not self._int_cols and [s for _, s in real_idx] == list(range(pos)))
        self._rec_slots = [s for _, s in real_idx]
        self._row = [0.0] * len(cols)
        self._real_pos = [j for j, _ in real_idx]
        # all-Real records in column order (the usual case): one C-level gather per row
        self._rec_get = (itemgetter(*self._rec_slots)
                         if not self._int_cols and len(self._rec_slots) > 1
                         and self._real_pos == list(range(len(cols))) else None)
        # -- bonds -------------------------------------------------------------------------------
        self.bonds = []
        for b in system.bonds:
            pf = self.plans[self.src_index[b.force_in[0]]]      # velocity side receives the force
            pv = self.plans[self.src_index[b.velocity_in[0]]]   # force side receives the velocity
            self.bonds.append((b.name, self.slot[b.force], self.slot[b.velocity],
                               pf, pf.in_vars.index(b.force_in[1]),
                               pv, pv.in_vars.index(b.velocity_in[1])))
        self.residual = {b[0]: 0.0 for b in self.bonds}
        self.residual_signed = {b[0]: 0.0 for b in self.bonds}
        self.steps = 0
        self.rejected = 0
        self.t = self.t0
        self._last_residual = 0.0
        self._initialized = False

    # ------------------------------------------------------------------------------------------
    @classmethod
    def from_scenario(cls, scenario, system: System, **kw) -> "Master":
        ex = scenario.experiment
        return cls(system, start_time=ex.start_time, stop_time=ex.stop_time, step_size=ex.step_size,
                   scheme=ex.master, extrapolation=ex.extrapolation,
                   record=select_columns(system, scenario.record, str(scenario.path or "")),
                   adaptive=ex.adaptive,
                   record_every=ex.record_every, step_timeout=ex.step_timeout_s,
                   safety=scenario.sections.get("safety"), **kw)

    # -- initialisation -------------------------------------------------------------------------
    def initialize(self) -> None:
        """setup -> enter init -> inputs from upstream (or the connection's initial) -> exit init, in
        ``system.init_order`` (default ``system.order``); then read every output at t0 and record
        the first row."""
        done = set()
        watched = self._watchdog is not None
        for p in self.init_plans:
            c = p.comp
            if watched:                  # the step timeout covers initialisation too
                self._cur = (p, self.t0, _time.perf_counter())
            c.setup(self.t0, self.t_end)
            c.enter_initialization()
            if p.in_port is not None:
                vals = list(p.held)
                for j, (s, src) in enumerate(zip(p.in_slots, p.in_src)):
                    if src in done:
                        vals[j] = self.y[s]
                p.held = vals
                self._write(p, vals, self.t0)
            c.exit_initialization()
            self._cur = None
            self._read(p, self.t0)
            done.add(p.index)
        for p in self.plans:
            self._read(p, self.t0)
            self.t_prev[p.index] = None
        self._initialized = True
        self._record(self.t0)

    # -- hot loop pieces ------------------------------------------------------------------------
    def _read(self, p: _C, t: float) -> None:
        if p.read_port is not None:
            a, b = p.a, p.b
            if self.extrapolation == "linear":
                self.y_prev[a:b] = self.y[a:b]
            self.y[a:b] = p.comp.read(p.read_port)
        i = p.index
        self.t_prev[i] = self.t_last[i]
        self.t_last[i] = t

    def _write_inputs(self, p: _C, t: float, h: float) -> None:
        y = self.y
        if self.extrapolation == "constant":
            vals = p.in_get(y)
        else:
            tm = t + 0.5 * h
            vals = list(p.in_get(y))
            yp, tl, tp = self.y_prev, self.t_last, self.t_prev
            eps = 1e-9 * h
            for j, (s, src) in enumerate(zip(p.in_slots, p.in_src)):
                ts, tq = tl[src], tp[src]
                if tq is None or not ts > tq:
                    continue
                if ts < tm - eps:          # delayed: extrapolate the last two samples to mid-step
                    vals[j] = y[s] + (y[s] - yp[s]) * (tm - ts) / (ts - tq)
                elif abs(tq - t) <= eps and abs(ts - t - h) <= eps:
                    vals[j] = 0.5 * (y[s] + yp[s])   # same-rate, already stepped: mid-step value
        p.held = vals
        try:
            p.comp.write(p.in_port, vals)
        except StepFailed:
            raise
        except Exception as exc:  # noqa: BLE001 - e.g. a block's BlockError on a NaN input
            raise StepFailed(p.name, f"setReal(t={t:.9g})", f"{type(exc).__name__}: {exc}") from exc
        if self.trace is not None:
            self.trace.append(("set", p.name, t, h))

    def _write(self, p: _C, vals, t: float) -> None:
        try:
            p.comp.write(p.in_port, vals)
        except StepFailed:
            raise
        except Exception as exc:  # noqa: BLE001
            raise StepFailed(p.name, f"setReal(t={t:.9g})", f"{type(exc).__name__}: {exc}") from exc

    def _step_watched(self, p: _C, t: float, h: float) -> None:
        """:meth:`_step` under the watchdog (``step_timeout``): marks the call in progress."""
        self._cur = (p, t, _time.perf_counter())
        try:
            p.comp.do_step(t, h)
        except StepFailed as exc:
            self._cur = None
            w = self._watchdog
            if w is not None and w.fired is not None:
                raise StepFailed(p.name, exc.call, self._timeout_reason()) from exc
            raise
        self._cur = None
        p.steps += 1
        if self.trace is not None:
            self.trace.append(("step", p.name, t, h))

    def _timeout_reason(self) -> str:
        name, t, el = self._watchdog.fired
        return (f"step timeout: call at t={t:.9g} still running after {el:.3g} s "
                f"(experiment.step_timeout_s = {self.step_timeout:g} s)")

    def _nonfinite(self, t: float, h: float, cause: BaseException | None = None) -> None:
        """Raise StepFailed for the first component (in step order) with a NaN/inf output."""
        y = self.y
        for p in self.order_plans:
            for s in range(p.a, p.b):
                if not math.isfinite(y[s]):
                    var = self._slot_owner[s][1]
                    raise StepFailed(p.name, f"getReal(t={t + h:.9g})",
                                     f"non-finite output {var} = {y[s]!r}") from cause

    def _check_limits(self, t: float) -> None:
        """Safety limits on the values just read (``t`` = the new communication point)."""
        y = self.y
        sf = self.safety
        for s, lo, hi, sig, comp in self._limits:
            x = y[s]
            if (hi is not None and x > hi) or (lo is not None and x < lo):
                if any(e["signal"] == sig for e in self.safety_events):
                    continue
                kind, bound = ("max", hi) if hi is not None and x > hi else ("min", lo)
                self.safety_events.append(dict(time_s=t, signal=sig, value=x, limit=kind,
                                               bound=bound, action=sf.action))
                msg = f"safety: {sig} = {x:.6g} {'>' if kind == 'max' else '<'} {kind} {bound:g} at t={t:.9g} s"
                if sf.action == "stop":
                    self._breach_t = t
                    raise SafetyStop(comp, msg)
                if self._retract_until is None:
                    comp_, vr = self._retract
                    comp_.set_real([vr], [1.0])
                    self._retract_until = t + sf.retract_time_s
                    self._retract_msg, self._retract_comp = msg, comp
        if self._retract_until is not None and t >= self._retract_until - 1e-9 * self.h:
            self._breach_t = t
            raise SafetyStop(self._retract_comp, f"{self._retract_msg}; retracted "
                             f"({sf.retract_input} = 1) for {sf.retract_time_s:g} s, then stopped")

    def _step(self, p: _C, t: float, h: float) -> None:
        p.comp.do_step(t, h)
        p.steps += 1
        if self.trace is not None:
            self.trace.append(("step", p.name, t, h))

    def _comm_step(self, t: float, due: Sequence[_C], h: float) -> None:
        """One communication step from ``t``; a due component steps ``p.m * h``."""
        bonds = self.bonds
        if bonds:
            y = self.y
            before = [(y[sf], y[sv]) for _, sf, sv, *_ in bonds]
        try:
            if self.scheme == "jacobi":
                for p in due:
                    if p.in_port is not None:
                        self._write_inputs(p, t, p.m * h)
                for p in due:
                    self._step(p, t, p.m * h)
                for p in due:
                    self._read(p, t + p.m * h)
            else:
                for p in due:
                    hp = p.m * h
                    if p.in_port is not None:
                        self._write_inputs(p, t, hp)
                    self._step(p, t, hp)
                    self._read(p, t + hp)
        except StepFailed as exc:   # a NaN that reached a consumer is its producer's failure
            self._nonfinite(t, h, exc)
            raise
        s = sum(self.y)
        if s - s != 0.0:            # NaN or inf among the outputs just read
            self._nonfinite(t, h)
        if self._limits:
            self._check_limits(t + h)
        if bonds:
            y = self.y
            for (name, sf, sv, pf, jf, pv, jv), (f0, v0) in zip(bonds, before):
                uF = pf.held[jf]
                uV = pv.held[jv]
                r = 0.5 * h * (uF * (v0 + y[sv]) - uV * (f0 + y[sf]))
                self.residual[name] += abs(r)
                self.residual_signed[name] += r
                self._last_residual += abs(r)

    def _record(self, t: float) -> None:
        y = self.y
        if self._all_real_in_order:
            self.recorder.append(t, y)
            return
        if self._rec_get is not None:
            self.recorder.append(t, self._rec_get(y))
            return
        row = self._row
        for j, s in zip(self._real_pos, self._rec_slots):
            row[j] = y[s]
        for j, p, vi in self._int_cols:
            row[j] = float(getattr(p.comp, f"get_{vi.type.lower()}")([vi.vr])[0])
        self.recorder.append(t, row)

    # -- state for rollback ---------------------------------------------------------------------
    def save_state(self):
        """Snapshot of every component (get_state / getFMUstate) and of the master's signals and
        counters, for :meth:`restore_state`; release FMU states with :meth:`free_state`. Rows
        already recorded are not rolled back (the adaptive loop records only accepted steps)."""
        return ([p.comp.get_state() for p in self.plans], list(self.y), list(self.y_prev),
                list(self.t_last), list(self.t_prev), [list(p.held) for p in self.plans],
                dict(self.residual), dict(self.residual_signed), self.steps, self.t)

    def restore_state(self, s) -> None:
        states, y, yp, tl, tp, held, res, ress, self.steps, self.t = s
        for p, st in zip(self.plans, states):
            p.comp.set_state(st)
        self.y[:] = y
        self.y_prev[:] = yp
        self.t_last[:] = tl
        self.t_prev[:] = tp
        for p, hd in zip(self.plans, held):
            p.held = list(hd)
        self.residual.update(res)
        self.residual_signed.update(ress)

    def free_state(self, s) -> None:
        for p, st in zip(self.plans, s[0]):
            p.comp.free_state(st)

    # -- runs -----------------------------------------------------------------------------------
    def run(self) -> RunResult:
        """Initialise (if needed), step to the stop time, terminate. Never raises on a failed step
        or Ctrl-C: the result says ``status='failed'`` with time, component and reason."""
        wall0 = _time.perf_counter()
        status, reason, comp_failed, t_failed = "ok", None, None, None
        hmin = hmax = None
        wd = None
        _INTERRUPTS.clear()
        if self.step_timeout is not None:
            from cosim.watchdog import Watchdog
            wd = self._watchdog = Watchdog(self, self.step_timeout)
            self._step = self._step_watched
        try:
            if wd is not None:
                wd.__enter__()
            try:
                if not self._initialized:
                    self.initialize()
                    s = sum(self.y)
                    if s - s != 0.0:
                        self._nonfinite(self.t0, 0.0)
                if self.adaptive is None:
                    self._run_fixed()
                    hmin = hmax = self.h
                else:
                    hmin, hmax = self._run_adaptive()
            finally:
                if wd is not None:
                    wd.__exit__(None, None, None)
        except StepFailed as exc:
            status, reason, comp_failed, t_failed = "failed", f"{exc.call}: {exc.reason}", exc.component, self.t
            if _INTERRUPTS:
                reason, comp_failed = _INTERRUPTS[-1], None
            elif wd is not None and wd.fired is not None:
                reason, comp_failed = self._timeout_reason(), wd.fired[0]
        except SafetyStop as exc:
            status, reason, comp_failed = "failed", exc.reason, exc.component
            if self.adaptive is None and self._breach_t is not None:   # keep the breaching row
                self.steps += 1
                self.t = self._breach_t
                self._record(self.t)
            t_failed = self.t
        except KeyboardInterrupt as exc:
            if self.adaptive is None and self.record_every == 1 and self.recorder.rows == self.steps:
                self.t = self.t0 + self.steps * self.h   # interrupted after the step, before its row
                self._record(self.t)
            status, reason, t_failed = "failed", str(exc) or "interrupted (Ctrl-C)", self.t
        except Exception as exc:  # noqa: BLE001 - StepTimeout delivered in master code, others
            from cosim.watchdog import StepTimeout
            if isinstance(exc, StepTimeout) and wd is not None and wd.fired is not None:
                status, reason, comp_failed, t_failed = "failed", self._timeout_reason(), wd.fired[0], self.t
            else:
                raise
        finally:
            self.system.terminate()
        wall = _time.perf_counter() - wall0
        sim = self.t - self.t0
        return RunResult(
            status=status, master=self.scheme, step_size_s=self.h, sim_time_s=sim, wall_time_s=wall,
            realtime_factor=(sim / wall if wall > 0 else None), steps=self.steps,
            rejected_steps=self.rejected, component_steps={p.name: p.steps for p in self.plans},
            energy_residual_J=dict(self.residual), energy_residual_signed_J=dict(self.residual_signed),
            adaptive=self.adaptive is not None, h_used_min_s=hmin, h_used_max_s=hmax,
            failed_time_s=t_failed, failed_component=comp_failed, reason=reason,
            safety_events=list(self.safety_events), recorder=self.recorder)

    def n_steps(self) -> int:
        """Number of base steps of the fixed-step run (the last one covers the stop time)."""
        n = round((self.t_end - self.t0) / self.h)
        if n * self.h + self.t0 < self.t_end - 1e-9 * self.h:
            n += 1
        return n

    def advance(self, count: int) -> None:
        """Do ``count`` base communication steps of the fixed-step schedule from the current one."""
        t0, h = self.t0, self.h
        n = self.n_steps()
        due, L = self.due, self.period
        every = self.record_every
        prog, pstep = self.progress, max(1, n // 100)
        record = self._record
        comm = self._comm_step
        k = self.steps
        for k in range(k, min(n, k + count)):
            comm(t0 + k * h, due[k % L], h)
            k1 = k + 1
            self.steps = k1
            self.t = t0 + k1 * h
            if k1 % every == 0 or k1 == n:
                record(self.t)
            if prog is not None and k1 % pstep == 0:
                prog(self.t)

    def _run_fixed(self) -> None:
        self.advance(self.n_steps() - self.steps)

    def _run_adaptive(self) -> tuple[float, float]:
        a = self.adaptive
        unit = a.h_min if a.h_min is not None else self.h
        n_end = round((self.t_end - self.t0) / unit)
        if abs(n_end * unit - (self.t_end - self.t0)) > 1e-9 * unit * max(1, n_end):
            raise InputError(f"experiment.adaptive.h_min: the run length {self.t_end - self.t0!r} s "
                             f"is no integer multiple of h_min {unit!r} s")
        m_max = max(2, int((a.h_max if a.h_max is not None else 1000 * unit) / unit + 1e-9))
        m = round((a.h_initial if a.h_initial is not None else 2 * unit) / unit)
        m = max(2, min(m_max, m - (m % 2)))
        p = 2 if self.extrapolation == "linear" else 1
        expo = 1.0 / (p + 1)
        err_slots = list(range(self.nslots))
        if a.variables:
            err_slots = []
            for v in a.variables:
                c, _, var = v.partition(".")
                if (c, var) not in self.slot:
                    raise InputError(f"experiment.adaptive.variables: {v!r} is not a connected or recorded output")
                err_slots.append(self.slot[(c, var)])
        tol, etol = a.tolerance, a.energy_tolerance
        plans = self.order_plans
        used_min, used_max = math.inf, 0.0
        n = 0
        prog, last_p = self.progress, 0
        while n < n_end:
            t = self.t0 + n * unit
            self.t = t
            if n_end - n < 2:   # one unit left: a plain step of h_min
                self._comm_step(t, plans, unit)
                n += 1
                self.steps += 1
                self.t = self.t0 + n * unit
                self._record(self.t)
                used_min = min(used_min, unit)
                continue
            m = min(m, (n_end - n) - ((n_end - n) % 2))
            H = m * unit
            s0 = self.save_state()
            self._comm_step(t, plans, H)
            big = [self.y[s] for s in err_slots]
            self.restore_state(s0)
            self._last_residual = 0.0
            half = (m // 2) * unit
            self._comm_step(t, plans, half)
            y_mid, t_mid = list(self.y), self.t0 + (n + m // 2) * unit
            self._comm_step(t_mid, plans, half)
            y = self.y
            err = 0.0
            for s, yb in zip(err_slots, big):
                e = abs(y[s] - yb) / (tol * (1.0 + abs(y[s])))
                if e > err:
                    err = e
            if etol is not None:
                err = max(err, self._last_residual / etol)
            if err <= 1.0 or m <= 2:
                self.free_state(s0)
                y_end = list(y)
                self.y[:] = y_mid
                self._record(t_mid)
                self.y[:] = y_end
                n += m
                self.steps += 2
                self.t = self.t0 + n * unit
                self._record(self.t)
                used_min, used_max = min(used_min, half), max(used_max, half)
                fac = a.max_growth if err == 0 else min(a.max_growth, a.safety * err ** -expo)
            else:
                self.restore_state(s0)
                self.free_state(s0)
                self.rejected += 1
                fac = max(0.2, a.safety * err ** -expo)
            m = int(m * fac)
            m = max(2, min(m_max, m - (m % 2)))
            if prog is not None and n - last_p >= n_end // 100:
                last_p = n
                prog(self.t)
        return used_min, used_max


# ==============================================================================================
def _allow_local_plugins(scenario) -> None:
    """Put the scenario's folder on ``sys.path`` so ``module:function`` plug-ins (own DS f(xi),
    own tissue geometry) can live next to the scenario file."""
    import sys

    if scenario.path is not None:
        folder = str(Path(scenario.path).parent)
        if folder not in sys.path:
            sys.path.append(folder)


def run_scenario(path_or_name, overrides: dict | list | None = None, out_dir: Path | str | None = None,
                 *, step_size: float | None = None, stop_time: float | None = None,
                 master: str | None = None, adaptive: bool | None = None,
                 controller: str | None = None, progress: Callable[[float], None] | None = None,
                 trace: list | None = None, write_report: bool = True,
                 on_start: Callable[["Master"], None] | None = None) -> RunResult:
    """Load a scenario (path or name), apply overrides, run it, write the run folder.

    ``overrides`` are dotted keys (``{"components.plant.parameters.tissue.stiffness": 900}``) or
    ``key=value`` strings; ``step_size``/``stop_time``/``master``/``adaptive`` override the
    experiment; ``controller`` (``fmu`` | ``python``) picks the source of dual-source components.
    With ``out_dir`` the folder gets ``results.parquet``, ``resolved.yaml``, ``stats.json``,
    ``metrics.json`` and (if :mod:`cosim.report` exists) ``report.html``.
    Raises :class:`InputError` on bad input; a failed run returns ``status == 'failed'``.
    """
    from cosim.scenario.schema import load_scenario
    from cosim.system import build_system

    from cosim.scenario.typed import parse_scalar

    ov: dict[str, Any] = {}
    if isinstance(overrides, (list, tuple)):   # CLI form: "dotted.key=value" strings
        for item in overrides:
            if "=" not in item:
                raise InputError(f"--set {item!r}: expected key=value")
            k, v = item.split("=", 1)
            ov[k.strip()] = parse_scalar(v)
    else:
        ov.update(overrides or {})
    extra: dict[str, Any] = {}
    if step_size is not None:
        extra["experiment.step_size"] = step_size
    if stop_time is not None:
        extra["experiment.stop_time"] = stop_time
    if master is not None:
        extra["experiment.master"] = master
    if adaptive is not None:
        extra["experiment.adaptive.enabled"] = adaptive
    ov.update(extra)
    scenario = load_scenario(path_or_name, ov)
    _allow_local_plugins(scenario)
    prefer = None if controller is None else {"fmu": "fmu", "python": "block", "block": "block"}.get(controller)
    if controller is not None and prefer is None:
        raise InputError(f"--controller: expected fmu or python, got {controller!r}")
    system = build_system(scenario, prefer=prefer)
    if out_dir is not None:
        _clear_run_files(Path(out_dir))
        progress = _checkpointing(progress, Path(out_dir), scenario)
    try:
        m = Master.from_scenario(scenario, system, progress=progress, trace=trace)
        progress_owner = getattr(progress, "bind", None)
        if progress_owner is not None:
            progress_owner(m)
    except BaseException:
        system.terminate()
        raise
    if on_start is not None:
        on_start(m)
    result = m.run()
    bad = _bad_parameter(result)
    if bad is not None:   # a block rejected its parameters while initialising: bad input, exit 2
        raise InputError(f"{scenario.path or scenario.name}: system.components.{result.failed_component}"
                         f".parameters: {bad}")
    if out_dir is not None:
        fmus = {n: c.source for n, c in system.components.items() if c.kind == "fmu"}
        write_run(result, scenario, Path(out_dir), write_report=write_report, fmus=fmus)
    return result


def _bad_parameter(result: RunResult) -> str | None:
    """The block's message if the run failed in initialisation with a BlockError (a bad parameter;
    the FMU shell reports it as ``BlockError: ...`` too), else None."""
    if result.status == "ok" or result.steps or not result.reason:
        return None
    call, _, msg = result.reason.partition(": ")
    msg = msg.removeprefix("RuntimeError: ")     # FMU shell: a set_* error fails the next call
    if (call in ("exit_initialization_mode", "exitInitializationMode")
            or call.startswith(("doStep(t=", "setReal(t="))) and msg.startswith("BlockError: ") \
            and (result.failed_time_s or 0.0) == 0.0:
        return msg.removeprefix("BlockError: ").splitlines()[0]
    return None


RUN_FILES = ("results.parquet", "results.partial.parquet", "metrics.json", "stats.json",
             "resolved.yaml", "report.html")


def _clear_run_files(out: Path) -> None:
    """Remove a previous run's files so a crash cannot leave an old, complete-looking table."""
    for n in RUN_FILES:
        try:
            (out / n).unlink()
        except FileNotFoundError:
            pass
        except IsADirectoryError:
            raise InputError(f"--out {str(out)!r}: {n} is a directory") from None


def _checkpointing(progress, out: Path, scenario):
    """Wrap ``progress``: every ``experiment.checkpoint_s`` wall seconds write the rows so far to
    ``results.partial.parquet`` (atomic; metadata ``cosim.incomplete = true``), so a run killed
    hard (SIGKILL, power loss) still leaves a readable partial table. Removed by :func:`write_run`.
    """
    every = scenario.experiment.checkpoint_s
    if not every:
        return progress
    state = {"m": None, "next": _time.perf_counter() + every}

    def tick(t):
        if progress is not None:
            progress(t)
        now = _time.perf_counter()
        m = state["m"]
        if now >= state["next"] and m is not None:
            out.mkdir(parents=True, exist_ok=True)
            m.recorder.write_parquet(out / "results.partial.parquet",
                                     {"cosim.incomplete": True, "cosim.scenario.schema": scenario.name,
                                      "cosim.sim_time_s": m.t - m.t0})
            state["next"] = _time.perf_counter() + every

    tick.bind = lambda m: state.__setitem__("m", m)
    return tick


def write_run(result: RunResult, scenario, out: Path, write_report: bool = True,
              fmus: dict[str, str] | None = None) -> None:
    """results.parquet, resolved.yaml, stats.json, metrics.json (cosim.results.metrics), provenance.json
    (package versions, commit, the GUIDs of the FMUs ``fmus``: component -> path) and report.html."""
    import yaml

    from cosim.results.provenance import write_provenance

    from cosim.results.recorder import write_json_atomic

    out.mkdir(parents=True, exist_ok=True)
    result.out_dir = out
    stats = result.stats()
    if result.recorder is not None:
        result.recorder.write_parquet(out / "results.parquet", {"cosim.stats": stats,
                                                                "cosim.scenario.schema": scenario.name})
    part = out / "resolved.yaml.part"
    part.write_text(yaml.safe_dump(scenario.to_dict(), sort_keys=False))
    part.replace(out / "resolved.yaml")
    write_json_atomic(out / "stats.json", stats)
    metrics: dict[str, Any] = {k: stats[k] for k in ("status", "master", "step_size_s", "sim_time_s",
                                                     "wall_time_s", "realtime_factor", "steps")}
    from cosim.results.metrics import METRIC_KEYS

    metrics.update({k: None for k in METRIC_KEYS if k not in metrics})
    if result.status != "ok":
        metrics.update(failed_time_s=result.failed_time_s, failed_component=result.failed_component,
                       reason=result.reason)
    metrics["safety_events"] = list(result.safety_events)
    from cosim.results import metrics as metrics_mod

    extra: dict[str, Any] = {}
    try:
        extra = metrics_mod.to_json_safe(metrics_mod.compute(result.data(), scenario.to_dict(), stats))
    except InputError:
        raise
    except Exception as exc:  # noqa: BLE001 - derived output must not lose the run's results
        print(f"warning: cosim.results.metrics.compute failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        metrics["metrics_error"] = f"{type(exc).__name__}: {exc}"
    for k, v in extra.items():   # the master's own keys stay as measured
        if k not in ("status", "master", "step_size_s", "sim_time_s", "wall_time_s",
                     "realtime_factor", "steps"):
            metrics[k] = v
    write_json_atomic(out / "metrics.json", metrics)
    write_provenance(out, fmus=fmus or {}, command=sys.argv)
    try:
        (out / "results.partial.parquet").unlink()
    except FileNotFoundError:
        pass
    if write_report:
        from cosim.report import write_report as _write_report

        try:
            _write_report(out)
        except Exception as exc:  # noqa: BLE001 - the report is derived from the files above
            print(f"warning: cosim.report.write_report failed: {type(exc).__name__}: {exc}",
                  file=sys.stderr)
