"""Benchmark: the master's overhead per communication step per component, on trivial FMUs.

``python -m benchmarks.master [--steps N] [--fmus K]`` builds the trivial Integrator FMU (pythonfmu
shell of :class:`benchmarks.trivial.Integrator`) into a temporary folder, connects K instances in a ring
(``i_j.y -> i_{j+1}.u``) and times, in one process:

1. ``fmpy loop``: the bare fmpy loop (``getReal``, ``setReal``, ``doStep`` per
   FMU per step through fmpy's public ``FMU2Slave`` methods);
2. ``ctypes floor``: the same three FMI calls on preallocated arrays straight to the C functions
   through ctypes;
3. ``C-call floor``: the same three calls through ``cosim_fmi2_call`` (:mod:`cosim.fmi.runtime`),
   the master's own call path when it compiles, from a Python loop (the cheapest loop written in
   Python; the master's own loop over FMUs on this path runs in C,
   :mod:`cosim.master.native_loop`, and may come out below it: a negative overhead);
4. ``master``: :class:`cosim.master.Master` (Gauss-Seidel and Jacobi, constant extrapolation,
   recording every connected output each step).

Overhead of the master = (master - floor) per step per FMU, the floor being the master's own call
path (C calls, else ctypes).

``python -m benchmarks.master --study`` prints instead the numerical study of the master on the
two-mass oscillator (``examples/two-mass.yaml`` split at a force-velocity bond): global error
and observed order as H halves for Jacobi/Gauss-Seidel x constant/linear extrapolation, the bond's
energy residual, and adaptive vs fixed step counts for a requested error. Ratios are the robust numbers;
absolute microseconds are noisy on a shared machine. Nothing here is asserted by the tests.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from cosim.master.schemes import GAUSS_SEIDEL, JACOBI, SCHEMES


def _scenario_text(fmu: Path, k: int, scheme: str, stop: float, h: float) -> str:
    comps = "\n".join(f"    i{j}: {{fmu: '{fmu}', parameters: {{x0: 1.0, k: -0.1}}}}" for j in range(k))
    conns = "\n".join(f"    - {{from: i{j}.y, to: i{(j + 1) % k}.u}}" for j in range(k))
    return (f"name: bench\nsystem:\n  components:\n{comps}\n  connections:\n{conns}\n"
            f"experiment: {{stop_time: {stop!r}, step_size: {h!r}, master: {scheme}}}\n")


def floor_mode() -> str:
    """The hand-written loop that uses the master's own call path: ``c`` or ``ctypes``."""
    from cosim.fmi.runtime import call_module

    return "c" if call_module() is not None else "ctypes"


def bench_fmpy_loop(fmu: Path, k: int, steps: int, h: float, mode: str = "fmpy") -> float:
    """Seconds per step per FMU of a hand-written loop: ``fmpy`` (FMU2Slave's methods), ``ctypes``
    (the C functions on preallocated arrays) or ``c`` (the same through ``cosim_fmi2_call``)."""
    from fmpy.fmi2 import FMU2Slave, fmi2Real, fmi2ValueReference

    from cosim.components import extracted_fmu

    unzip, md = extracted_fmu(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slaves = []
    for j in range(k):
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"b{j}")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setReal([vr["x0"], vr["k"]], [1.0, -0.1])
        s.exitInitializationMode()
        slaves.append(s)
    vy, vu = vr["y"], vr["u"]
    try:
        if mode == "fmpy":
            ys = [s.getReal([vy])[0] for s in slaves]
            t0 = time.perf_counter()
            for n in range(steps):
                t = n * h
                for j, s in enumerate(slaves):
                    s.setReal([vu], [ys[j - 1]])
                    s.doStep(t, h)
                    ys[j] = s.getReal([vy])[0]
            return (time.perf_counter() - t0) / steps / k
        fns = [(s._functions["fmi2GetReal"], s._functions["fmi2SetReal"], s._functions["fmi2DoStep"],
                s.component) for s in slaves]
        vry, vru = (fmi2ValueReference * 1)(vy), (fmi2ValueReference * 1)(vu)
        bufs = [(fmi2Real * 1)() for _ in slaves]
        for (g, _, _, c), b in zip(fns, bufs):
            g(c, vry, 1, b)
        if mode == "c":
            return _c_loop(fns, steps, h, vry, vru, bufs)
        t0 = time.perf_counter()
        for n in range(steps):
            t = n * h
            for j, (g, st, d, c) in enumerate(fns):
                b = bufs[j]
                st(c, vru, 1, bufs[j - 1])
                d(c, t, h, 1)
                g(c, vry, 1, b)
        return (time.perf_counter() - t0) / steps / k
    finally:
        for s in slaves:
            s.terminate()
            s.fmi2FreeInstance(s.component)


