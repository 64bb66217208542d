"""The co-simulation master: owns time and component state, exchanges signals, knows no physics.

:class:`Master` holds the signal vector ``y`` (every exchanged Real, by :class:`~.plan.Plan`) and
offers its algorithm the primitives of :class:`~.algorithm.MasterView`: the exchanges of one
component, one communication step (the algorithm's exchange, then the master's checks and its
step observers), the output points, state save and restore. The algorithm
(:mod:`.algorithm`: Jacobi, Gauss-Seidel or the adaptive step, :mod:`.registry`) decides the
steps. What watches the run is an observer (:mod:`.observers`): the recorder and the safety
limits (:mod:`.safety`); the per-call timeout is :mod:`.watchdog`. Times are in s.
"""
from __future__ import annotations

import math
import time as _time
from typing import Callable, Sequence

from cosim.components import StepFailed
from cosim.errors import InputError
from cosim.master.fixed_step import extrapolated, n_steps
from cosim.master.interrupts import _INTERRUPTS, note_interrupt
from cosim.master.observers import Observer, RecordingObserver
from cosim.master.plan import Plan, Slot, select_columns
from cosim.master.registry import algorithm_for
from cosim.master.result import RunResult
from cosim.master.safety import SafetyMonitor, SafetyStop, component_safety_event
from cosim.master.schemes import DEFAULT_SCHEME, check_scheme
from cosim.results.recorder import Recorder
from cosim.system import System

__all__ = ["Master", "note_interrupt"]


def _check_experiment(start_time, stop_time, step_size, scheme, extrapolation) -> None:
    check_scheme(scheme, "master")
    if extrapolation not in ("constant", "linear"):
        raise InputError(f"extrapolation: unknown {extrapolation!r} (constant | linear)")
    if not (step_size > 0 and math.isfinite(step_size)):
        raise InputError(f"step_size: must be positive, got {step_size!r}")
    if not stop_time > start_time:
        raise InputError(f"stop_time: must exceed start_time, got {stop_time!r}")


def _check_step_timeout(step_timeout) -> None:
    if step_timeout is not None and not (step_timeout > 0 and math.isfinite(step_timeout)):
        raise InputError(f"experiment.step_timeout_s: must be positive, got {step_timeout!r}")


