"""``cosim export``: a run folder's results as CSV or MAT, or a scenario as an SSP archive.

* ``cosim export DIR --format csv|mat [--vars PATTERN] [--out FILE]``: DIR holds
  ``results.parquet`` (:mod:`cosim.results.export`); default ``DIR/results.csv`` or ``.mat``.
* ``cosim export SCENARIO --ssp OUT.ssp`` (or ``OUT.ssd``): the scenario's system as SSP 1.0
  (:mod:`cosim.interop.ssp_export`).

The target decides which: a folder with ``results.parquet`` is a run, anything else a scenario.
"""
from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from cosim.errors import InputError


def register(app: typer.Typer) -> None:
    @app.command("export")
    def export(target: str = typer.Argument(..., help="run folder (results) or scenario (with --ssp)"),
               fmt: Optional[str] = typer.Option(None, "--format", help="csv | mat (run folder)"),
               pattern: Optional[List[str]] = typer.Option(None, "--vars",
                                                           help="glob pattern(s) of variables to keep"),
               out: Optional[Path] = typer.Option(None, "--out", help="output file"),
               ssp: Optional[Path] = typer.Option(None, "--ssp", help="write the scenario as OUT.ssp or OUT.ssd"),
               set_: Optional[List[str]] = typer.Option(None, "--set", help="override key=value (scenario)")):
        """Export results (CSV in FMPy's layout, Dymola MAT) or a scenario as SSP (.ssp/.ssd)."""
        run_dir = Path(target)
        is_run = run_dir.is_dir() and (run_dir / "results.parquet").is_file()
        if ssp is not None:
            if is_run:
                raise InputError(f"{target}: a run folder; --ssp exports a scenario")
            if fmt is not None or pattern:
                raise InputError("--format/--vars are for run folders, not with --ssp")
            from cosim.interop.ssp_export import export_ssp

            for line in export_ssp(target, ssp, list(set_ or [])):
                typer.echo(line)
            return
        if not is_run:
            raise InputError(f"{target}: not a run folder with results.parquet "
                             f"(for a scenario give --ssp OUT.ssp)")
        if fmt not in ("csv", "mat"):
            raise InputError(f"--format: expected csv or mat, got {fmt!r}")
        from cosim.results.export import write_csv, write_mat

        dest = out if out is not None else run_dir / f"results.{fmt}"
        if fmt == "csv":
            for p in write_csv(run_dir, dest, pattern):
                typer.echo(str(p))
        else:
            typer.echo(str(write_mat(run_dir, dest, pattern)))
