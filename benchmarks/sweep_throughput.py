"""``cosim bench-sweep SCENARIO --grid ...``: sweep throughput against the worker count.

The same sweep runs with one and with two workers (fresh folders; cluster or worker start, with the
workers' warm-up, excluded), best of ``--repeat`` alternating passes, and the runs per second per
worker are set against one run's own simulation time (docs/design.md, How performance is measured).
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any, List, Optional, Sequence

import typer

from cosim.errors import InputError
from cosim.paths import ROOT
from cosim.sweeps import make_runs, parse_grid, run_sweep
from cosim.sweeps.backends import BACKENDS, check_options, pool_env, warm_request
from cosim.sweeps.pool import WorkerPool
from cosim.sweeps.run import resolve_scenario

__all__ = ["throughput", "print_throughput", "register"]


#: goals of ``cosim bench-sweep`` on the pool: runs/s per worker against one run's
#: simulation (1 / its ``wall_time_s``), and two workers against one
GOAL_PER_WORKER = 0.8
GOAL_TWO_WORKERS = 1.9
GOAL_TWO_WORKERS_DASK = 1.7


def _sim_times(folder: Path) -> list[float]:
    import pyarrow.parquet as pq

    t = pq.read_table(folder / "sweep.parquet")
    if "wall_time_s" not in t.column_names:
        return []
    return [float(v) for v in t.column("wall_time_s").to_pylist() if isinstance(v, (int, float))]


def throughput(scenario: str, grid: Sequence[str], *, workers: Sequence[int] = (1, 2),
               samples: int | None = None, seed: int = 0, stop_time: float | None = None,
               sets: Sequence[str] = (), out: Path | str | None = None, repeat: int = 1,
               backend: str = "pool") -> dict:
    """Runs/s of the same sweep with each worker count (fresh folders; cluster or worker start,
    with the workers' warm-up, excluded).

    ``repeat`` > 1 alternates the worker counts (1, 2, 1, 2, ...) and keeps each count's fastest
    pass: on a shared machine a single pass per count measures the neighbours as much as the sweep.
    Each pass records its runs' median simulation wall time (``wall_time_s``, the master's loop):
    ``sim_s`` of a count is that of its fastest pass, ``per_worker`` its runs/s per worker times
    ``sim_s`` of one worker (1.0: no cost beyond the simulations). ``load`` is the 1-minute load
    average before and after. ``cores`` is the ratio the cores alone allowed (the worker counts'
    ratio times one worker's ``sim_s`` over the other's: a host that slows each run when two
    run lowers it) and ``pool_share`` the measured ratio over it (1.0: the sweep itself loses
    nothing).
    """
    import statistics
    import tempfile

    if backend not in BACKENDS:
        raise InputError(f"--backend: expected one of {', '.join(BACKENDS)}, got {backend!r}")
    res: dict[str, Any] = {"workers": {}, "repeat": max(1, int(repeat)), "passes": [],
                           "backend": backend, "load": [os.getloadavg()[0]]}
    base = Path(out) if out is not None else Path(tempfile.mkdtemp(prefix="cosim_sweep_tp_"))
    scen = resolve_scenario(scenario)
    first = make_runs(parse_grid(grid, ranges=samples is not None), samples, seed)[0]
    warm_sets = ([f"{k}={v}" for k, v in first["set"].items()] + list(sets)
                 + ([f"experiment.stop_time={stop_time!r}"] if stop_time is not None else []))
    for r in range(res["repeat"]):
        for w in workers:
            folder = base / f"workers-{w}" / f"pass-{r + 1}"
            kw = dict(samples=samples, seed=seed, stop_time=stop_time, sets=sets, html=False)
            if backend == "dask":
                from dask.distributed import Client, LocalCluster

                cluster = LocalCluster(processes=True, n_workers=w, threads_per_worker=1,
                                       dashboard_address=":0", silence_logs=40)
                client = Client(cluster)
                try:
                    client.wait_for_workers(w)
                    s = run_sweep(scen, grid, out=folder, client=client, **kw)
                finally:
                    client.close()
                    cluster.close()
            else:

                with WorkerPool(w, cwd=str(ROOT), env=pool_env(),
                                warm=warm_request(scen, warm_sets)) as pool:
                    s = run_sweep(scen, grid, out=folder, pool=pool, **kw)
            sims = _sim_times(folder)
            rec = {"runs": s["executed"], "wall_s": s["wall_s"],
                   "runs_per_s": s["executed"] / s["wall_s"] if s["wall_s"] > 0 else None,
                   "by_status": s["by_status"],
                   "sim_s": statistics.median(sims) if sims else None}
            res["passes"].append({"workers": w, **rec})
            old = res["workers"].get(w)
            if old is None or (rec["runs_per_s"] or 0.0) > (old["runs_per_s"] or 0.0):
                res["workers"][w] = rec
    res["load"].append(os.getloadavg()[0])
    ws = list(res["workers"])
    one = res["workers"][ws[0]]
    if len(ws) >= 2 and one["runs_per_s"]:
        res["ratio"] = res["workers"][ws[-1]]["runs_per_s"] / one["runs_per_s"]
    if one["runs_per_s"] and one["sim_s"]:
        res["sim_s"] = one["sim_s"]
        for w, v in res["workers"].items():
            v["per_worker"] = v["runs_per_s"] / w * one["sim_s"]
        last = res["workers"][ws[-1]]
        if "ratio" in res and last["sim_s"]:
            # what the cores gave: w workers whose runs each simulate as fast as one worker's
            # reach w; a host that slows the runs themselves lowers that, not the sweep
            res["cores"] = ws[-1] / ws[0] * one["sim_s"] / last["sim_s"]
            res["pool_share"] = res["ratio"] / res["cores"]
    res["out"] = str(base)
    return res


def print_throughput(r: dict, scenario: str, backend: str, echo=typer.echo) -> None:
    """The lines ``cosim bench-sweep`` prints for :func:`throughput`'s result ``r``."""
    n = next(iter(r["workers"].values()))["runs"]
    how = ("long-lived local workers (cosim.sweeps.pool), worker start and warm-up excluded"
           if backend == "pool" else
           "each run a fresh subprocess, LocalCluster(processes=True, threads_per_worker=1), "
           "cluster start excluded")
    echo(f"sweep throughput: {scenario}, {n} runs per sweep, {how}, "
         f"best of {r['repeat']} alternating passes; 1-min load average "
         f"{r['load'][0]:.2f} before, {r['load'][1]:.2f} after ({os.cpu_count()} cores)")
    for w, v in r["workers"].items():
        sim = "" if v["sim_s"] is None else f"; median run simulation {v['sim_s']:.3f} s"
        echo(f"  {w} worker{'s' if w > 1 else ' '}  {v['runs_per_s']:7.3f} runs/s  "
             f"{v['runs_per_s'] / w:7.3f} per worker  "
             f"({v['runs']} runs in {v['wall_s']:.2f} s; {v['by_status']}{sim})")
    if "sim_s" in r:
        one = next(iter(r["workers"].values()))
        echo(f"one run's simulation {r['sim_s']:.3f} s (median wall_time_s, 1 worker): "
             f"1 / simulation = {1 / r['sim_s']:.3f} runs/s")
        if backend == "pool":
            x = one["per_worker"]
            echo(f"runs/s per worker / (1 / simulation)  {x:5.2f}   goal >= "
                       f"{GOAL_PER_WORKER:.2f}  {'OK' if x >= GOAL_PER_WORKER else 'MISS'}")
    if "ratio" in r:
        x = r["ratio"]
        goal = GOAL_TWO_WORKERS if backend == "pool" else GOAL_TWO_WORKERS_DASK
        echo(f"ratio 2 workers / 1 worker  {x:5.2f}   goal >= {goal}  "
             f"{'OK' if x >= goal else 'MISS'}")
    if "cores" in r:
        ws = list(r["workers"])
        echo(f"  the runs' own simulation: {r['workers'][ws[-1]]['sim_s']:.3f} s with {ws[-1]} workers, "
             f"{r['sim_s']:.3f} s with {ws[0]}: the cores allowed {r['cores']:.2f}, and the "
             f"sweep reached {r['pool_share']:.2f} of that")


