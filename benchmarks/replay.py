"""Each component stepped alone on the inputs the co-simulation fed it, and the plant's bare Exudyn
step: the physics floor.

:func:`capture_inputs` records, in an untimed run, the inputs written before each of a component's
steps; :func:`time_alone` replays them on a fresh system without the master; :func:`time_exudyn_steps`
times only the plant's Exudyn step (the solver's ``advance``: ``SolveSteps``, and the implicit
solver's per-step restart) in such a replay, and :func:`time_in_run_floor` the same steps inside
a co-simulation run.
"""
from __future__ import annotations

import gc
import time
from contextlib import contextmanager

from benchmarks.variants import build_master, time_cosim

__all__ = ["capture_inputs", "start_alone", "time_alone", "time_exudyn_steps", "time_in_run_floor"]

_now = time.perf_counter


def capture_inputs(sc) -> dict:
    """Untimed run recording, per component, the inputs written before each of its steps."""
    system, m = build_master(sc)
    log: dict[str, list] = {}
    init: dict[str, list | None] = {}
    try:
        for p in m.plans:
            c = p.comp
            entries: list = []
            log[p.name] = entries
            last = {"vals": None}
            w0, s0 = c.write, c.do_step

            def write(port, vals, w0=w0, last=last):
                last["vals"] = list(vals)
                w0(port, vals)

            def do_step(t, h, s0=s0, last=last, entries=entries):
                entries.append((t, h, last["vals"]))
                s0(t, h)

            c.write, c.do_step = write, do_step
        m.initialize()
        for p in m.plans:
            init[p.name] = list(p.held) if p.in_port is not None else None
        m.advance(m.n_steps() - m.steps)
        ok = True
    except Exception as exc:  # noqa: BLE001 - a failing scenario is reported by the timed run
        ok, init["_error"] = False, f"{type(exc).__name__}: {exc}"
    finally:
        system.terminate()
    return {"ok": ok, "log": log, "init": init, "in_vars": {p.name: list(p.in_vars) for p in m.plans},
            "steps": m.steps, "period": m.period, "t": m.t}


def start_alone(sc, name: str, cap: dict):
    """A fresh system with component ``name`` initialised from the captured start inputs; returns
    (system, component, input port or None)."""
    from cosim.system import build_system

    system = build_system(sc)
    try:
        c = system.components[name]
        ins = cap["in_vars"][name]
        in_port = c.real_port([c.var(v).vr for v in ins]) if ins else None
        c.setup(sc.experiment.start_time, sc.experiment.stop_time)
        c.enter_initialization()
        if in_port is not None and cap["init"].get(name) is not None:
            c.write(in_port, cap["init"][name])
        c.exit_initialization()
    except BaseException:
        system.terminate()
        raise
    return system, c, in_port


def time_alone(sc, name: str, cap: dict) -> dict:
    """Step component ``name`` alone (its own Component, no master) with the captured inputs."""
    system, c, in_port = start_alone(sc, name, cap)
    try:
        out_port = c.real_port([v.vr for v in c.outputs() if v.type == "Real"])
        c.read(out_port)
        entries = cap["log"][name]
        write, step, read = c.write, c.do_step, c.read
        gc.collect()
        t0 = _now()
        if in_port is not None:
            for t, h, vals in entries:
                if vals is not None:
                    write(in_port, vals)
                step(t, h)
                read(out_port)
        else:
            for t, h, _ in entries:
                step(t, h)
                read(out_port)
        wall = _now() - t0
        out = {"wall_s": wall, "steps": len(entries)}
        blk = getattr(c, "block", None)
        if hasattr(getattr(blk, "solver", None), "advance") and entries:
            out["solvesteps_wall_s"] = time_exudyn_steps(sc, name, cap)
    finally:
        system.terminate()
    return out


@contextmanager
def _exudyn_steps_timed(acc: list):
    """Every plant solver's Exudyn step timed into ``acc`` (seconds, steps): its ``advance``
    (``SolveSteps``, the state read and, implicit, the restart), and where the plant's C step
    (:mod:`plant.native_step`) calls the explicit solver's ``SolveSteps`` and state read itself,
    those two calls. Patched at class level, so FMU shells in this process are timed too."""
    from plant import solver as plant_solver

    inside = [False]
    patched = []

    def timed_advance(advance):
        def timed(self, t, h, before=None, **kw):
            inside[0] = True
            t0 = _now()
            try:
                return advance(self, t, h, before, **kw)
            finally:
                acc[0] += _now() - t0
                acc[1] += 1
                inside[0] = False
        return timed

    def timed_call(fn, counts):
        def timed(*a):
            if inside[0]:
                return fn(*a)
            t0 = _now()
            try:
                return fn(*a)
            finally:
                acc[0] += _now() - t0
                acc[1] += counts
        return timed

    for cls in set(plant_solver.INTEGRATORS.values()):
        patched.append((cls, "advance", cls.advance))
        cls.advance = timed_advance(cls.advance)
    Explicit = plant_solver.ExplicitSolver
    start0, init0 = Explicit._start, Explicit.__init__

    def start(self, h):
        start0(self, h)
        self._solve = timed_call(self._solve, 1)

    def init(self, *a, **k):
        init0(self, *a, **k)
        self._get_sys = timed_call(self._get_sys, 0)

    patched += [(Explicit, "_start", start0), (Explicit, "__init__", init0)]
    Explicit._start, Explicit.__init__ = start, init
    try:
        yield
    finally:
        for cls, name, old in reversed(patched):
            setattr(cls, name, old)


def time_exudyn_steps(sc, name: str, cap: dict) -> float:
    """Wall time (s) spent in the plant's Exudyn step (:func:`_exudyn_steps_timed`) during a
    replay of the captured inputs on a fresh system: the physics floor of the same trajectory,
    without the plant's Python around it."""
    acc = [0.0, 0]
    with _exudyn_steps_timed(acc):
        system, c, in_port = start_alone(sc, name, cap)
        try:
            acc[:] = [0.0, 0]
            for t, h, vals in cap["log"][name]:
                if in_port is not None and vals is not None:
                    c.write(in_port, vals)
                c.do_step(t, h)
        finally:
            system.terminate()
    return acc[0]


def time_in_run_floor(sc) -> dict:
    """An instrumented co-sim run: wall time inside the plant's Exudyn step
    (:func:`_exudyn_steps_timed`, FMUs included: their shells run the same module in this
    process). The same physics as the isolated floor, paid in the main job's own run: it differs
    from the floor by what the rest of the step does to the caches."""
    acc = [0.0, 0]
    with _exudyn_steps_timed(acc):
        r = time_cosim(sc)
    return {"wall_s": acc[0], "steps": acc[1], "cosim_wall_s": r["wall_s"]}
