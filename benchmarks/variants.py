"""The variants of one scenario the bench runs: the scenario loaded with the bench's overrides, each
dual-source component (a block and an FMU) switched to one or the other, the FMUs it needs, and the
master's timed loop over a variant.
"""
from __future__ import annotations

import gc
import tempfile
import time
from pathlib import Path
from typing import Any

from cosim.errors import InputError

__all__ = ["default_scenario", "load_variant", "variant_overrides", "plant_name", "built_fmu", "dual_source", "use_overrides",
           "bench_fmus", "build_master", "time_cosim"]

_now = time.perf_counter


def default_scenario(name: str = "liver-scan") -> tuple[str, str | None]:
    """``(scenario, note)``: the scenario if it resolves (an InputError names it otherwise)."""
    from cosim.scenario.schema import resolve_scenario_path

    resolve_scenario_path(name)
    return name, None


def load_variant(scenario, overrides, stop_time, step_size, extra: dict | None = None):
    """The scenario with the bench's ``--set`` overrides (a list of ``key=value`` or a dict), its
    stop time and step size (s; None: the scenario's) and the ``extra`` overrides of a variant."""
    from cosim.scenario.schema import load_scenario

    return load_scenario(scenario, variant_overrides(overrides, stop_time, step_size, extra))


def variant_overrides(overrides, stop_time, step_size, extra: dict | None = None) -> dict[str, Any]:
    """The overrides :func:`load_variant` applies, as one dict of dotted keys."""
    ov: dict[str, Any] = {}
    if isinstance(overrides, dict):
        ov.update(overrides)
    elif overrides:
        from cosim.scenario.overrides import parse_sets
        ov.update(parse_sets(overrides))
    if stop_time is not None:
        if not stop_time > 0:
            raise InputError(f"--stop-time: must be positive, got {stop_time!r}")
        ov["experiment.stop_time"] = stop_time
    if step_size is not None:
        if not step_size > 0:
            raise InputError(f"--step-size: must be positive, got {step_size!r}")
        ov["experiment.step_size"] = step_size
    ov.update(extra or {})
    return ov


def plant_name(sc) -> str:
    """The component the bench treats as the plant: ``plant``, else the first one."""
    comps = sc.system.components
    if "plant" in comps:
        return "plant"
    return next(iter(comps))


def built_fmu(sc, name) -> Path | None:
    """The FMU file component ``name`` declares, if it is built (None otherwise)."""
    from cosim.components import resolve_fmu_path

    spec = sc.system.components[name]
    if spec.fmu is None:
        return None
    p = resolve_fmu_path(spec.fmu, Path(sc.path).parent if sc.path else None)
    return p if p.is_file() else None


def dual_source(sc) -> list[str]:
    """Components that declare both a block and an FMU (the ones a variant can switch)."""
    return [n for n, spec in sc.system.components.items()
            if spec.fmu is not None and spec.block is not None]


def use_overrides(sc, plant_use: str, others: str = "block") -> dict:
    """--set overrides: the plant runs as ``plant_use``, every other dual-source component as ``others``."""
    pn = plant_name(sc)
    return {f"components.{n}.use": plant_use if n == pn else others for n in dual_source(sc)}


def bench_fmus(sc, build: bool, say) -> tuple[dict[str, Path], list[str]]:
    """The built FMU of each dual-source component; with ``build`` the missing ones are built
    into a temporary folder (as ``benchmarks.plant`` does). Returns (paths, names built here)."""
    paths: dict[str, Path] = {}
    built: list[str] = []
    tmp: Path | None = None
    for n in dual_source(sc):
        p = built_fmu(sc, n)
        if p is None and build:
            from cosim.fmi.catalog import fmus
            FMUS = fmus()
            from cosim.fmi.export import build_fmu

            block = sc.system.components[n].block
            model = next((k for k, (b, _) in FMUS.items() if b == block), None)
            if model is None:
                raise InputError(f"--fmu: {block!r} ({n}) is not a declared FMU (entry points cosim.fmus)")
            tmp = tmp or Path(tempfile.mkdtemp(prefix="cosim_bench_fmu_"))
            say(f"building {model}.fmu into {tmp}")
            p = build_fmu(model, block, FMUS[model][1], tmp)
            built.append(n)
        if p is not None:
            paths[n] = p
    return paths, built


def build_master(sc):
    """``(system, master)`` of a variant; the system is terminated if the master cannot be made."""
    from cosim.master import Master
    from cosim.system import build_system

    system = build_system(sc)
    try:
        m = Master.from_scenario(sc, system)
    except BaseException:
        system.terminate()
        raise
    return system, m


def timed_advance(m, after_init=None) -> tuple[float, int]:
    """Initialise master ``m`` (then call ``after_init``) and time its remaining fixed steps:
    ``(wall s, steps)``, initialisation excluded."""
    m.initialize()
    if after_init is not None:
        after_init()
    n = m.n_steps() - m.steps
    gc.collect()
    t0 = _now()
    m.advance(n)
    return _now() - t0, n


def time_cosim(sc) -> dict:
    """Time the master's fixed-step loop (initialisation excluded)."""
    system, m = build_master(sc)
    try:
        wall, n = timed_advance(m)
    finally:
        system.terminate()
    return {"wall_s": wall, "steps": n, "sim_s": m.t - m.t0,
            "component_steps": {p.name: p.steps for p in m.plans},
            "sources": {k: c.kind for k, c in system.components.items()}}
