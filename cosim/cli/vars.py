"""``cosim vars DIR``: the recorded variables of a run with unit, type and description."""
from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer


def register(app: typer.Typer) -> None:
    @app.command("vars")
    def vars_(run_dir: Path = typer.Argument(..., help="run folder with results.parquet"),
              pattern: Optional[List[str]] = typer.Option(None, "--vars",
                                                          help="glob pattern(s) on names, e.g. 'plant.contact.*'")):
        """List a run's variables: name, unit, type, description (from results.parquet)."""
        from cosim.results.export import select, variables

        vs = variables(run_dir)
        keep = set(select([v.name for v in vs], pattern)) | ({"time"} if not pattern else set())
        rows = [(v.name, v.unit or "-", v.type, v.description) for v in vs if v.name in keep]
        w0 = max(len(r[0]) for r in rows + [("name",)])
        w1 = max(len(r[1]) for r in rows + [("", "unit")])
        typer.echo(f"{'name':<{w0}}  {'unit':<{w1}}  {'type':<7}  description")
        for r in rows:
            typer.echo(f"{r[0]:<{w0}}  {r[1]:<{w1}}  {r[2]:<7}  {r[3]}")