def register(app: typer.Typer) -> None:
    @app.command("bench-sweep")
    def bench_sweep(scenario: str = typer.Argument(..., help="scenario name or YAML path"),
                    grid: Optional[List[str]] = typer.Option(None, "--grid",
                                                             help="NAME=v1,v2,... (dotted --set key); "
                                                                  "with --samples NAME=low:high"),
                    samples: Optional[int] = typer.Option(None, "--samples", help="Monte-Carlo: number of runs"),
                    seed: int = typer.Option(0, "--seed", help="Monte-Carlo seed"),
                    backend: str = typer.Option("pool", "--backend",
                                                help="pool: long-lived local workers; dask: each run a "
                                                     "fresh subprocess on a LocalCluster"),
                    out: Optional[Path] = typer.Option(None, "--out", help="folder of the passes"),
                    stop_time: Optional[float] = typer.Option(None, "--stop-time", help="stop time of every run (s)"),
                    set_: Optional[List[str]] = typer.Option(None, "--set", help="fixed override key=value"),
                    repeat: int = typer.Option(2, "--repeat",
                                               help="alternating passes per worker count; the best is kept")):
        """Sweep throughput: the same sweep with 1 and with 2 workers, runs/s and their ratios."""
        specs = check_options(grid, samples, stop_time, backend)      # bad input -> exit 2 naming it
        if repeat < 1:
            raise InputError(f"--repeat: must be >= 1, got {repeat}")
        r = throughput(scenario, specs, samples=samples, seed=seed, stop_time=stop_time,
                       sets=list(set_ or []), out=out, repeat=repeat, backend=backend)
        print_throughput(r, scenario, backend)
