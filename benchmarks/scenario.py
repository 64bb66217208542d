"""Co-simulation benchmark: ratios measured side by side in one process run.

:func:`bench_scenario` times, for one scenario on its communication grid,

* **co-sim**: the master (:class:`cosim.master.Master`) stepping the scenario's components
  (in-process blocks; with the plant FMU, and with every component as its FMU - the main job's
  configuration - as well when the scenario declares them and they are built),
  recorder included, initialisation excluded;
* **monolithic**: the same plant and controller in *one* Exudyn solve, no master, no FMU: the
  plant's own Exudyn system (built by the plant block's model builder), one ``SolveDynamic`` over
  the whole run, and a ``PreStepUserFunction`` that at each communication point evaluates the
  plant's own output code (tissue contact + F/T sensor model), at each controller sample calls the
  controller block's ``do_step`` and applies its torques, and before every internal step the plant's
  contact pre-step. Physics and laws are the project's own code; only the glue differs.
  (Exudyn plants only; for other scenarios a direct loop over the blocks without the master.)
* **plant alone**: the plant component stepped alone on the same grid with the inputs the
  co-simulation fed it (captured in a separate, untimed capture run) - the physics floor; and the
  bare Exudyn step of the same system (``plant.solver.IncrementalSolver.advance``: the per-step
  restart and ``SolveSteps``, the plant's Newton scheme, no plant Python around it).

Repeats (``repeat``) interleave the variants and the minimum of each is kept; ratios therefore come
from one process, one after the other. The master's overhead is (co-sim - sum of components stepped
alone) per communication step and per component step, and on trivial components
(:func:`master_overhead`: ``benchmarks.trivial:Integrator`` blocks, and the built trivial FMU
``fmus/Integrator.fmu`` if present), as ``(master loop - direct loop)`` per step per component.

:func:`memory_check` runs a long co-simulation in chunks and samples the process RSS from
``/proc/self/statm`` (no psutil).

Library code; ``cosim bench`` (``cosim/cli/bench.py``) prints the results.
"""
from __future__ import annotations

import gc
import os
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, Sequence

from cosim.errors import InputError

#: the repository (the profile names the project's files by their path in it)
ROOT = Path(__file__).resolve().parents[1]

__all__ = ["bench_scenario", "master_overhead", "memory_check", "profile_cosim", "rss_bytes",
           "default_scenario", "GOAL_MONOLITHIC_RATIO", "GOAL_REALTIME_FACTOR", "GOAL_MAIN_JOB_RTF",
           "GOAL_FLOOR_RATIO", "GOAL_DIRECT_RATIO"]

#: co-sim / monolithic Exudyn script
GOAL_MONOLITHIC_RATIO = 1.15
#: realtime factor of a variant with in-process blocks
GOAL_REALTIME_FACTOR = 10.0
#: realtime factor of the main job (every component as its FMU)
GOAL_MAIN_JOB_RTF = 20.0
#: the main job's step / the plant's bare Exudyn step (restart + SolveSteps)
GOAL_FLOOR_RATIO = 1.8
#: co-sim / a hand-written loop over the same blocks (the master's own cost)
GOAL_DIRECT_RATIO = 1.25

_now = time.perf_counter


# ---------------------------------------------------------------------------------------------
def default_scenario(name: str = "liver-scan") -> tuple[str, str | None]:
    """``(scenario, note)``: the scenario if it resolves (an InputError names it otherwise)."""
    from cosim.scenario.schema import resolve_scenario_path

    resolve_scenario_path(name)
    return name, None


def rss_bytes() -> int:
    """Resident set size of this process (bytes), from ``/proc/self/statm``."""
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE")


def _load(scenario, overrides, stop_time, step_size, extra: dict | None = None):
    from cosim.scenario.schema import load_scenario

    ov: dict[str, Any] = {}
    if isinstance(overrides, dict):
        ov.update(overrides)
    elif overrides:
        from cosim.scenario.overrides import parse_sets
        ov.update(parse_sets(overrides))
    if stop_time is not None:
        if not stop_time > 0:
            raise InputError(f"--stop-time: must be positive, got {stop_time!r}")
        ov["experiment.stop_time"] = stop_time
    if step_size is not None:
        if not step_size > 0:
            raise InputError(f"--step-size: must be positive, got {step_size!r}")
        ov["experiment.step_size"] = step_size
    ov.update(extra or {})
    return load_scenario(scenario, ov)


def _plant_name(sc) -> str:
    comps = sc.system.components
    if "plant" in comps:
        return "plant"
    return next(iter(comps))