def _c_loop(fns, steps, h, vry, vru, bufs) -> float:
    from ctypes import addressof, c_void_p, cast

    from cosim.fmi.runtime import call_module

    fast = call_module()
    get_real, set_real, do_step = fast.get_real, fast.set_real, fast.do_step
    adr = [tuple(cast(f, c_void_p).value for f in fs[:3]) + (fs[3], addressof(b))
           for fs, b in zip(fns, bufs)]
    ay, au = addressof(vry), addressof(vru)
    ys = [b[0] for b in bufs]
    k = len(fns)
    t0 = time.perf_counter()
    for n in range(steps):
        t = n * h
        for j, (g, st, d, c, b) in enumerate(adr):
            if set_real(st, c, au, b, 1, (ys[j - 1],)) > 1 or do_step(d, c, t, h, True) > 1:
                raise RuntimeError("trivial FMU failed")
            ys[j] = get_real(g, c, ay, b, 1)[0]
    return (time.perf_counter() - t0) / steps / k


def bench_master(fmu: Path, k: int, steps: int, h: float, scheme: str, tmp: Path) -> float:
    from cosim.master import Master
    from cosim.scenario.schema import load_scenario
    from cosim.system import build_system

    p = tmp / f"bench-{scheme}.yaml"
    p.write_text(_scenario_text(fmu, k, scheme, steps * h, h))
    sc = load_scenario(p)
    m = Master.from_scenario(sc, build_system(sc))
    m.initialize()
    t0 = time.perf_counter()
    res = m.run()
    dt = time.perf_counter() - t0
    assert res.status == "ok" and res.steps == steps, res.reason
    return dt / steps / k


TWO_MASS = str(Path(__file__).resolve().parents[1] / "examples" / "two-mass.yaml")


