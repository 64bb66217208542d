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


def time_exudyn_steps(sc, name: str, cap: dict) -> float:
    """Wall time (s) spent in the plant's Exudyn step (the solver's ``advance``: ``SolveSteps``
    and, implicit, the restart) during a replay of the captured inputs on a fresh system: the physics floor of
    the same trajectory, without the plant's Python around it."""
    system, c, in_port = start_alone(sc, name, cap)
    try:
        solver = c.block.solver
        advance = solver.advance
        acc = [0.0]

        def timed(t, h, before=None, advance=advance, acc=acc, **kw):
            t0 = _now()
            try:
                return advance(t, h, before, **kw)
            finally:
                acc[0] += _now() - t0

        solver.advance = timed
        for t, h, vals in cap["log"][name]:
            if in_port is not None and vals is not None:
                c.write(in_port, vals)
            c.do_step(t, h)
    finally:
        system.terminate()
    return acc[0]


def time_in_run_floor(sc) -> dict:
    """An instrumented co-sim run: wall time inside the plant's Exudyn step (every solver's
    ``advance``, FMUs included: their shells run the same module in this
    process). The same physics as the isolated floor, paid in the main job's own run: it differs
    from the floor by what the rest of the step does to the caches."""
    from plant import solver as plant_solver

    acc = [0.0, 0]
    originals = [(cls, cls.advance) for cls in set(plant_solver.INTEGRATORS.values())]

    def timer(advance):
        def timed(self, t, h, before=None, **kw):
            t0 = _now()
            try:
                return advance(self, t, h, before, **kw)
            finally:
                acc[0] += _now() - t0
                acc[1] += 1
        return timed

    for cls, advance in originals:
        cls.advance = timer(advance)
    try:
        r = time_cosim(sc)
    finally:
        for cls, advance in originals:
            cls.advance = advance
    return {"wall_s": acc[0], "steps": acc[1], "cosim_wall_s": r["wall_s"]}