def _fmu_file(sc, name) -> Path | None:
    from cosim.components import resolve_fmu_path

    spec = sc.system.components[name]
    if spec.fmu is None:
        return None
    p = resolve_fmu_path(spec.fmu, Path(sc.path).parent if sc.path else None)
    return p if p.is_file() else None


def _dual(sc) -> list[str]:
    """Components that declare both a block and an FMU (the ones a variant can switch)."""
    return [n for n, spec in sc.system.components.items()
            if spec.fmu is not None and spec.block is not None]


def _use_overrides(sc, plant_use: str, others: str = "block") -> dict:
    """--set overrides: the plant runs as ``plant_use``, every other dual-source component as ``others``."""
    pn = _plant_name(sc)
    return {f"components.{n}.use": plant_use if n == pn else others for n in _dual(sc)}


def _bench_fmus(sc, build: bool, say) -> tuple[dict[str, Path], list[str]]:
    """The built FMU of each dual-source component; with ``build`` the missing ones are built
    into a temporary folder (as ``benchmarks.plant`` does). Returns (paths, names built here)."""
    paths: dict[str, Path] = {}
    built: list[str] = []
    tmp: Path | None = None
    for n in _dual(sc):
        p = _fmu_file(sc, n)
        if p is None and build:
            from cosim.fmi.catalog import fmus
            FMUS = fmus()
            from cosim.fmi.export import build_fmu

            block = sc.system.components[n].block
            model = next((k for k, (b, _) in FMUS.items() if b == block), None)
            if model is None:
                raise InputError(f"--fmu: {block!r} ({n}) is not a declared FMU (entry points cosim.fmus)")
            tmp = tmp or Path(tempfile.mkdtemp(prefix="cosim_bench_fmu_"))
            say(f"building {model}.fmu into {tmp}")
            p = build_fmu(model, block, FMUS[model][1], tmp)
            built.append(n)
        if p is not None:
            paths[n] = p
    return paths, built


def _build(sc):
    from cosim.master import Master
    from cosim.system import build_system

    system = build_system(sc)
    try:
        m = Master.from_scenario(sc, system)
    except BaseException:
        system.terminate()
        raise
    return system, m


# -- the variants --------------------------------------------------------------------------------
def _cosim(sc) -> dict:
    """Time the master's fixed-step loop (initialisation excluded)."""
    system, m = _build(sc)
    try:
        m.initialize()
        n = m.n_steps() - m.steps
        gc.collect()
        t0 = _now()
        m.advance(n)
        wall = _now() - t0
    finally:
        system.terminate()
    return {"wall_s": wall, "steps": n, "sim_s": m.t - m.t0,
            "component_steps": {p.name: p.steps for p in m.plans},
            "sources": {k: c.kind for k, c in system.components.items()}}


def _cosim_split(sc) -> dict:
    """An instrumented co-sim run: wall time inside each component's do_step and port read/write."""
    system, m = _build(sc)
    acc: dict[str, list[float]] = {}
    try:
        for p in m.plans:
            c = p.comp
            a = acc[p.name] = [0.0, 0.0, 0]    # do_step s, read/write s, do_step calls
            s0, r0, w0 = c.do_step, c.read, c.write

            def do_step(t, h, s0=s0, a=a):
                t1 = _now()
                try:
                    s0(t, h)
                finally:
                    a[0] += _now() - t1
                    a[2] += 1

            def read(port, r0=r0, a=a):
                t1 = _now()
                v = r0(port)
                a[1] += _now() - t1
                return v

            def write(port, vals, w0=w0, a=a):
                t1 = _now()
                w0(port, vals)
                a[1] += _now() - t1

            c.do_step, c.read, c.write = do_step, read, write
        m.initialize()
        for a in acc.values():
            a[0] = a[1] = 0.0
            a[2] = 0
        n = m.n_steps() - m.steps
        gc.collect()
        t0 = _now()
        try:
            m.advance(n)
        except Exception:  # noqa: BLE001 - the split covers the steps done
            pass
        wall = _now() - t0
        n = m.steps
    finally:
        system.terminate()
    inside = sum(a[0] for a in acc.values())
    ports = sum(a[1] for a in acc.values())
    return {"wall_s": wall, "steps": n,
            "do_step_us_per_step": {k: a[0] / max(n, 1) * 1e6 for k, a in acc.items()},
            "do_step_us_per_call": {k: a[0] / max(a[2], 1) * 1e6 for k, a in acc.items()},
            "ports_us_per_step": {k: a[1] / max(n, 1) * 1e6 for k, a in acc.items()},
            "master_own_us_per_step": (wall - inside - ports) / max(n, 1) * 1e6,
            "master_incl_ports_us_per_step": (wall - inside) / max(n, 1) * 1e6}


def _capture(sc) -> dict:
    """Untimed run recording, per component, the inputs written before each of its steps."""
    system, m = _build(sc)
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


