"""``cosim bench [SCENARIO]``: co-sim vs monolithic vs plant alone, realtime factor, master
overhead, optional profile and long-run memory check (ratios from one process).

The command is registered through the ``cosim.commands`` entry point (``pyproject.toml``); it
prints what the benchmark modules of this package measure, each ratio beside its goal
(:mod:`benchmarks.goals`).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import List, Optional

import typer

from cosim.errors import InputError

from benchmarks.host import LOOP_ADDITIONS
from benchmarks.goals import (GOAL_DIRECT_RATIO, GOAL_FLOOR_RATIO, GOAL_LIBCOSIM_RATIO, GOAL_MAIN_JOB_RTF,
                              GOAL_MONOLITHIC_RATIO, GOAL_OUTSIDE_SOLVE_RATIO, GOAL_REALTIME_FACTOR)


def _ok(flag: bool) -> str:
    return "OK" if flag else "MISS"


def cf_note(r: dict) -> str:
    return ("built for this bench in a temporary folder" if r.get("fmu_built_for_bench")
            else r.get("fmu_path") or "")


def _print_bench(r: dict, echo) -> None:
    """The report of :func:`benchmarks.scenario.bench_scenario`'s result ``r``, line by line."""
    h = r["step_size_s"]
    cs = r["cosim"]
    echo(f"bench: {r['scenario']}, {h * 1e3:g} ms communication step, {cs['sim_s']:g} s simulated "
         f"({cs['steps']} steps), {r['master']}, best of {r['repeat']} (variants interleaved, one process)")
    loop = r.get("host_loop_s")
    if loop:
        echo(f"  host: a pure-Python loop of {LOOP_ADDITIONS:,} additions took {loop[0]:.2f} s before the "
             f"timings and {loop[1]:.2f} s after (longer on a busier host; docs/design.md, How "
             f"performance is measured)")
    if r.get("error"):
        echo(f"  note: the scenario fails part-way ({r['error']}); every variant is timed up to "
             f"t = {r['truncated_to_s']:g} s")
    src = ", ".join(f"{n}={k}" for n, k in cs["sources"].items())
    echo(f"  co-sim (master; {src:<32})  {cs['wall_s']:9.4f} s  {r['cosim_us_per_step']:9.1f} us/step")
    if "cosim_fmu" in r:
        cf = r["cosim_fmu"]
        src = ", ".join(f"{n}={k}" for n, k in cf["sources"].items())
        echo(f"  co-sim (master; {src:<32})  {cf['wall_s']:9.4f} s  "
             f"{cf['wall_s'] / cf['steps'] * 1e6:9.1f} us/step  (plant FMU {cf_note(r)})")
    else:
        echo(f"  co-sim with the plant FMU: skipped (component {r['plant']!r} declares no built FMU; "
             f"`cosim build` makes it, or pass --fmu to build one for the bench)")
    if "cosim_all_fmu" in r:
        ca = r["cosim_all_fmu"]
        src = ", ".join(f"{n}={k}" for n, k in ca["sources"].items())
        echo(f"  co-sim (master; {src:<32})  {ca['wall_s']:9.4f} s  "
             f"{ca['wall_s'] / ca['steps'] * 1e6:9.1f} us/step  (every component as its FMU: the main job"
             f"{'; built for this bench' if r.get('fmus_built_for_bench') else ''})")
    if "monolithic" in r:
        label = ("monolithic (one Exudyn SolveDynamic, controller in PreStepUserFunction)"
                 if r["monolithic_kind"] == "exudyn" else "monolithic (direct loop over the blocks, no master)")
        mo = r["monolithic"]
        echo(f"  {label:<50}  {mo['wall_s']:9.4f} s  {r['monolithic_us_per_step']:9.1f} us/step")
    else:
        echo(f"  monolithic: not available ({r.get('monolithic_error')})")
    if "monolithic_plant" in r:
        mp = r["monolithic_plant"]
        echo(f"  {'plant in one Exudyn solve (held inputs, no ctrl)':<50}  {mp['wall_s']:9.4f} s  "
             f"{mp['wall_s'] / mp['steps'] * 1e6:9.1f} us/step")
    if "direct" in r:
        echo(f"  {'hand-written loop (same blocks, no master)':<50}  {r['direct']['wall_s']:9.4f} s  "
             f"{r['direct_us_per_step']:9.1f} us/step")
    pa = r[f"alone:{r['plant']}"]
    echo(f"  {r['plant'] + ' alone (recorded inputs, no master)':<50}  {pa['wall_s']:9.4f} s  "
         f"{r['plant_alone_us_per_step']:9.1f} us/step")
    if "solvesteps_us_per_step" in r:
        echo(f"  {'Exudyn step alone (the solver advancing, floor)':<50}  {r['solvesteps_wall_s']:9.4f} s  "
             f"{r['solvesteps_us_per_step']:9.1f} us/step (best of its replays)")
    if "in_run_solvesteps_us_per_step" in r:
        fr = r["floor_in_run"]
        echo(f"  {'Exudyn step inside the main job (timed run)':<50}  {fr['wall_s']:9.4f} s  "
             f"{r['in_run_solvesteps_us_per_step']:9.1f} us/step (the same physics among the rest)")
    for n in r["components"]:
        if n == r["plant"]:
            continue
        a = r[f"alone:{n}"]
        echo(f"  {n + ' alone (recorded inputs, no master)':<50}  {a['wall_s']:9.4f} s  "
             f"{a['wall_s'] / max(cs['steps'], 1) * 1e6:9.1f} us/step "
             f"({r['component_us_per_own_step'][n]:.1f} us per own step, {a['steps']} steps)")
    if "ratio_cosim_monolithic" in r:
        x = r["ratio_cosim_monolithic"]
        echo(f"ratio co-sim / monolithic        {x:7.3f}   goal <= {GOAL_MONOLITHIC_RATIO:g}  "
             f"{_ok(x <= GOAL_MONOLITHIC_RATIO)}")
    else:
        echo("ratio co-sim / monolithic        n/a")
    if "ratio_cosim_direct" in r:
        x = r["ratio_cosim_direct"]
        echo(f"ratio co-sim / hand-written loop {x:7.3f}   goal <= {GOAL_DIRECT_RATIO:g}  "
             f"{_ok(x <= GOAL_DIRECT_RATIO)}  (the master's own cost)")
    echo(f"ratio co-sim / plant alone       {r['ratio_cosim_plant_alone']:7.3f}")
    if "ratio_cosim_solvesteps" in r:
        echo(f"ratio co-sim / Exudyn step      {r['ratio_cosim_solvesteps']:7.3f}")
    if "cosim_fmu" in r:
        if r.get("ratio_cosim_fmu_monolithic") is not None:
            x = r["ratio_cosim_fmu_monolithic"]
            echo(f"ratio co-sim(FMU) / monolithic   {x:7.3f}   goal <= {GOAL_MONOLITHIC_RATIO:g}  "
                 f"{_ok(x <= GOAL_MONOLITHIC_RATIO)}")
        echo(f"ratio co-sim(FMU) / plant alone  {r['ratio_cosim_fmu_plant_alone']:7.3f}")
    if r.get("ratio_cosim_all_fmu_monolithic") is not None:
        x = r["ratio_cosim_all_fmu_monolithic"]
        echo(f"ratio co-sim(all FMUs) / monolithic {x:7.3f}   goal <= {GOAL_MONOLITHIC_RATIO:g}  "
             f"{_ok(x <= GOAL_MONOLITHIC_RATIO)}")
    if r.get("ratio_cosim_all_fmu_solvesteps") is not None:
        x = r["ratio_cosim_all_fmu_solvesteps"]
        per = r.get("ratio_cosim_all_fmu_solvesteps_per_repeat") or []
        spread = f"; one repeat alone {min(per):.3f}-{max(per):.3f}" if len(per) > 1 else ""
        echo(f"ratio co-sim(all FMUs) / Exudyn step {x:7.3f}   goal <= {GOAL_FLOOR_RATIO:g}   "
             f"{_ok(x <= GOAL_FLOOR_RATIO)}  (the main job against the physics floor{spread})")
    if r.get("ratio_cosim_all_fmu_in_run_solvesteps") is not None:
        echo(f"ratio co-sim(all FMUs) / its own Exudyn steps {r['ratio_cosim_all_fmu_in_run_solvesteps']:7.3f}"
             f"   (the same run's physics: what the floor ratio is without the cache share)")
    if r.get("ratio_libcosim_cosim_all_fmu") is not None:
        x = r["ratio_libcosim_cosim_all_fmu"]
        echo(f"ratio libcosim / co-sim(all FMUs) {x:7.3f}   goal >= {GOAL_LIBCOSIM_RATIO:g}    "
             f"{_ok(x >= GOAL_LIBCOSIM_RATIO)}  (libcosim {r['libcosim_us_per_step']:.1f} us/step on the same "
             f"FMUs, the system exported as SSP)")
    elif r.get("libcosim_note"):
        echo(f"ratio libcosim / co-sim(all FMUs) n/a ({r['libcosim_note']})")
    rf = r["realtime_factor"]
    g = GOAL_REALTIME_FACTOR
    echo(f"realtime factor (sim s / wall s) {rf:7.2f}   goal >= {g:<4g}  {_ok(rf >= g)}")
    if "realtime_factor_fmu" in r:
        rf = r["realtime_factor_fmu"]
        echo(f"realtime factor (plant FMU)      {rf:7.2f}   goal >= {g:<4g}  {_ok(rf >= g)}")
    if "realtime_factor_all_fmu" in r:
        rf = r["realtime_factor_all_fmu"]
        g = GOAL_MAIN_JOB_RTF
        echo(f"realtime factor (all FMUs)       {rf:7.2f}   goal >= {g:<4g}  {_ok(rf >= g)}  (the main job)")
    pc = r.get("prediction_s") or {}
    if pc.get("cold") is not None:
        main = r.get("cosim_all_fmu") or cs
        echo(f"prediction before the run        {pc['cold']:7.3f} s first run of a configuration, "
             f"{pc['warm']:.3f} s later (one-off per run, fresh process; "
             f"{pc['warm'] / (main['wall_s'] + pc['warm']) * 100:.0f} % of this run's wall time when warm)")
    echo(f"master overhead (this scenario)  {r['master_overhead_us_per_step']:7.1f} us per communication "
         f"step, {r['master_overhead_us_per_component_step']:.1f} us per component step "
         f"(co-sim minus components alone)")
    _print_breakdown(r, echo)
    sp = r.get("split")
    if sp:
        parts = ", ".join(f"{n} {v:.1f} ({sp['do_step_us_per_call'][n]:.1f} per call)"
                          for n, v in sp["do_step_us_per_step"].items())
        ports = sum(sp["ports_us_per_step"].values())
        ncomp = len(sp["do_step_us_per_step"])
        echo(f"co-sim split (instrumented run, us/step): do_step {parts}; port read/write {ports:.1f}; "
             f"master's own {sp['master_own_us_per_step']:.1f}")
        echo(f"master overhead per step per component {sp['master_incl_ports_us_per_step'] / ncomp:7.1f} us "
             f"(co-sim minus time inside do_step, incl. port read/write, / {ncomp} components)")
    mo = r.get("trivial")
    if mo:
        v = mo.get("block")
        if v is not None:
            echo(f"master overhead (trivial blocks) {v['overhead_us_per_step_per_component']:7.1f} us per step "
                 f"per component (master {v['master_us_per_step']:.1f} vs direct loop "
                 f"{v['direct_us_per_step']:.1f} us/step, 2 benchmarks.trivial:Integrator blocks)")
        v = mo.get("fmu")
        if v is None and "fmu" in mo:
            echo("master overhead (trivial FMUs)   n/a (benchmarks.master missing)")
        elif v is not None:
            echo(f"master overhead (trivial FMUs)   {v['overhead_us_per_step_per_component']:7.1f} us per step "
                 f"per FMU above the {v.get('floor', 'ctypes')} floor, a Python loop (negative: the master's "
                 f"loop in C is faster; master {v['master_us_per_step']:.1f} vs floor "
                 f"{v['direct_us_per_step']:.1f} us/step for 2 FMUs; bare fmpy loop "
                 f"{v['fmpy_loop_us_per_step_per_fmu']:.1f} us/step/FMU; {v['source']})")


