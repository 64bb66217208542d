"""Co-simulation benchmark of one scenario: every variant timed side by side in one process run.

:func:`bench_scenario` times, for one scenario on its communication grid,

* **co-sim**: the master (:class:`cosim.master.Master`) stepping the scenario's components
  (in-process blocks; with the plant FMU, and with every component as its FMU - the main job's
  configuration - as well when the scenario declares them and they are built), recorder included,
  initialisation excluded (:mod:`benchmarks.variants`);
* **monolithic**: the same plant and controller in one Exudyn solve, no master, no FMU
  (:mod:`benchmarks.monolithic`; for other than Exudyn plants a direct loop over the blocks);
* **hand-written loop**: the same blocks stepped without the master (:mod:`benchmarks.overhead`);
* **components alone**: each component stepped alone on the inputs the co-simulation fed it, and
  the plant's bare Exudyn step of the same trajectory, the physics floor (:mod:`benchmarks.replay`);
* the stability prediction a run pays before its first step (:func:`prediction_cost`);
* where one step of the main job goes, Exudyn's solve against everything around it, and the
  compiled-dynamics reference (:mod:`benchmarks.breakdown`).

Repeats (``repeat``) interleave the variants and the minimum of each is kept; ratios therefore come
from one process, one after the other. The master's overhead is (co-sim - sum of components stepped
alone) per communication step and per component step.

Library code; ``cosim bench`` (:mod:`benchmarks.cli`) prints the results.
"""
from __future__ import annotations

import os
from typing import Any, Callable, Sequence

from cosim.errors import InputError

from benchmarks.breakdown import compiled_reference, time_breakdown
from benchmarks.host import python_loop_s
from benchmarks.libcosim import time_libcosim
from benchmarks.monolithic import time_monolithic
from benchmarks.overhead import time_cosim_split, time_direct_loop
from benchmarks.replay import capture_inputs, time_alone, time_in_run_floor
from benchmarks.variants import (bench_fmus, built_fmu, dual_source, load_variant, plant_name, time_cosim,
                                 use_overrides, variant_overrides)

__all__ = ["bench_scenario", "prediction_cost"]