def _start_alone(sc, name: str, cap: dict):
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


def _alone(sc, name: str, cap: dict) -> dict:
    """Step component ``name`` alone (its own Component, no master) with the captured inputs."""
    system, c, in_port = _start_alone(sc, name, cap)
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
            out["solvesteps_wall_s"] = _exudyn_share(sc, name, cap)
    finally:
        system.terminate()
    return out


def _exudyn_share(sc, name: str, cap: dict) -> float:
    """Wall time (s) spent in the plant's Exudyn step (``IncrementalSolver.advance``: restart and
    ``SolveSteps``) during a replay of the captured inputs on a fresh system: the physics floor of
    the same trajectory, without the plant's Python around it."""
    system, c, in_port = _start_alone(sc, name, cap)
    try:
        solver = c.block.solver
        advance = solver.advance
        acc = [0.0]

        def timed(t, h, before=None, advance=advance, acc=acc):
            t0 = _now()
            try:
                return advance(t, h, before)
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


def _cosim_in_run_floor(sc) -> dict:
    """An instrumented co-sim run: wall time inside the plant's Exudyn step (every
    ``IncrementalSolver.advance``, FMUs included: their shells run the same module in this
    process). The same physics as the isolated floor, paid in the main job's own run: it differs
    from the floor by what the rest of the step does to the caches."""
    from plant import solver as plant_solver

    cls = plant_solver.IncrementalSolver
    advance = cls.advance
    acc = [0.0, 0]

    def timed(self, t, h, before=None):
        t0 = _now()
        try:
            return advance(self, t, h, before)
        finally:
            acc[0] += _now() - t0
            acc[1] += 1

    cls.advance = timed
    try:
        r = _cosim(sc)
    finally:
        cls.advance = advance
    return {"wall_s": acc[0], "steps": acc[1], "cosim_wall_s": r["wall_s"]}


def _monolithic(sc, with_controller: bool = True) -> dict:
    """One Exudyn solve: plant model + controller block's step in a PreStepUserFunction.

    ``with_controller=False``: the plant's outputs and contact only, inputs held at their initial
    values (the one-solve floor of the plant).
    """
    import exudyn as exu

    from cosim.master import Master
    from cosim.system import build_system

    system = build_system(sc)
    try:
        pn = _plant_name(sc)
        others = [n for n in system.components if n != pn]
        comps = system.components
        if len(others) != 1 or comps[pn].kind != "block" or comps[others[0]].kind != "block":
            raise InputError("monolithic: needs one plant block and one controller block")
        cn = others[0]
        plant, ctrl = comps[pn].block, comps[cn].block
        # the same initialisation handshake as the co-simulation (not in the timed part)
        ex = sc.experiment
        m = Master(system, start_time=ex.start_time, stop_time=ex.stop_time, step_size=ex.step_size,
                   scheme=ex.master, record=[])
        m.initialize()
        if not hasattr(getattr(plant, "model", None), "mbs"):
            raise InputError(f"monolithic: component {pn!r} has no Exudyn model")
        h = sc.experiment.step_size
        n = m.n_steps()
        mult = system.multiples[cn]
        if system.multiples[pn] != 1:
            raise InputError("monolithic: the plant must step on the base grid")
        to_ctrl = [(comps[c.src].var(c.src_var).vr, comps[c.dst].var(c.dst_var).vr)
                   for c in system.connections if c.src == pn and c.dst == cn]
        to_plant = [(comps[c.src].var(c.src_var).vr, comps[c.dst].var(c.dst_var).vr)
                    for c in system.connections if c.src == cn and c.dst == pn]
        pv, cv = plant.values, ctrl.values
        model = plant.model
        mbs = model.mbs
        sub = int(plant.substeps)
        dt = h / sub
        model.substep = dt
        contact_pre = model.pre_step
        apply_inputs = plant.apply_inputs     # what the plant's step does first
        outputs = plant.write_outputs         # the plant's own outputs (tip, contact law, F/T sensor)
        gs = sc.experiment.master == "gauss-seidel" and system.order.index(cn) < system.order.index(pn)
        t0s = sc.experiment.start_time
        state = {"i": 0}
        ctrl_step = ctrl.do_step

        def controller_sample(k):
            for s, d in to_ctrl:
                cv[d] = pv[s]
            ctrl_step(t0s + k * h, mult * h)
            for s, d in to_plant:
                pv[d] = cv[s]
            apply_inputs()

        def pre_step(mbs_, t):
            i = state["i"]
            state["i"] = i + 1
            if i % sub == 0:                  # a communication point t_k
                k = i // sub
                if k > 0:
                    outputs(h)                # plant outputs at t_k (tip, contact, sensor)
                if with_controller and k % mult == 0:
                    if gs:                    # controller first: the plant sees u(t_k) from y(t_k)
                        controller_sample(k)
                    else:                     # Jacobi: the plant gets the previous sample's u
                        for s, d in to_plant:
                            pv[d] = cv[s]
                        apply_inputs()
                        for s, d in to_ctrl:
                            cv[d] = pv[s]
                        ctrl_step(t0s + k * h, mult * h)
            if contact_pre is not None:
                contact_pre(mbs_, t)
            return True

        mbs.SetPreStepUserFunction(pre_step)
        from plant.solver import simulation_settings

        sim = simulation_settings(n * sub, n * h)
        sim.timeIntegration.startTime = t0s
        sim.timeIntegration.endTime = t0s + n * h
        # Exudyn's faster mode here: a Jacobian per step (1.1 Newton iterations per step) beats
        # reusing one across steps (5.9 iterations); the co-simulated plant's restart gives Newton
        # the current mass matrix instead, see plant.solver
        sim.timeIntegration.newton.modifiedNewtonJacUpdatePerStep = True
        gc.collect()
        t0 = _now()
        exu.SolveDynamic(mbs, sim, updateInitialValues=True)
        wall = _now() - t0
        outputs(h)
        tip = list(model.tip()[0])
    finally:
        system.terminate()
    return {"wall_s": wall, "steps": n, "pre_steps": state["i"], "tip_end": tip}