_SHARE_LABELS = {"exudyn_solve": "Exudyn SolveSteps", "restart": "restart (implicit: InitializeSolverInitialConditions)",
                 "exudyn_api": "Exudyn API (Get/SetSystemState, SetObjectParameter)",
                 "plant_glue": "plant glue (block step, hook, sensor, limits)",
                 "plant_kernels": "plant kernels (compiled)", "controller": "controller (block, its Python)",
                 "controller_kernels": "controller kernels (compiled)",
                 "master_fmi": "master and FMI (loop, ports, FMU shells)"}


def _print_breakdown(r: dict, echo) -> None:
    """The breakdown of one step (:func:`benchmarks.breakdown.time_breakdown`) and the compiled
    reference, if measured."""
    bd = r.get("breakdown")
    if bd:
        solve = bd["us_per_step"]["exudyn_solve"]
        echo(f"where one step goes ({r.get('breakdown_variant')}, instrumented run, best of {r.get('repeat')}: "
             f"{bd['wall_s'] / bd['steps'] * 1e6:.1f} us/step, of it {bd['timers_us_per_step']:.1f} the timers'):")
        for k, label in _SHARE_LABELS.items():
            v = bd["us_per_step"][k]
            echo(f"  {label:<56} {v:8.1f} us/step  {v / solve:6.2f} x SolveSteps")
        echo(f"ratio outside SolveSteps / SolveSteps: {bd['ratio_outside_solve']:.2f}   goal <= "
             f"{GOAL_OUTSIDE_SOLVE_RATIO:g}  {_ok(bd['ratio_outside_solve'] <= GOAL_OUTSIDE_SOLVE_RATIO)}")
        if "compiled_us_per_step" in bd:
            ceiling = bd["realtime_factor_ceiling"]
            echo(f"what no Python removes (Exudyn's calls and the compiled laws): {bd['compiled_us_per_step']:.1f} "
                 f"us/step; realtime factor at most {ceiling:.1f} with nothing else per step  goal >= "
                 f"{GOAL_MAIN_JOB_RTF:g}  {_ok(ceiling >= GOAL_MAIN_JOB_RTF)}")
    ref = r.get("compiled_reference")
    if ref:
        if "skipped" in ref:
            echo(f"compiled-dynamics reference: skipped ({ref['skipped']})")
        else:
            main = r.get("cosim_all_fmu") or r["cosim"]
            us = main["wall_s"] / max(main["steps"], 1) * 1e6
            echo(f"compiled-dynamics reference: pinocchio {ref['version']} forward dynamics (ABA) of the same "
                 f"Panda and probe from Python {ref['us_per_call']:.1f} us/call (gravity torques within "
                 f"{ref['gravity_max_abs_diff_Nm']:.1e} N m of the project's); the main job's step "
                 f"{us / ref['us_per_call']:.1f} x that"
                 + (f", Exudyn's SolveSteps {solve / ref['us_per_call']:.1f} x" if bd else ""))