class Master:
    """Fixed-step / multi-rate / adaptive master over a built :class:`System`.

    Parameters
    ----------
    system : the components and connections.
    start_time, stop_time, step_size : s; ``step_size`` is the base communication step (and
        ``h_min``'s default in adaptive mode).
    scheme : a coupling scheme of :mod:`cosim.master.schemes` (``jacobi`` | ``gauss-seidel``).
    extrapolation : ``constant`` | ``linear``.
    record : list of (component, variable) to record (default: all outputs).
    adaptive : a :class:`cosim.scenario.schema.AdaptiveSpec` with ``enabled`` True, or None
        (:mod:`cosim.master.adaptive`).
    trace : a list to append ``(event, component, t, h)`` events to (step-order tests).
    progress : called as ``progress(t)`` about every 1 % of the run.
    record_every : record every n-th base step (fixed-step runs).
    step_timeout : s one component call (doStep) may take; see :mod:`cosim.master.watchdog`.
    safety : a :class:`cosim.master.safety.SafetySpec` (limits watched after every communication
        step).
    observers : further :class:`~cosim.master.observers.Observer` s, told after the recorder and
        the safety monitor.

    Faults (any of them ends the run as ``failed`` naming component, time and reason): a failed
    or raising doStep/setReal/getReal, a non-finite (NaN/inf) output read by the master (a failure
    of the component that produced it), a step timeout, Ctrl-C/SIGTERM, a safety stop.
    """

    def __init__(self, system: System, *, start_time: float = 0.0, stop_time: float,
                 step_size: float, scheme: str = DEFAULT_SCHEME, extrapolation: str = "constant",
                 record: Sequence[tuple[str, str]] | None = None, adaptive=None,
                 trace: list | None = None, progress: Callable[[float], None] | None = None,
                 record_every: int = 1, step_timeout: float | None = None, safety=None,
                 observers: Sequence[Observer] = ()):
        _check_experiment(start_time, stop_time, step_size, scheme, extrapolation)
        self.system = system
        self.t0, self.t_end, self.h = float(start_time), float(stop_time), float(step_size)
        self.extrapolation = extrapolation
        self.trace, self.progress, self.record_every = trace, progress, int(record_every)
        self.adaptive = adaptive if adaptive is not None and adaptive.enabled else None
        self.algorithm = algorithm_for(scheme, self.adaptive)
        self.algorithm.setup(self)
        for c in system.components.values():   # adaptive: rejected steps are rolled back with setFMUstate
            c.no_set_prior = self.adaptive is None
        self.record_pairs = list(record) if record is not None else select_columns(system, [])
        _check_step_timeout(step_timeout)
        self.step_timeout = step_timeout
        self._cur = None          # (slot, t, wall start) of the call in progress, for the watchdog
        self._watchdog = None
        self._monitor = SafetyMonitor(safety, system.components, self.h)
        self.safety, self.safety_events = self._monitor.spec, self._monitor.events
        self._use_plan(Plan(system, self.record_pairs, self._monitor.signals))
        #: the exchange of the current communication step: the algorithm's, or the form its loop
        #: binds for the run (:meth:`cosim.master.fixed_step.FixedStep.bound_exchange`)
        self.exchange = self.algorithm.exchange
        self.extra_observers = list(observers)
        self._observe([self._monitor] if self._limits else [], self.extra_observers)
        self.steps = 0
        self.rejected = 0
        self.t = self.t0
        #: J, the bonds' energy residual of the last communication step (adaptive criterion)
        self.step_residual = 0.0
        self._initialized = False

    def _observe(self, before: list[Observer], after: list[Observer]) -> None:
        """The observers in the order they are told: ``before`` the recorder, then ``after``; only
        the hooks an observer overrides are called."""
        self.observers = [*before, self._recording, *after]
        self._initialized_hooks = [o.initialized for o in self.observers
                                   if type(o).initialized is not Observer.initialized]
        self._step_hooks = [o.step_done for o in self.observers
                            if type(o).step_done is not Observer.step_done]
        self._point_hooks = [o.point_reached for o in self.observers
                             if type(o).point_reached is not Observer.point_reached]

    def _use_plan(self, plan: Plan) -> None:
        """Take the plan's slots, schedule and record layout; allocate the signal vectors."""
        self.plan = plan
        self.plans: list[Slot] = plan.slots
        self.slot = plan.index
        self.nslots = plan.size
        self._slot_owner = plan.owner
        self._limits = self._monitor.bind(plan.index)
        n = len(plan.slots)
        self.y = [0.0] * plan.size
        self.y_prev = [0.0] * plan.size
        self.t_last = [self.t0] * n
        self.t_prev: list[float | None] = [None] * n
        self.src_index = plan.by_name
        self.order_plans, self.init_plans = plan.order, plan.init_order
        self.period, self.due = plan.period, plan.due
        self.recorder = Recorder(plan.columns)
        self._recording = RecordingObserver(self.recorder, plan)
        self.bonds = plan.bonds
        self.residual = {b.name: 0.0 for b in self.bonds}
        self.residual_signed = {b.name: 0.0 for b in self.bonds}

    # ------------------------------------------------------------------------------------------
    @property
    def scheme(self) -> str:
        """The coupling scheme of the run (its algorithm's name)."""
        return self.algorithm.name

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
        ``system.init_order`` (default ``system.order``); then read every output at t0 and tell the
        observers (the recorder's first row)."""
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
            self.read(p, self.t0)
            done.add(p.index)
        for p in self.plans:
            self.read(p, self.t0)
            self.t_prev[p.index] = None
        self._initialized = True
        for hook in self._initialized_hooks:
            hook(self)

    # -- the exchange primitives of one component (the algorithm's, :mod:`.algorithm`) ----------
    def read(self, p: Slot, t: float) -> None:
        """Read slot ``p``'s outputs into ``y`` (their sample time ``t``, s)."""
        if p.read_port is not None:
            a, b = p.a, p.b
            if self.extrapolation == "linear":
                self.y_prev[a:b] = self.y[a:b]
            self.y[a:b] = p.comp.read(p.read_port)
        i = p.index
        self.t_prev[i] = self.t_last[i]
        self.t_last[i] = t

    def write_inputs(self, p: Slot, t: float, h: float) -> None:
        """Write slot ``p``'s inputs for its step ``[t, t + h]`` (held over it)."""
        if self.extrapolation == "constant":
            vals = p.in_get(self.y)
        else:
            vals = extrapolated(p, t, h, self.y, self.y_prev, self.t_last, self.t_prev)
        p.held = vals
        try:
            p.comp.write(p.in_port, vals)
        except StepFailed:
            raise
        except Exception as exc:  # noqa: BLE001 - e.g. a block's BlockError on a NaN input
            raise StepFailed(p.name, f"setReal(t={t:.9g})", f"{type(exc).__name__}: {exc}") from exc
        if self.trace is not None:
            self.trace.append(("set", p.name, t, h))

    def _write(self, p: Slot, vals, t: float) -> None:
        try:
            p.comp.write(p.in_port, vals)
        except StepFailed:
            raise
        except Exception as exc:  # noqa: BLE001
            raise StepFailed(p.name, f"setReal(t={t:.9g})", f"{type(exc).__name__}: {exc}") from exc

    def step(self, p: Slot, t: float, h: float) -> None:
        """Step slot ``p``'s component over ``[t, t + h]``."""
        p.comp.do_step(t, h)
        p.steps += 1
        if self.trace is not None:
            self.trace.append(("step", p.name, t, h))

    def _step_watched(self, p: Slot, t: float, h: float) -> None:
        """:meth:`step` under the watchdog (``step_timeout``): marks the call in progress."""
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

    def communication_step(self, t: float, due: Sequence[Slot], h: float) -> None:
        """One communication step from ``t``: the exchange of the due components (a due component
        steps ``p.m * h``), then the checks: non-finite outputs (a failure of their component), the
        step observers (the safety limits), the energy residual of the bonds."""
        bonds = self.bonds
        if bonds:
            y = self.y
            before = [(y[sf], y[sv]) for _, sf, sv, *_ in bonds]
        try:
            self.exchange(self, due, t, h)
        except StepFailed as exc:   # a NaN that reached a consumer is its producer's failure
            self._nonfinite(t, h, exc)
            raise
        self._check_outputs(t, h)
        if bonds:
            y = self.y
            for (name, sf, sv, pf, jf, pv, jv), (f0, v0) in zip(bonds, before):
                uF = pf.held[jf]
                uV = pv.held[jv]
                r = 0.5 * h * (uF * (v0 + y[sv]) - uV * (f0 + y[sf]))
                self.residual[name] += abs(r)
                self.residual_signed[name] += r
                self.step_residual += abs(r)

    def _check_outputs(self, t: float, h: float) -> None:
        """The checks on the outputs an exchange over ``[t, t + h]`` read: non-finite values (a
        failure of their component), then the step observers (the safety limits)."""
        s = sum(self.y)
        if s - s != 0.0:            # NaN or inf among the outputs just read
            self._nonfinite(t, h)
        for hook in self._step_hooks:
            hook(self, t, h)

    def point_reached(self, t: float) -> None:
        """``t`` (s) is a point of the run's output grid: tell the output observers."""
        for hook in self._point_hooks:
            hook(self, t)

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
    def n_steps(self) -> int:
        """Number of base steps of the fixed-step run (the last one covers the stop time)."""
        return n_steps(self)

    def advance(self, count: int) -> None:
        """Do ``count`` base communication steps of the fixed-step schedule from the current one."""
        self.algorithm.advance(self, count)

    def run(self) -> RunResult:
        """Initialise (if needed), step to the stop time, terminate. Never raises on a failed step
        or Ctrl-C: the result says ``status='failed'`` with time, component and reason."""
        wall0 = _time.perf_counter()
        status, reason, comp_failed, t_failed = "ok", None, None, None
        hmin = hmax = None
        wd = None
        _INTERRUPTS.clear()
        if self.step_timeout is not None:
            from cosim.master.watchdog import Watchdog
            wd = self._watchdog = Watchdog(self, self.step_timeout)
            self.step = self._step_watched
        try:
            if wd is not None:
                wd.__enter__()
            try:
                if not self._initialized:
                    self.algorithm.initialize(self)
                    s = sum(self.y)
                    if s - s != 0.0:
                        self._nonfinite(self.t0, 0.0)
                hmin, hmax = self.algorithm.run(self)
            finally:
                if wd is not None:
                    wd.__exit__(None, None, None)
        except StepFailed as exc:
            status, reason, comp_failed, t_failed = "failed", f"{exc.call}: {exc.reason}", exc.component, self.t
            ev = component_safety_event(exc.component, exc.reason)
            if ev is not None:
                self.safety_events.append(ev)
            if _INTERRUPTS:
                reason, comp_failed = _INTERRUPTS[-1], None
            elif wd is not None and wd.fired is not None:
                reason, comp_failed = self._timeout_reason(), wd.fired[0]
        except SafetyStop as exc:
            status, reason, comp_failed = "failed", exc.reason, exc.component
            if self.adaptive is None and self._monitor.breach_t is not None:   # keep the breaching row
                self.steps += 1
                self.t = self._monitor.breach_t
                self.point_reached(self.t)
            t_failed = self.t
        except KeyboardInterrupt as exc:
            if self.adaptive is None and self.record_every == 1 and self.recorder.rows == self.steps:
                self.t = self.t0 + self.steps * self.h   # interrupted after the step, before its row
                self.point_reached(self.t)
            status, reason, t_failed = "failed", str(exc) or "interrupted (Ctrl-C)", self.t
        except Exception as exc:  # noqa: BLE001 - StepTimeout delivered in master code, others
            from cosim.master.watchdog import StepTimeout
            if isinstance(exc, StepTimeout) and wd is not None and wd.fired is not None:
                status, reason, comp_failed, t_failed = "failed", self._timeout_reason(), wd.fired[0], self.t
            else:
                raise
        finally:
            self.system.terminate()
        if status == "ok" and wd is not None and wd.fired is not None:
            # a component caught the StepTimeout (``except Exception``) and went on: the verdict stands
            status, reason, comp_failed, t_failed = "failed", self._timeout_reason(), wd.fired[0], wd.fired[1]
        return self._result(status, reason, comp_failed, t_failed, hmin, hmax,
                            _time.perf_counter() - wall0)

    def _result(self, status, reason, comp_failed, t_failed, hmin, hmax, wall) -> RunResult:
        sim = self.t - self.t0
        return RunResult(
            status=status, master=self.scheme, step_size_s=self.h, sim_time_s=sim, wall_time_s=wall,
            realtime_factor=(sim / wall if wall > 0 else None), steps=self.steps,
            rejected_steps=self.rejected, component_steps={p.name: p.steps for p in self.plans},
            energy_residual_J=dict(self.residual), energy_residual_signed_J=dict(self.residual_signed),
            adaptive=self.adaptive is not None, h_used_min_s=hmin, h_used_max_s=hmax,
            failed_time_s=t_failed, failed_component=comp_failed, reason=reason,
            safety_events=list(self.safety_events), recorder=self.recorder)