def _direct_loop(sc) -> dict:
    """Generic monolithic stand-in: the blocks stepped by a hand-written loop, no master."""
    from cosim.master import Master
    from cosim.system import build_system

    system = build_system(sc)
    try:
        comps = system.components
        if any(c.kind != "block" for c in comps.values()):
            raise InputError("direct loop: blocks only")
        ex = sc.experiment
        m = Master(system, start_time=ex.start_time, stop_time=ex.stop_time, step_size=ex.step_size,
                   scheme=ex.master, record=[])
        m.initialize()
        h, n, t0s = sc.experiment.step_size, m.n_steps(), sc.experiment.start_time
        order = [(comps[nm].block, system.multiples[nm],
                  [(comps[c.src].block.values, comps[c.src].var(c.src_var).vr, comps[nm].var(c.dst_var).vr)
                   for c in system.connections if c.dst == nm]) for nm in system.order]
        gc.collect()
        t0 = _now()
        for k in range(n):
            t = t0s + k * h
            for blk, mu, ins in order:
                if k % mu == 0:
                    v = blk.values
                    for src, s, d in ins:
                        v[d] = src[s]
                    blk.do_step(t, mu * h)
        wall = _now() - t0
    finally:
        system.terminate()
    return {"wall_s": wall, "steps": n}


# ---------------------------------------------------------------------------------------------
_PREDICT = """
import json, sys, time
t0 = time.perf_counter()
from cosim.prediction import predict
data = json.loads(sys.argv[1])
predict(data, sys.argv[2])
print(time.perf_counter() - t0)
"""


def prediction_cost(sc) -> dict:
    """Wall seconds of the stability prediction a run makes before it starts, in a fresh process
    as ``cosim run`` makes it: ``cold`` with an empty cache (the first run of a configuration),
    ``warm`` with the cache that run left (every later one)."""
    import json
    import subprocess
    import sys
    import tempfile

    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "XDG_CACHE_HOME": cache}
        for kind in ("cold", "warm"):
            r = subprocess.run([sys.executable, "-c", _PREDICT, json.dumps(sc.to_dict(), default=str),
                                str(sc.path or sc.name)], capture_output=True, text=True, env=env, timeout=600)
            out[kind] = float(r.stdout.strip().splitlines()[-1]) if r.returncode == 0 and r.stdout.strip() else None
    return out


