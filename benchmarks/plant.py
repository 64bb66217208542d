"""Plant benchmark: wall time per 1 ms communication step, in-process vs. through the FMU shell.

``python -m benchmarks.plant [steps]`` prints, for the Panda variant (abdomen, sensor noise, drift and
low-pass on, gravity-compensating torques held on the inputs), microseconds of wall time per
communication step for

* ``block``: the plant block in-process (``set_real`` of the 7 torques, ``do_step``, ``get_real``
  of all 35 outputs): Exudyn's SolveSteps plus the plant's own Python;
* ``fmu``: the built FMU under an fmpy ``FMU2Slave`` loop (``setReal`` of the 7 torques,
  ``doStep``, ``getReal`` of all outputs), the way an FMI importer drives it;
* ``fmu_prealloc``: a second instance of the same FMU driven through the same fmpy functions
  (``fmi2SetReal``/``fmi2DoStep``/``fmi2GetReal``, status checked by fmpy) with preallocated
  ctypes arrays: what the FMU shell itself costs, without fmpy's per-call list<->ctypes copying;
* ``fmu_master``: a third instance driven as the co-simulation master drives it
  (:class:`cosim.components.FMUComponent` ports: the C calls of :mod:`cosim.fmi.runtime` when
  compiled, else ctypes);
* ``exudyn``: the bare Exudyn step of the same system (the solver's ``advance``: ``SolveSteps``
  and, implicit, the per-step restart; nothing of the plant's Python around it),

and the ratios ``(fmu - block) / block`` (goal below 10 %), ``(fmu_prealloc - block) / block`` and
``(fmu_master - block) / block``. The block and the three FMU instances (same plant, same inputs)
are stepped interleaved, step by step, in one process, so all see the same machine load; the steps
are split into 5 rounds and each figure is the best round's mean (robust against other load on a
shared machine; absolute times stay noisy, the ratios much less so).
"""
from __future__ import annotations

import math
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["bench_plant"]

H = 1e-3
PARAMS = {"tissue.environment": "abdomen", "sensor.noise_std": 0.1, "sensor.drift_rate": 0.05,
          "sensor.cutoff": 50.0, "sensor.seed": 1}


def _set_params(set_string, set_integer, set_real, vr: dict) -> None:
    """PARAMS through an FMU interface's typed setters (``vr``: name -> value reference)."""
    set_string([vr["tissue.environment"]], [PARAMS["tissue.environment"]])
    set_integer([vr["sensor.seed"]], [PARAMS["sensor.seed"]])
    for n in ("sensor.noise_std", "sensor.drift_rate", "sensor.cutoff"):
        set_real([vr[n]], [PARAMS[n]])


def _open_fmu(path: Path, unzipdir: str, name: str):
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(path))
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    _set_params(s.setString, s.setInteger, s.setReal, vr)
    s.exitInitializationMode()
    fin = [vr[f"robot.tau[{i}]"] for i in range(1, 8)]
    fout = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    return s, fin, fout