def register(app: typer.Typer) -> None:
    @app.command("bench")
    def bench(scenario: str = typer.Argument("liver-scan", help="scenario name or YAML path"),
              stop_time: Optional[float] = typer.Option(None, "--stop-time",
                                                        help="simulated time (s; default 2, memory 600)"),
              step_size: Optional[float] = typer.Option(None, "--step-size",
                                                        help="communication step (s; default the scenario's)"),
              set_: Optional[List[str]] = typer.Option(None, "--set", help="override key=value (dotted)"),
              repeat: int = typer.Option(3, "--repeat", help="interleaved repeats; the best is kept"),
              fmu: Optional[bool] = typer.Option(None, "--fmu/--no-fmu",
                                                 help="also time the FMUs (default: if built; "
                                                      "with --memory: run every component as its FMU)"),
              trivial_steps: int = typer.Option(5000, "--trivial-steps",
                                                help="steps of the trivial-component overhead run (0 = skip)"),
              profile: bool = typer.Option(False, "--profile", help="cProfile the co-sim loop instead "
                                                                       "(with --fmu: every component as its FMU, the main job)"),
              top: int = typer.Option(15, "--top", help="profile: rows to print"),
              memory: bool = typer.Option(False, "--memory", help="long-run RSS check instead"),
              record_every: int = typer.Option(1000, "--record-every",
                                               help="memory: recorder keeps every n-th row"),
              json_out: Optional[Path] = typer.Option(None, "--json", help="also write the numbers here")):
        """Benchmark a scenario: co-sim vs monolithic vs plant alone, realtime factor, overhead."""
        from benchmarks.memory import memory_check
        from benchmarks.overhead import master_overhead
        from benchmarks.profiling import profile_cosim
        from benchmarks.scenario import bench_scenario
        from benchmarks.variants import default_scenario

        echo = typer.echo
        name, note = default_scenario(scenario)
        if note:
            echo(f"note: {note}")
        if repeat < 1:
            raise InputError(f"--repeat: must be >= 1, got {repeat}")
        ov = list(set_ or [])
        if memory:
            if record_every < 1:
                raise InputError(f"--record-every: must be >= 1, got {record_every}")
            T = 600.0 if stop_time is None else stop_time
            echo(f"memory: {name}, {T:g} s simulated, recorder keeps every {record_every}-th row; "
                 f"RSS from /proc/self/statm{'; every component as its FMU' if fmu else ''}")

            def prog(t, rss):
                print(f"  t={t:9.2f} s  RSS {rss / 2**20:8.1f} MB", file=sys.stderr, flush=True)

            r = memory_check(name, stop_time=T, step_size=step_size, overrides=ov,
                             record_every=record_every, fmu=bool(fmu),
                             progress=prog if sys.stderr.isatty() else None)
            if r.get("failed"):
                echo(f"  note: the run failed at t = {r['stop_time_s']:g} s ({r['failed']}); RSS up to there")
            echo(f"  {'sim t (s)':>10} {'steps':>9} {'wall (s)':>9} {'RSS (MB)':>9} {'rec rows':>9}")
            for s in r["samples"]:
                echo(f"  {s['t_s']:10.2f} {s['steps']:9d} {s['wall_s']:9.1f} {s['rss_MB']:9.1f} "
                     f"{s['recorder_rows']:9d}")
            echo(f"RSS growth after the first chunk: {r['rss_growth_MB']:+.1f} MB over "
                 f"{r['stop_time_s']:g} s simulated ({r['steps']} steps, {r['wall_s']:.1f} s wall); "
                 f"recorder rows x columns x 8 B {r['recorder_growth_expected_MB']:+.2f} MB "
                 f"({r['recorder_columns']} columns; preallocated in chunks of {r['chunk_rows']} rows: "
                 f"{r['recorder_chunks_allocated_MB']:+.2f} MB allocated); from t0: "
                 f"{r['rss_growth_total_MB']:+.1f} MB")
            rec = r["recorder_chunks_allocated_MB"]   # what the recorder actually allocated
            ok = r["rss_growth_MB"] - rec <= max(5.0, 0.02 * r["samples"][0]["rss_MB"])
            # a run that stopped early says nothing of the time it did not reach
            verdict = (f"INCOMPLETE (over {r['stop_time_s']:g} of {r['asked_time_s']:g} s)"
                       if r.get("failed") else _ok(ok))
            echo(f"non-recorder RSS growth {r['rss_growth_MB'] - rec:+.1f} MB: "
                 f"{'flat' if ok else 'GROWS'}   goal flat (<= max(5 MB, 2 % of the first sample))  "
                 f"{verdict} (recorder memory grows linearly with kept rows: "
                 f"{r['recorder_columns'] * 8} B per row)")
        elif profile:
            T = 2.0 if stop_time is None else stop_time
            r = profile_cosim(name, stop_time=T, step_size=step_size, overrides=ov, top=top,
                              use="fmu" if fmu else "block")
            echo(f"profile: {name}, co-sim loop ({'every component as its FMU' if fmu else 'in-process blocks'}), "
                 f"{r['steps']} steps, own time {r['total_s']:.3f} s "
                 f"under cProfile ({r['total_s'] / r['steps'] * 1e6:.1f} us/step, profiler inflated)")
            if r.get("failed"):
                echo(f"  note: the run failed after {r['steps']} steps ({r['failed']}); profiled up to there")
            echo("own time per code area (us/step):")
            for k, v in r["areas_us_per_step"].items():
                echo(f"  {k:<20} {v:9.1f}")
            echo(f"top {top} by own time:")
            for row in r["top"]:
                echo(f"  {row['us_per_step']:9.1f} us/step {row['calls']:9d} calls  {row['where']}")
        else:
            T = 2.0 if stop_time is None else stop_time
            r = bench_scenario(name, stop_time=T, step_size=step_size, overrides=ov, repeat=repeat,
                               fmu=fmu, progress=(lambda s: print(f"  .. {s}", file=sys.stderr, flush=True))
                               if sys.stderr.isatty() else None)
            r["repeat"] = repeat
            if trivial_steps > 0:
                r["trivial"] = master_overhead(trivial_steps)
            _print_bench(r, echo)
        if json_out is not None:
            json_out.parent.mkdir(parents=True, exist_ok=True)
            json_out.write_text(json.dumps(r, indent=1, default=str) + "\n")