#: what a fresh process runs to time the prediction (its stdout: the seconds)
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
    sc = load_variant(scenario, overrides, stop_time, step_size)
    pn = plant_name(sc)
    sc_block = load_variant(scenario, overrides, stop_time, step_size, use_overrides(sc, "block"))
    want_fmu = (pn in dual_source(sc) and built_fmu(sc, pn) is not None) if fmu is None else bool(fmu)
    if want_fmu and pn not in dual_source(sc):
        raise InputError(f"--fmu: component {pn!r} does not declare both a block and an FMU")
    # --fmu builds what is missing; by default only what `cosim build` made is timed
    fmu_paths, fmu_built = bench_fmus(sc, fmu is True, say) if want_fmu else ({}, [])
    fmu_path = fmu_paths.get(pn)
    fmu_over = {f"components.{n}.fmu": str(fmu_paths[n]) for n in fmu_built}
    # every dual-source component as its FMU: the main job's configuration (`--use fmu`)
    all_fmu = want_fmu and len(fmu_paths) > 1 and len(fmu_paths) == len(dual_source(sc))

    #: the main job's overrides, for libcosim's copy of it
    all_fmu_overrides = variant_overrides(overrides, stop_time, step_size,
                                          {**use_overrides(sc, "fmu", "fmu"), **fmu_over})

    def load_fmu_variants():
        a = (load_variant(scenario, overrides, stop_time, step_size, {**use_overrides(sc, "fmu"), **fmu_over})
             if want_fmu else None)
        b = (load_variant(scenario, overrides, stop_time, step_size,
                   {**use_overrides(sc, "fmu", "fmu"), **fmu_over}) if all_fmu else None)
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

    loop_before = python_loop_s()
    say("capture run (inputs for the plant-alone replay)")
    cap = capture_inputs(sc_block)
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
        sc = load_variant(scenario, overrides, stop_time, step_size)
        sc_block = load_variant(scenario, overrides, stop_time, step_size, use_overrides(sc, "block"))
        sc_fmu, sc_all = load_fmu_variants()
        cap = capture_inputs(sc_block)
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
        keep("cosim", time_cosim(sc_block))
        if sc_fmu is not None:
            say(f"repeat {rep + 1}: co-sim (plant FMU)")
            keep("cosim_fmu", time_cosim(sc_fmu))
        if sc_all is not None:
            say(f"repeat {rep + 1}: co-sim (all FMUs)")
            r = time_cosim(sc_all)
            main_job_runs.append(r["wall_s"])
            keep("cosim_all_fmu", r)
            say(f"repeat {rep + 1}: libcosim (the same FMUs)")
            lc = time_libcosim(scenario, all_fmu_overrides, r["steps"], sc.experiment.step_size)
            if "wall_s" in lc:
                keep("libcosim", lc)
            elif "libcosim" not in best:
                res["libcosim_note"] = lc.get("skipped") or lc.get("error")
            if exu_plant:
                say(f"repeat {rep + 1}: co-sim (all FMUs), its Exudyn steps timed")
                inrun = time_in_run_floor(sc_all)
                if inrun["steps"]:
                    keep("floor_in_run", inrun)
        say(f"repeat {rep + 1}: monolithic")
        try:
            keep("monolithic", time_monolithic(sc_block) if exu_plant else time_direct_loop(sc_block))
            if exu_plant:
                keep("monolithic_plant", time_monolithic(sc_block, with_controller=False))
                say(f"repeat {rep + 1}: hand-written loop")
                keep("direct", time_direct_loop(sc_block))
        except InputError as exc:
            res["monolithic_error"] = str(exc)
        for n in names:
            say(f"repeat {rep + 1}: {n} alone")
            r = time_alone(sc_block, n, cap)
            keep(f"alone:{n}", r)
            if n == pn and "solvesteps_wall_s" in r:   # the floor: the best of its own replays
                floor_replays.append(r["solvesteps_wall_s"])
                keep("floor", {"wall_s": r["solvesteps_wall_s"], "steps": r["steps"]})
    say("prediction before the run (fresh processes)")
    res["prediction_s"] = prediction_cost(sc)
    say("instrumented co-sim run (time split)")
    res["split"] = time_cosim_split(sc_block)
    if exu_plant:
        say("instrumented co-sim run (where one step goes)")
        res["breakdown"] = time_breakdown(sc_all if sc_all is not None else sc_block, repeat)
        res["breakdown_variant"] = "every component as its FMU" if sc_all is not None else "in-process blocks"
        say("compiled-dynamics reference")
        res["compiled_reference"] = compiled_reference()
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
        lc = best.get("libcosim")
        if lc is not None:
            res.pop("libcosim_note", None)
            res["libcosim_us_per_step"] = lc["wall_s"] / lc["steps"] * 1e6
            res["ratio_libcosim_cosim_all_fmu"] = res["libcosim_us_per_step"] / (ca["wall_s"] / ca["steps"] * 1e6)
    alone_sum = sum(best[f"alone:{n}"]["wall_s"] for n in names)
    comp_steps = sum(cs["component_steps"].values())
    res["components_alone_s"] = {n: best[f"alone:{n}"]["wall_s"] for n in names}
    res["component_us_per_own_step"] = {n: best[f"alone:{n}"]["wall_s"] / max(best[f"alone:{n}"]["steps"], 1) * 1e6
                                        for n in names}
    res["master_overhead_us_per_step"] = (cs["wall_s"] - alone_sum) / max(cs["steps"], 1) * 1e6
    res["master_overhead_us_per_component_step"] = (cs["wall_s"] - alone_sum) / max(comp_steps, 1) * 1e6
    res["host_loop_s"] = [loop_before, python_loop_s()]
    return res
