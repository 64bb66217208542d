"""``cosim sweep SCENARIO --grid NAME=v1,v2 ...``: parameter sweeps on local workers or Dask (see :mod:`cosim.sweeps`)."""
from __future__ import annotations

import os
from pathlib import Path
from typing import List, Optional

import typer

from cosim.errors import InputError


def register(app: typer.Typer) -> None:
    @app.command("sweep")
    def sweep(scenario: str = typer.Argument(..., help="scenario name or YAML path"),
              grid: Optional[List[str]] = typer.Option(None, "--grid",
                                                       help="NAME=v1,v2,... (dotted --set key); with "
                                                            "--samples NAME=low:high"),
              samples: Optional[int] = typer.Option(None, "--samples", help="Monte-Carlo: number of runs"),
              seed: int = typer.Option(0, "--seed", help="Monte-Carlo seed"),
              scheduler: Optional[str] = typer.Option(None, "--scheduler",
                                                      help="address of an existing Dask scheduler"),
              workers: int = typer.Option(2, "--workers", help="worker processes"),
              backend: str = typer.Option("pool", "--backend",
                                          help="pool: long-lived local workers; dask: each run a fresh "
                                               "subprocess on Dask (implied by --scheduler)"),
              out: Optional[Path] = typer.Option(None, "--out", help="sweep folder (default sweeps/<name>)"),
              stop_time: Optional[float] = typer.Option(None, "--stop-time", help="stop time of every run (s)"),
              set_: Optional[List[str]] = typer.Option(None, "--set", help="fixed override key=value"),
              report: bool = typer.Option(False, "--run-report",
                                          help="each run through `cosim run` (writes its report.html; slower)"),
              timeout: Optional[float] = typer.Option(None, "--timeout", help="per-run timeout (s)"),
              throughput: bool = typer.Option(False, "--throughput",
                                              help="time the sweep with 1 and with 2 workers instead (on --backend)"),
              repeat: int = typer.Option(2, "--repeat",
                                         help="throughput: alternating passes per worker count; the best is kept"),
              quiet: bool = typer.Option(False, "--quiet", "-q")):
        """Grid or Monte-Carlo sweep: runs/<id>/, sweep.json, sweep.parquet, sweep.html (resumable)."""
        from cosim import sweeps as S
        from cosim.scenario.schema import load_scenario

        specs = list(grid or [])
        S.parse_grid(specs, ranges=samples is not None)      # bad spec -> exit 2 naming it
        if stop_time is not None and not stop_time > 0:
            raise InputError(f"--stop-time: must be positive, got {stop_time!r}")
        if workers < 1:
            raise InputError(f"--workers: must be >= 1, got {workers}")
        if backend not in S.BACKENDS:
            raise InputError(f"--backend: expected one of {', '.join(S.BACKENDS)}, got {backend!r}")
        if throughput:
            if repeat < 1:
                raise InputError(f"--repeat: must be >= 1, got {repeat}")
            r = S.throughput(scenario, specs, samples=samples, seed=seed, stop_time=stop_time,
                             sets=list(set_ or []), out=out, repeat=repeat, backend=backend)
            n = next(iter(r["workers"].values()))["runs"]
            how = ("long-lived local workers (cosim.pool), worker start and warm-up excluded"
                   if backend == "pool" else
                   "each run a fresh subprocess, LocalCluster(processes=True, threads_per_worker=1), "
                   "cluster start excluded")
            typer.echo(f"sweep throughput: {scenario}, {n} runs per sweep, {how}, "
                       f"best of {r['repeat']} alternating passes; 1-min load average "
                       f"{r['load'][0]:.2f} before, {r['load'][1]:.2f} after ({os.cpu_count()} cores)")
            for w, v in r["workers"].items():
                sim = "" if v["sim_s"] is None else f"; median run simulation {v['sim_s']:.3f} s"
                typer.echo(f"  {w} worker{'s' if w > 1 else ' '}  {v['runs_per_s']:7.3f} runs/s  "
                           f"{v['runs_per_s'] / w:7.3f} per worker  "
                           f"({v['runs']} runs in {v['wall_s']:.2f} s; {v['by_status']}{sim})")
            if "sim_s" in r:
                one = next(iter(r["workers"].values()))
                typer.echo(f"one run's simulation {r['sim_s']:.3f} s (median wall_time_s, 1 worker): "
                           f"1 / simulation = {1 / r['sim_s']:.3f} runs/s")
                if backend == "pool":
                    x = one["per_worker"]
                    typer.echo(f"runs/s per worker / (1 / simulation)  {x:5.2f}   goal >= "
                               f"{S.GOAL_PER_WORKER:.2f}  {'OK' if x >= S.GOAL_PER_WORKER else 'MISS'}")
            if "ratio" in r:
                x = r["ratio"]
                goal = S.GOAL_TWO_WORKERS if backend == "pool" else S.GOAL_TWO_WORKERS_DASK
                typer.echo(f"ratio 2 workers / 1 worker  {x:5.2f}   goal >= {goal}  "
                           f"{'OK' if x >= goal else 'MISS'}")
            return
        if out is None:
            from cosim.results.out_folder import default_out
            sc0 = load_scenario(scenario)
            out = default_out(sc0.name or "sweep", "sweeps", source=str(sc0.path or scenario))

        def prog(rec):
            if not quiet:
                extra = "" if rec["status"] == "ok" else f"  {rec['error']}"
                typer.echo(f"  {rec['id']}  {rec['status']:<9} "
                           f"{' '.join(f'{k}={v}' for k, v in rec['set'].items())}{extra}")

        r = S.run_sweep(scenario, specs, out=out, samples=samples, seed=seed, scheduler=scheduler,
                        workers=workers, stop_time=stop_time, sets=list(set_ or []), report=report,
                        timeout=timeout, progress=prog, backend=backend)
        st = ", ".join(f"{v} {k}" for k, v in r["by_status"].items())
        typer.echo(f"{out}: {r['runs']} runs ({r['executed']} executed, {r['skipped']} skipped as complete): "
                   f"{st}; {r['parquet']}, {r['html']}")