def bench_scenario(scenario: str = "liver-scan", *, stop_time: float | None = None,
                   step_size: float | None = None, overrides: Sequence[str] | dict | None = None,
                   repeat: int = 1, fmu: bool | None = None,
                   progress: Callable[[str], None] | None = None) -> dict:
    """Measure co-sim vs monolithic vs plant alone in this process; returns a dict of seconds.

    ``fmu``: also time the co-simulation with the plant FMU, and with every dual-source component as
    its FMU (``None``: with the FMUs the scenario declares and that are built; ``True``: the missing
    ones are built into a temporary folder). Raises :class:`InputError` on a bad scenario; a
    failing scenario is reported in the result (``error``), its timings cover the steps done.
    """
    say = progress or (lambda s: None)
    sc = _load(scenario, overrides, stop_time, step_size)
    pn = _plant_name(sc)
    sc_block = _load(scenario, overrides, stop_time, step_size, _use_overrides(sc, "block"))
    want_fmu = (pn in _dual(sc) and _fmu_file(sc, pn) is not None) if fmu is None else bool(fmu)
    if want_fmu and pn not in _dual(sc):
        raise InputError(f"--fmu: component {pn!r} does not declare both a block and an FMU")
    # --fmu builds what is missing; by default only what `cosim build` made is timed
    fmu_paths, fmu_built = _bench_fmus(sc, fmu is True, say) if want_fmu else ({}, [])
    fmu_path = fmu_paths.get(pn)
    fmu_over = {f"components.{n}.fmu": str(fmu_paths[n]) for n in fmu_built}
    # every dual-source component as its FMU: the main job's configuration (`--controller fmu`)
    all_fmu = want_fmu and len(fmu_paths) > 1 and len(fmu_paths) == len(_dual(sc))

    def load_fmu_variants():
        a = (_load(scenario, overrides, stop_time, step_size, {**_use_overrides(sc, "fmu"), **fmu_over})
             if want_fmu else None)
        b = (_load(scenario, overrides, stop_time, step_size,
                   {**_use_overrides(sc, "fmu", "fmu"), **fmu_over}) if all_fmu else None)
        return a, b

    sc_fmu, sc_all = load_fmu_variants()

    from cosim.system import build_system
    probe = build_system(sc_block)
    try:
        exu_plant = (hasattr(probe.components[pn], "block")
                     and type(probe.components[pn].block).__module__.startswith("plant."))
        names = list(probe.components)
    finally:
        probe.terminate()

    say("capture run (inputs for the plant-alone replay)")
    cap = _capture(sc_block)
    truncated = None
    first_error = None if cap["ok"] else cap["init"].get("_error")
    if not cap["ok"]:
        # the scenario fails part-way: benchmark every variant over the steps before the failure
        k = (cap["steps"] // cap["period"]) * cap["period"]
        if k < 1:
            raise InputError(f"{scenario}: the scenario fails in its first step "
                             f"({cap['init'].get('_error')}); nothing to benchmark")
        truncated = k * sc.experiment.step_size
        stop_time = truncated
        sc = _load(scenario, overrides, stop_time, step_size)
        sc_block = _load(scenario, overrides, stop_time, step_size, _use_overrides(sc, "block"))
        sc_fmu, sc_all = load_fmu_variants()
        cap = _capture(sc_block)
    res: dict[str, Any] = {"scenario": sc.name, "plant": pn, "components": names,
                           "step_size_s": sc.experiment.step_size, "master": sc.experiment.master,
                           "stop_time_s": sc.experiment.stop_time - sc.experiment.start_time,
                           "multiples": {}, "fmu_path": str(fmu_path) if want_fmu else None,
                           "fmu_built_for_bench": pn in fmu_built,
                           "fmus_built_for_bench": fmu_built,
                           "monolithic_kind": "exudyn" if exu_plant else "direct-loop",
                           "error": first_error,
                           "truncated_to_s": truncated}
    best: dict[str, dict] = {}
    floor_replays: list[float] = []     # s, the plant's Exudyn steps of each repeat's replay
    main_job_runs: list[float] = []     # s, each repeat's main job (every component as its FMU)

    def keep(key, r):
        if key not in best or r["wall_s"] < best[key]["wall_s"]:
            best[key] = r

    for rep in range(max(1, int(repeat))):
        say(f"repeat {rep + 1}: co-sim (blocks)")
        keep("cosim", _cosim(sc_block))
        if sc_fmu is not None:
            say(f"repeat {rep + 1}: co-sim (plant FMU)")
            keep("cosim_fmu", _cosim(sc_fmu))
        if sc_all is not None:
            say(f"repeat {rep + 1}: co-sim (all FMUs)")
            r = _cosim(sc_all)
            main_job_runs.append(r["wall_s"])
            keep("cosim_all_fmu", r)
            if exu_plant:
                say(f"repeat {rep + 1}: co-sim (all FMUs), its Exudyn steps timed")
                inrun = _cosim_in_run_floor(sc_all)
                if inrun["steps"]:
                    keep("floor_in_run", inrun)
        say(f"repeat {rep + 1}: monolithic")
        try:
            keep("monolithic", _monolithic(sc_block) if exu_plant else _direct_loop(sc_block))
            if exu_plant:
                keep("monolithic_plant", _monolithic(sc_block, with_controller=False))
                say(f"repeat {rep + 1}: hand-written loop")
                keep("direct", _direct_loop(sc_block))
        except InputError as exc:
            res["monolithic_error"] = str(exc)
        for n in names:
            say(f"repeat {rep + 1}: {n} alone")
            r = _alone(sc_block, n, cap)
            keep(f"alone:{n}", r)
            if n == pn and "solvesteps_wall_s" in r:   # the floor: the best of its own replays
                floor_replays.append(r["solvesteps_wall_s"])
                keep("floor", {"wall_s": r["solvesteps_wall_s"], "steps": r["steps"]})
    say("prediction before the run (fresh processes)")
    res["prediction_s"] = prediction_cost(sc)
    say("instrumented co-sim run (time split)")
    res["split"] = _cosim_split(sc_block)
    res.update(best)
    cs = best["cosim"]
    res["multiples"] = {}
    res["realtime_factor"] = cs["sim_s"] / cs["wall_s"] if cs["wall_s"] > 0 else None
    res["cosim_us_per_step"] = cs["wall_s"] / max(cs["steps"], 1) * 1e6
    if "monolithic" in best:
        res["ratio_cosim_monolithic"] = cs["wall_s"] / best["monolithic"]["wall_s"]
        res["monolithic_us_per_step"] = best["monolithic"]["wall_s"] / best["monolithic"]["steps"] * 1e6
    if "direct" in best:  # the same blocks (same plant solver) without the master
        res["ratio_cosim_direct"] = cs["wall_s"] / best["direct"]["wall_s"]
        res["direct_us_per_step"] = best["direct"]["wall_s"] / best["direct"]["steps"] * 1e6
    pa = best[f"alone:{pn}"]
    res["ratio_cosim_plant_alone"] = cs["wall_s"] / pa["wall_s"] if pa["wall_s"] > 0 else None
    res["plant_alone_us_per_step"] = pa["wall_s"] / max(pa["steps"], 1) * 1e6
    floor = best.get("floor")
    res["floor_replays_s"] = floor_replays
    res["main_job_runs_s"] = main_job_runs
    if floor is not None:
        res["solvesteps_wall_s"] = floor["wall_s"]
        res["solvesteps_us_per_step"] = floor["wall_s"] / max(floor["steps"], 1) * 1e6
        res["ratio_cosim_solvesteps"] = cs["wall_s"] / floor["wall_s"]
    if "cosim_fmu" in best:
        cf = best["cosim_fmu"]
        res["realtime_factor_fmu"] = cf["sim_s"] / cf["wall_s"]
        res["ratio_cosim_fmu_monolithic"] = (cf["wall_s"] / best["monolithic"]["wall_s"]
                                             if "monolithic" in best else None)
        res["ratio_cosim_fmu_plant_alone"] = cf["wall_s"] / pa["wall_s"]
    if "cosim_all_fmu" in best:
        ca = best["cosim_all_fmu"]
        res["realtime_factor_all_fmu"] = ca["sim_s"] / ca["wall_s"]
        if floor is not None:
            res["ratio_cosim_all_fmu_solvesteps"] = ca["wall_s"] / floor["wall_s"]
            # each repeat's main job against its own replay: how far one repeat alone may stray
            res["ratio_cosim_all_fmu_solvesteps_per_repeat"] = [
                m / f for m, f in zip(main_job_runs, floor_replays) if f > 0]
        fr = best.get("floor_in_run")
        if fr is not None:
            res["in_run_solvesteps_us_per_step"] = fr["wall_s"] / fr["steps"] * 1e6
            res["ratio_cosim_all_fmu_in_run_solvesteps"] = ca["wall_s"] / fr["wall_s"]
        res["ratio_cosim_all_fmu_monolithic"] = (ca["wall_s"] / best["monolithic"]["wall_s"]
                                                 if "monolithic" in best else None)
    alone_sum = sum(best[f"alone:{n}"]["wall_s"] for n in names)
    comp_steps = sum(cs["component_steps"].values())
    res["components_alone_s"] = {n: best[f"alone:{n}"]["wall_s"] for n in names}
    res["component_us_per_own_step"] = {n: best[f"alone:{n}"]["wall_s"] / max(best[f"alone:{n}"]["steps"], 1) * 1e6
                                        for n in names}
    res["master_overhead_us_per_step"] = (cs["wall_s"] - alone_sum) / max(cs["steps"], 1) * 1e6
    res["master_overhead_us_per_component_step"] = (cs["wall_s"] - alone_sum) / max(comp_steps, 1) * 1e6
    return res


# -- master overhead on trivial components -------------------------------------------------------
_TRIVIAL = """name: trivial-{kind}
system:
  components:
    a: {{{src}}}
    b: {{{src}}}
  connections:
    - {{from: a.y, to: b.u}}
    - {{from: b.y, to: a.u}}
experiment: {{stop_time: {stop}, step_size: 0.001, master: gauss-seidel}}
"""


def master_overhead(steps: int = 5000, kinds: Sequence[str] = ("block", "fmu")) -> dict:
    """Master overhead per communication step per component on two trivial integrators in a ring.

    ``block``: two ``benchmarks.trivial:Integrator`` blocks in process; overhead = (master loop - a direct
    write/do_step/read loop over the same components) / steps / 2.
    ``fmu``: the Integrator FMU (``fmus/Integrator.fmu``, else built into a temporary folder) timed
    with :mod:`benchmarks.master` (the master engineer's benchmark): overhead = (master - ctypes
    floor) / steps / FMU, the fmpy-loop figure beside it.
    """
    from cosim.paths import ROOT

    out: dict[str, Any] = {"steps": steps}
    h = 1e-3
    with tempfile.TemporaryDirectory(prefix="cosim_bench_") as tmp:
        tmp = Path(tmp)
        if "block" in kinds:
            p = tmp / "trivial-block.yaml"
            p.write_text(_TRIVIAL.format(kind="block", src="block: benchmarks.trivial:Integrator", stop=steps * h))
            sc = _load(str(p), None, None, None)
            r = _cosim(sc)
            from cosim.system import build_system
            system = build_system(sc)
            try:
                a, b = system.components["a"], system.components["b"]
                for c in (a, b):
                    c.setup(0.0, sc.experiment.stop_time)
                    c.enter_initialization()
                    c.exit_initialization()
                pa_in, pa_out = a.real_port([a.var("u").vr]), a.real_port([a.var("y").vr])
                pb_in, pb_out = b.real_port([b.var("u").vr]), b.real_port([b.var("y").vr])
                yb = 0.0
                t0 = _now()
                for k in range(steps):
                    t = k * h
                    a.write(pa_in, (yb,))
                    a.do_step(t, h)
                    ya = a.read(pa_out)[0]
                    b.write(pb_in, (ya,))
                    b.do_step(t, h)
                    yb = b.read(pb_out)[0]
                direct = _now() - t0
            finally:
                system.terminate()
            out["block"] = {"master_us_per_step": r["wall_s"] / steps * 1e6,
                            "direct_us_per_step": direct / steps * 1e6,
                            "overhead_us_per_step_per_component": (r["wall_s"] - direct) / steps / 2 * 1e6}
        if "fmu" in kinds:
            from benchmarks import master as bm
            fmu = ROOT / "fmus" / "Integrator.fmu"
            if not fmu.is_file():
                from cosim.fmi.export import build_fmu
                fmu = build_fmu("Integrator", "benchmarks.trivial:Integrator", {}, tmp)
            mode = bm.floor_mode()       # the master's own call path: C calls or ctypes
            floor = bm.bench_fmpy_loop(fmu, 2, steps, h, mode)
            loop = bm.bench_fmpy_loop(fmu, 2, steps, h, "fmpy")
            master = bm.bench_master(fmu, 2, steps, h, "gauss-seidel", tmp)
            label = "C-call" if mode == "c" else "ctypes"
            out["fmu"] = {"master_us_per_step": master * 2e6, "direct_us_per_step": floor * 2e6,
                          "fmpy_loop_us_per_step_per_fmu": loop * 1e6,
                          "overhead_us_per_step_per_component": (master - floor) * 1e6,
                          "floor": label,
                          "source": f"benchmarks.master (master vs {label} floor)"}
    return out


# -- profile ------------------------------------------------------------------------------------
def profile_cosim(scenario: str, *, stop_time=None, step_size=None, overrides=None, top: int = 15,
                  use: str = "block") -> dict:
    """cProfile of the master's loop: top functions by own time and own time per code area.
    ``use``: ``block`` (in-process blocks) or ``fmu`` (every component that has one as its FMU;
    their Python runs in this thread, so the profile sees it)."""
    import cProfile
    import pstats

    from cosim.components import StepFailed

    sc0 = _load(scenario, overrides, stop_time, step_size)
    extra = _use_overrides(sc0, use, use)
    if use == "fmu":   # the FMUs `cosim build` made; the missing ones built into a temporary folder
        if not _dual(sc0):
            raise InputError(f"--profile --fmu: {scenario} has no component with both a block and an FMU")
        paths, built = _bench_fmus(sc0, True, lambda s: None)
        extra.update({f"components.{n}.fmu": str(paths[n]) for n in built})
    sc = _load(scenario, overrides, stop_time, step_size, extra)
    system, m = _build(sc)
    pr = cProfile.Profile()
    failed = None
    try:
        m.initialize()
        s0 = m.steps
        pr.enable()
        try:
            m.advance(m.n_steps() - s0)
        except StepFailed as exc:     # profile the steps done before the failure
            failed = str(exc)
        pr.disable()
        n = max(m.steps - s0, 1)
    finally:
        system.terminate()
    st = pstats.Stats(pr)
    rows = []
    areas: dict[str, float] = {}
    total = 0.0
    for (file, line, fn), (cc, nc, tt, ct, callers) in st.stats.items():
        total += tt
        rel = file.replace(os.sep, "/")
        if "/plant/" in rel:
            area = "plant/"
        elif "/controller/" in rel:
            area = "controller/"
        elif "/cosim/" in rel:
            area = "cosim/"
        elif file == "~":
            area = "builtin:" + ("exudyn" if "exudyn" in fn else "numpy" if "numpy" in fn else "other")
        else:
            area = "numpy" if "numpy" in rel else "other"
        areas[area] = areas.get(area, 0.0) + tt
        # the project's files by their path in it (an FMU runs its copy from resources/)
        short = next((rel.split(k, 1)[-1] for k in (str(ROOT) + "/", "/resources/", "site-packages/")
                      if k in rel), rel)
        rows.append((tt, nc, f"{short}:{line}({fn})"))
    rows.sort(reverse=True)
    return {"steps": n, "total_s": total, "failed": failed,
            "top": [{"own_s": tt, "calls": nc, "us_per_step": tt / n * 1e6, "where": w}
                    for tt, nc, w in rows[:top]],
            "areas_us_per_step": {k: v / n * 1e6 for k, v in sorted(areas.items(), key=lambda kv: -kv[1])}}


# -- memory -----------------------------------------------------------------------------------
def memory_check(scenario: str, *, stop_time: float = 600.0, step_size=None, overrides=None,
                 record_every: int = 1000, samples: int = 20, fmu: bool = False,
                 progress: Callable[[float, int], None] | None = None) -> dict:
    """Run the co-simulation to ``stop_time`` in chunks, sampling RSS; recorder thinned.

    The recorder keeps every ``record_every``-th row (its growth, ``rows x columns x 8`` bytes, is
    reported separately as the expected growth); everything else should stay flat. ``fmu``: every
    dual-source component as its FMU (the main job's configuration; missing FMUs are built into a
    temporary folder), else in-process blocks.
    """
    sc0 = _load(scenario, overrides, stop_time, step_size)
    use = _use_overrides(sc0, "block")
    if fmu:
        if not _dual(sc0):
            raise InputError(f"--fmu: {scenario} declares no component with both a block and an FMU")
        paths, built = _bench_fmus(sc0, True, lambda s: None)
        use = {**_use_overrides(sc0, "fmu", "fmu"), **{f"components.{n}.fmu": str(paths[n]) for n in built}}
    sc = _load(scenario, overrides, stop_time, step_size,
               {**use, "experiment.record_every": int(record_every)})
    from cosim.components import StepFailed

    system, m = _build(sc)
    rows = []
    try:
        m.initialize()
        n = m.n_steps()
        chunk = max(1, n // samples)
        gc.collect()
        rows.append((m.t, m.steps, rss_bytes(), m.recorder.rows, 0.0))
        t0 = _now()
        failed = None
        while m.steps < n:
            try:
                m.advance(min(chunk, n - m.steps))
            except StepFailed as exc:   # report the RSS up to the failure
                failed = str(exc)
            rows.append((m.t, m.steps, rss_bytes(), m.recorder.rows, _now() - t0))
            if progress is not None:
                progress(m.t, rows[-1][2])
            if failed:
                break
        wall = _now() - t0
    finally:
        system.terminate()
    ncols = m.recorder.ncols
    first_after = rows[1] if len(rows) > 1 else rows[0]
    rec_growth = (rows[-1][3] - first_after[3]) * ncols * 8
    cr = m.recorder.chunk_rows
    rec_alloc = (rows[-1][3] // cr - first_after[3] // cr) * cr * ncols * 8
    return {"scenario": sc.name, "stop_time_s": m.t - m.t0, "steps": m.steps, "wall_s": wall,
            "asked_time_s": sc.experiment.stop_time - sc.experiment.start_time,
            "failed": failed, "sources": {k: c.kind for k, c in system.components.items()},
            "record_every": int(record_every), "recorder_columns": ncols,
            "samples": [{"t_s": t, "steps": k, "rss_MB": r / 2**20, "recorder_rows": rr, "wall_s": w}
                        for t, k, r, rr, w in rows],
            "rss_growth_MB": (rows[-1][2] - first_after[2]) / 2**20,
            "rss_growth_total_MB": (rows[-1][2] - rows[0][2]) / 2**20,
            "recorder_growth_expected_MB": rec_growth / 2**20,
            "recorder_chunks_allocated_MB": rec_alloc / 2**20,
            "chunk_rows": m.recorder.chunk_rows}
