"""``cosim sweep SCENARIO --grid NAME=v1,v2 ...``: parameter sweeps on local workers or Dask (see :mod:`cosim.sweeps`)."""
from __future__ import annotations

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
              quiet: bool = typer.Option(False, "--quiet", "-q")):
        """Grid or Monte-Carlo sweep: runs/<id>/, sweep.json, sweep.parquet, sweep.html (resumable)."""
        from cosim.scenario.schema import load_scenario
        from cosim.sweeps import parse_grid, run_sweep
        from cosim.sweeps.backends import BACKENDS

        specs = list(grid or [])
        parse_grid(specs, ranges=samples is not None)      # bad spec -> exit 2 naming it
        if stop_time is not None and not stop_time > 0:
            raise InputError(f"--stop-time: must be positive, got {stop_time!r}")
        if workers < 1:
            raise InputError(f"--workers: must be >= 1, got {workers}")
        if backend not in BACKENDS:
            raise InputError(f"--backend: expected one of {', '.join(BACKENDS)}, got {backend!r}")
        if out is None:
            from cosim.results.out_folder import default_out
            sc0 = load_scenario(scenario)
            out = default_out(sc0.name or "sweep", "sweeps", source=str(sc0.path or scenario))

        def prog(rec):
            if not quiet:
                extra = "" if rec["status"] == "ok" else f"  {rec['error']}"
                typer.echo(f"  {rec['id']}  {rec['status']:<9} "
                           f"{' '.join(f'{k}={v}' for k, v in rec['set'].items())}{extra}")

        r = run_sweep(scenario, specs, out=out, samples=samples, seed=seed, scheduler=scheduler,
                        workers=workers, stop_time=stop_time, sets=list(set_ or []), report=report,
                        timeout=timeout, progress=prog, backend=backend)
        st = ", ".join(f"{v} {k}" for k, v in r["by_status"].items())
        typer.echo(f"{out}: {r['runs']} runs ({r['executed']} executed, {r['skipped']} skipped as complete): "
                   f"{st}; {r['parquet']}, {r['html']}")