def bench_plant(steps: int = 2000, fmu_path: str | Path | None = None, rounds: int = 5) -> dict:
    """Time the Panda plant per 1 ms step in-process and through its FMU; returns a dict (us)."""
    from fmpy import extract
    from fmpy.fmi2 import fmi2Real, fmi2ValueReference

    from cosim.fmi.export import build_fmu
    from plant.block import PandaPlant
    from plant.robot import DEFAULT_Q_START, gravity_torques, make_robot

    tau = [float(x) for x in gravity_torques(make_robot(), DEFAULT_Q_START)]

    b = PandaPlant()
    b.setup_experiment(0.0)
    b.enter_initialization_mode()
    b.set_by_name(**PARAMS)
    b.exit_initialization_mode()
    in_vr = b.vrs("robot.tau[*]")
    out_vr = [i for i, v in enumerate(b.variables) if v.causality == "output"]

    with tempfile.TemporaryDirectory(prefix="bench_plant_") as tmp:
        path = Path(fmu_path) if fmu_path else build_fmu("PlantPanda", "plant.block:PandaPlant",
                                                         {}, Path(tmp))
        unz = extract(str(path), unzipdir=str(Path(tmp) / "unz"))
        s, fin, fout = _open_fmu(path, unz, "bench")
        s2, _, _ = _open_fmu(path, unz, "bench_prealloc")
        assert fin == in_vr and fout == out_vr  # same value references in-process and in the FMU

        # preallocated ctypes arrays for the second instance
        n_in, n_out = len(fin), len(fout)
        c_in_vr = (fmi2ValueReference * n_in)(*fin)
        c_in = (fmi2Real * n_in)(*tau)
        c_out_vr = (fmi2ValueReference * n_out)(*fout)
        c_out = (fmi2Real * n_out)()
        comp2 = s2.component
        set2, step2, get2 = s2.fmi2SetReal, s2.fmi2DoStep, s2.fmi2GetReal

        from cosim.components import FMUComponent
        from cosim.fmi.runtime import call_module

        c3 = FMUComponent("bench_master", path)
        c3.setup(0.0, None)
        c3.enter_initialization()
        _set_params(c3.set_string, c3.set_integer, c3.set_real,
                    {n: v.vr for n, v in c3.variables.items()})
        c3.exit_initialization()
        p_in, p_out = c3.real_port(fin), c3.real_port(fout)

        def block_set(t):
            b.set_real(in_vr, tau)

        def block_step(t):
            b.do_step(t, H)

        def block_get(t):
            return b.get_real(out_vr)

        def fmu_set(t):
            s.setReal(fin, tau)

        def fmu_step(t):
            s.doStep(t, H)

        def fmu_get(t):
            return s.getReal(fout)

        def pre_set(t):
            set2(comp2, c_in_vr, n_in, c_in)

        def pre_step(t):
            step2(comp2, t, H, 1)

        def pre_get(t):
            get2(comp2, c_out_vr, n_out, c_out)
            return c_out

        def master_set(t):
            c3.write(p_in, tau)

        def master_step(t):
            c3.do_step(t, H)

        def master_get(t):
            return c3.read(p_out)

        runners = {"block": (block_set, block_step, block_get),
                   "fmu": (fmu_set, fmu_step, fmu_get),
                   "fmu_prealloc": (pre_set, pre_step, pre_get),
                   "fmu_master": (master_set, master_step, master_get)}
        best = {k: [math.inf] * 3 for k in runners}
        best_cpu = {k: math.inf for k in runners}
        pc, cpu = time.perf_counter, time.process_time
        per = max(1, steps // rounds)
        k = 0
        for r in range(rounds + 1):  # round 0 is the warm-up
            n = 50 if r == 0 else per
            acc = {key: [0.0, 0.0, 0.0] for key in runners}
            acc_cpu = {key: 0.0 for key in runners}
            for _ in range(n):
                t = k * H
                outs = []
                for key, (fs, fd, fg) in runners.items():
                    c0 = cpu()
                    t0 = pc()
                    fs(t)
                    t1 = pc()
                    fd(t)
                    t2 = pc()
                    outs.append(list(fg(t)))
                    t3 = pc()
                    c1 = cpu()
                    a = acc[key]
                    a[0] += t1 - t0
                    a[1] += t2 - t1
                    a[2] += t3 - t2
                    acc_cpu[key] += c1 - c0
                if not all(o == outs[0] for o in outs):
                    raise RuntimeError(f"FMU and in-process plant disagree at t = {t}")
                k += 1
            if r > 0:
                for key in runners:
                    best[key] = [min(x, y / n * 1e6) for x, y in zip(best[key], acc[key])]
                    best_cpu[key] = min(best_cpu[key], acc_cpu[key] / n * 1e6)
        for inst in (s, s2):
            inst.terminate()
            inst.freeInstance()
        c3.terminate()

    # -- the bare Exudyn step of the same system (no plant Python around it) -------------------
    advance = b.solver.advance
    ex = math.inf
    for r in range(rounds):
        t0 = pc()
        for _ in range(per):
            advance(k * H, H)
            k += 1
        ex = min(ex, (pc() - t0) / per * 1e6)

    tot = {key: sum(v) for key, v in best.items()}
    return {"variant": "panda", "environment": PARAMS["tissue.environment"],
            "communication_step_s": H, "steps": per * rounds, "substeps": b.substeps,
            "n_inputs": n_in, "n_outputs": n_out,
            "exudyn_solvesteps_us": ex,
            "us_per_step": tot, "set_step_get_us": best, "cpu_us_per_step": best_cpu,
            "fmu_shell_us": tot["fmu"] - tot["block"],
            "fmu_overhead_ratio": (tot["fmu"] - tot["block"]) / tot["block"],
            "fmu_prealloc_overhead_ratio": (tot["fmu_prealloc"] - tot["block"]) / tot["block"],
            "fmu_master_overhead_ratio": (tot["fmu_master"] - tot["block"]) / tot["block"],
            "master_calls": "C (cosim_fmi2_call)" if call_module() is not None else "ctypes",
            "fmu_overhead_ratio_cpu": (best_cpu["fmu"] - best_cpu["block"]) / best_cpu["block"]}


def _runtime_row(steps: int) -> str:
    """The plant FMU's row under pythonfmu's own binary (``COSIM_FMU_RUNTIME=pythonfmu``), measured
    in a fresh process: the runtime is chosen when the FMU is built and loaded."""
    import os
    import subprocess

    p = subprocess.run([sys.executable, "-m", "benchmarks.plant", str(steps), "--fmu-row"],
                       capture_output=True, text=True, timeout=1800,
                       env={**os.environ, "COSIM_FMU_RUNTIME": "pythonfmu"})
    rows = [ln for ln in p.stdout.splitlines() if ln.startswith("  plant FMU")]
    return rows[-1] if p.returncode == 0 and rows else f"  (pythonfmu's runtime not measured: {p.stderr.strip()[-200:]})"


def main(argv=None) -> int:
    import os

    argv = sys.argv[1:] if argv is None else argv
    steps = int(argv[0]) if argv and argv[0].isdigit() else 2000
    r = bench_plant(steps)
    ours = "pythonfmu's" if os.environ.get("COSIM_FMU_RUNTIME") == "pythonfmu" else "the project's"
    if "--fmu-row" in argv:      # the other runtime's row, for the parent's table
        print(f"  plant FMU, {ours + ' runtime':22s}   {r['us_per_step']['fmu']:8.1f} us/step")
        return 0
    print(f"plant bench: Panda, tissue.environment={r['environment']}, 1 ms communication step, "
          f"{r['steps']} steps (best of 5 rounds), plant.substeps={r['substeps']}")
    print(f"  Exudyn step alone                {r['exudyn_solvesteps_us']:8.1f} us/step")
    labels = {"block": "plant block in-process",
              "fmu": "plant FMU, fmpy FMU2Slave",
              "fmu_prealloc": "plant FMU, preallocated arrays",
              "fmu_master": "plant FMU, the master's calls"}
    for key, label in labels.items():
        st, tot = r["set_step_get_us"][key], r["us_per_step"][key]
        print(f"  {label:32s} {tot:8.1f} us/step  (set {r['n_inputs']} {st[0]:.1f}, "
              f"step {st[1]:.1f}, get {r['n_outputs']} {st[2]:.1f}; CPU "
              f"{r['cpu_us_per_step'][key]:.1f})")
    print(f"both FMU runtimes, fmpy FMU2Slave (this process: {ours}):")
    print(f"  plant FMU, {ours + ' runtime':22s}   {r['us_per_step']['fmu']:8.1f} us/step")
    if os.environ.get("COSIM_FMU_RUNTIME") != "pythonfmu":
        print(_runtime_row(steps))
    print(f"  FMU shell cost (fmpy loop)       {r['fmu_shell_us']:8.1f} us/step")
    print(f"  ratio (FMU - block) / block: fmpy FMU2Slave {100 * r['fmu_overhead_ratio']:.1f} % "
          f"(CPU time {100 * r['fmu_overhead_ratio_cpu']:.1f} %), preallocated "
          f"{100 * r['fmu_prealloc_overhead_ratio']:.1f} %, the master's calls "
          f"({r['master_calls']}) {100 * r['fmu_master_overhead_ratio']:.1f} %  (goal < 10 %)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