def _demoblocks():
    """The examples' demo blocks (``examples/demoblocks.py``, not an installed module)."""
    import importlib.util

    path = Path(TWO_MASS).with_name("demoblocks.py")
    spec = importlib.util.spec_from_file_location("demoblocks", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def study() -> None:
    """Convergence, energy residual and adaptive-vs-fixed numbers on the two-mass oscillator."""
    import numpy as np

    from cosim.runs import run_scenario

    two_mass_exact = _demoblocks().two_mass_exact

    fast = {"components.mass1.parameters.substeps": 4, "components.spring.parameters.substeps": 4}

    def err(res, **p):
        d = res.data()
        ex = two_mass_exact(d["time"], **p)
        return max(np.abs(d["mass1.x"] - ex[:, 0]).max(), np.abs(d["spring.x"] - ex[:, 2]).max())

    Hs = (0.02, 0.01, 0.005, 0.0025)
    print("two-mass oscillator, 0..2 s; global error = max |x - x_exact| of both masses")
    print(f"{'master':<14}{'extrap.':<10}" + "".join(f"{'H=' + str(H):>12}" for H in Hs)
          + f"{'orders':>22}{'bond residual J (H..)':>40}")
    for scheme in SCHEMES:
        for ext in ("constant", "linear"):
            runs = [run_scenario(TWO_MASS, dict(fast, **{"experiment.extrapolation": ext,
                                                          "experiment.stop_time": 2.0}),
                                 step_size=H, master=scheme) for H in Hs]
            e = [err(r) for r in runs]
            orders = " ".join(f"{np.log2(a / b):.2f}" for a, b in zip(e, e[1:]))
            res = " ".join(f"{r.energy_residual_J['coupling']:.2e}" for r in runs)
            print(f"{scheme:<14}{ext:<10}" + "".join(f"{x:>12.3e}" for x in e) + f"{orders:>22}  {res}")
    damp = dict(fast, **{"components.mass1.parameters.c": 2.0, "components.spring.parameters.c": 2.0,
                         "experiment.stop_time": 6.0})
    p = dict(c1=2.0, c2=2.0)
    target = 7e-4
    print(f"\nadaptive vs fixed (damped c = 2 N s/m, 0..6 s, Gauss-Seidel, requested error {target:g} m)")
    H = 0.008
    while True:
        r = run_scenario(TWO_MASS, damp, step_size=H)
        e = err(r, **p)
        print(f"  fixed H={H:<8g} steps={r.steps:<6d} doSteps={sum(r.component_steps.values()):<6d} error={e:.3e}")
        if e <= target:
            break
        H /= 2
    for tol in (1e-2, 3e-3):
        a = run_scenario(TWO_MASS, dict(damp, **{"experiment.adaptive.enabled": True,
                                                   "experiment.adaptive.tolerance": tol,
                                                   "experiment.adaptive.h_max": 0.1}), step_size=0.0005)
        print(f"  adaptive tol={tol:<6g} steps={a.steps:<6d} doSteps={sum(a.component_steps.values()):<6d} "
              f"rejected={a.rejected_steps:<4d} error={err(a, **p):.3e} "
              f"h in [{a.h_used_min_s:g}, {a.h_used_max_s:g}] s")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.master", description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--fmus", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=3, help="best of N")
    ap.add_argument("--study", action="store_true", help="print the convergence/adaptivity study instead")
    args = ap.parse_args(argv)
    if args.study:
        study()
        return 0
    from cosim.fmi.export import build_fmu

    h = 1e-3
    with tempfile.TemporaryDirectory(prefix="cosim_bench_") as tmp:
        tmp = Path(tmp)
        fmu = build_fmu("Integrator", "benchmarks.trivial:Integrator", {}, tmp)
        best = {}
        for _ in range(args.repeat):
            loops = [("fmpy loop", "fmpy"), ("ctypes floor", "ctypes")]
            if floor_mode() == "c":
                loops.append(("C-call floor", "c"))
            runs = [(n, lambda m=m: bench_fmpy_loop(fmu, args.fmus, args.steps, h, m)) for n, m in loops]
            runs += [(f"master {sch}", lambda sch=sch: bench_master(fmu, args.fmus, args.steps, h, sch, tmp))
                     for sch in (GAUSS_SEIDEL, JACOBI)]
            for name, fn in runs:
                v = fn()
                best[name] = min(best.get(name, v), v)
    fname = "C-call floor" if "C-call floor" in best else "ctypes floor"
    floor = best[fname]
    print(f"{args.fmus} trivial Integrator FMUs in a ring, {args.steps} steps of {h} s, best of {args.repeat}")
    print(f"{'loop':<22}{'us/step/FMU':>12}{'vs fmpy loop':>14}")
    for name, v in best.items():
        print(f"{name:<22}{v * 1e6:>12.2f}{v / best['fmpy loop']:>14.2f}")
    for name in ("master gauss-seidel", "master jacobi"):
        print(f"master overhead ({name.split()[1]}): {(best[name] - floor) * 1e6:.2f} us per step per FMU "
              f"above the {fname}; {(best[name] - best['fmpy loop']) * 1e6:+.2f} us vs the fmpy loop")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
