"""``cosim build``: build every FMU of the catalog (or the named ones) into ``fmus/``."""
from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from ..catalog import FMUS
from ..errors import InputError

DEFAULT_DIR = Path(__file__).resolve().parents[2] / "fmus"


def build_all(names: list[str] | None = None, out: Path = DEFAULT_DIR) -> list[Path]:
    from ..fmu_export import build_fmu

    names = names or list(FMUS)
    unknown = [n for n in names if n not in FMUS]
    if unknown:
        raise InputError(f"unknown FMU {unknown[0]!r}; known: {', '.join(FMUS)}")
    return [build_fmu(n, *FMUS[n], Path(out)) for n in names]


def register(app: typer.Typer) -> None:
    @app.command("build")
    def build(names: Optional[List[str]] = typer.Argument(None, help="FMU names (default: all)"),
              out: Path = typer.Option(DEFAULT_DIR, "--out", help="destination folder")):
        """Build the plant and controller FMUs (FMI 2.0 co-simulation) into fmus/."""
        from .. import fmu_runtime

        for p in build_all(names, out):
            typer.echo(str(p))
        lib = fmu_runtime.runtime_library()
        typer.echo(f"FMI runtime (linux64): cosim, {lib}" if lib is not None else
                   f"FMI runtime (linux64): pythonfmu's binary ({fmu_runtime.last_reason})")
        calls = fmu_runtime.call_module()   # compiled now rather than by the first run
        typer.echo(f"master's FMI calls: C, {calls.__file__}" if calls is not None else
                   f"master's FMI calls: ctypes ({fmu_runtime.last_reason})")
