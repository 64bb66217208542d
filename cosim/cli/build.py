"""``cosim build``: build every declared FMU (:mod:`cosim.fmi.catalog`) (or the named ones) into ``fmus/``."""
from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from cosim.fmi.catalog import fmus
from cosim.errors import InputError

DEFAULT_DIR = Path(__file__).resolve().parents[2] / "fmus"


def build_all(names: list[str] | None = None, out: Path = DEFAULT_DIR) -> list[Path]:
    from cosim.fmi.export import build_fmu

    catalog = fmus()
    names = names or list(catalog)
    unknown = [n for n in names if n not in catalog]
    if unknown:
        raise InputError(f"unknown FMU {unknown[0]!r}; known: {', '.join(catalog)}")
    return [build_fmu(n, *catalog[n], Path(out)) for n in names]


def warm_caches() -> tuple[list[str], list[str]]:
    """Initialise every named scenario's components once as blocks, so the C code their laws and
    kinematics generate is compiled into the cache now; otherwise the first ``cosim run`` of each
    compiles it (~2 s) inside its timed wall. Returns (warmed, failures as 'name: reason')."""
    from cosim.master import Master
    from cosim.scenario.schema import SCENARIO_DIR, load_scenario
    from cosim.system import build_system

    warmed, failed = [], []
    for path in sorted(SCENARIO_DIR.glob("*.yaml")):
        try:
            sc = load_scenario(path)
            system = build_system(sc, prefer="block")
            try:
                Master.from_scenario(sc, system).initialize()
            finally:
                system.terminate()
            warmed.append(path.stem)
        except Exception as exc:  # noqa: BLE001 - a cold cache is slower, not wrong
            failed.append(f"{path.stem}: {type(exc).__name__}: {exc}")
    return warmed, failed


def register(app: typer.Typer) -> None:
    @app.command("build")
    def build(names: Optional[List[str]] = typer.Argument(None, help="FMU names (default: all)"),
              out: Path = typer.Option(DEFAULT_DIR, "--out", help="destination folder"),
              warm: bool = typer.Option(True, "--warm/--no-warm",
                                        help="compile the named scenarios' generated C code now")):
        """Build the plant and controller FMUs (FMI 2.0 co-simulation) into fmus/."""
        import time

        from cosim.fmi import runtime as fmu_runtime

        for p in build_all(names, out):
            typer.echo(str(p))
        lib = fmu_runtime.runtime_library()
        typer.echo(f"FMI runtime (linux64): cosim, {lib}" if lib is not None else
                   f"FMI runtime (linux64): pythonfmu's binary ({fmu_runtime.last_reason})")
        calls = fmu_runtime.call_module()   # compiled now rather than by the first run
        typer.echo(f"master's FMI calls: C, {calls.__file__}" if calls is not None else
                   f"master's FMI calls: ctypes ({fmu_runtime.last_reason})")
        if warm:
            t0 = time.perf_counter()
            warmed, failed = warm_caches()
            typer.echo(f"compiled code cached for scenarios {', '.join(warmed) or '(none)'} "
                       f"({time.perf_counter() - t0:.1f} s)")
            for f in failed:
                typer.echo(f"warning: not warmed: {f}", err=True)
