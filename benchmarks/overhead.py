"""The master's own cost: an instrumented co-simulation run (time inside each component's
``do_step`` and its port reads and writes), the same blocks stepped by a hand-written loop, and the
master on trivial components (:func:`master_overhead`: two ``benchmarks.trivial:Integrator`` blocks,
and the trivial FMU through :mod:`benchmarks.master`).
"""
from __future__ import annotations

import gc
import tempfile
import time
from pathlib import Path
from typing import Any, Sequence

from cosim.errors import InputError
from cosim.master.schemes import GAUSS_SEIDEL

from benchmarks.master import bench_fmpy_loop, bench_master, floor_mode
from benchmarks.variants import build_master, load_variant, time_cosim

__all__ = ["time_cosim_split", "time_direct_loop", "master_overhead"]

_now = time.perf_counter


def time_cosim_split(sc) -> dict:
    """An instrumented co-sim run: wall time inside each component's do_step and port read/write."""
    system, m = build_master(sc)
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


def time_direct_loop(sc) -> dict:
    """The blocks stepped by a hand-written loop, no master: the master's own cost against it, and
    the monolithic stand-in of a scenario whose plant is not an Exudyn block."""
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
    with :mod:`benchmarks.master`: overhead = (master - floor) / steps / FMU, the floor a Python loop
    on the master's own call path (C calls, else ctypes), the fmpy-loop figure beside it.
    """
    from cosim.paths import ROOT

    out: dict[str, Any] = {"steps": steps}
    h = 1e-3
    with tempfile.TemporaryDirectory(prefix="cosim_bench_") as tmp:
        tmp = Path(tmp)
        if "block" in kinds:
            p = tmp / "trivial-block.yaml"
            p.write_text(_TRIVIAL.format(kind="block", src="block: benchmarks.trivial:Integrator", stop=steps * h))
            sc = load_variant(str(p), None, None, None)
            r = time_cosim(sc)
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
            fmu = ROOT / "fmus" / "Integrator.fmu"
            if not fmu.is_file():
                from cosim.fmi.export import build_fmu
                fmu = build_fmu("Integrator", "benchmarks.trivial:Integrator", {}, tmp)
            mode = floor_mode()       # the master's own call path: C calls or ctypes
            floor = bench_fmpy_loop(fmu, 2, steps, h, mode)
            loop = bench_fmpy_loop(fmu, 2, steps, h, "fmpy")
            master = bench_master(fmu, 2, steps, h, GAUSS_SEIDEL, tmp)
            label = "C-call" if mode == "c" else "ctypes"
            out["fmu"] = {"master_us_per_step": master * 2e6, "direct_us_per_step": floor * 2e6,
                          "fmpy_loop_us_per_step_per_fmu": loop * 1e6,
                          "overhead_us_per_step_per_component": (master - floor) * 1e6,
                          "floor": label,
                          "source": f"benchmarks.master (master vs {label} floor)"}
    return out
