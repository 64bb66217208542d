"""``cosim certify``: Monte-Carlo over a scenario's ``uncertainty:`` set on the sweep engine, the
Clopper-Pearson bound on the fraction of patients meeting every criterion, the worst case, the
sensitivity and, when asked, a falsification search (docs/design.md, Certification).

Folder ``<out>``: ``samples/`` (a sweep folder: ``sweep.json``, ``sweep.parquet``, ``runs/<id>``),
``falsify/`` (the same, the search's runs), ``certify.json`` (:func:`certify`'s answer) and
``certify.html`` (:mod:`cosim.certification.page`). A completed run is never run again (resume), and the
samples follow from ``seed`` alone (:mod:`cosim.certification.sampling`).
"""
from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any, Callable, Sequence

from cosim.atomic import write_json_atomic
from cosim.certification.bound import lower_bound, runs_needed
from cosim.certification.distributions import box, ppf, set_text
from cosim.certification.results import read_samples, replay_command, summarise
from cosim.certification.sampling import make_samples
from cosim.errors import InputError
from cosim.scenario.uncertainty import with_entries
from cosim.sweeps.grid import Param
from cosim.sweeps.run import execute_runs, resolve_scenario

__all__ = ["certify", "exit_code", "CLAIM_LEVELS"]

#: the levels whose run counts the terminal lists (all runs meeting every criterion)
CLAIM_LEVELS = (0.9, 0.95, 0.99)


def _check_keys(scen: str, extra: Sequence[str], dists: dict, seeds: Sequence[str]) -> None:
    """Every uncertain key is one a run can set, over its whole box: the scenario runs one step
    (loaded, its system built and initialised, the components checking their parameters) with
    every parameter at its box's low end, then its high end (seeds at 1). When one of the two
    does not, the key that makes it fail is found and named (InputError)."""
    import tempfile

    from cosim.runs.scenario import run_scenario
    from cosim.scenario.schema import load_scenario

    ex = load_scenario(scen, list(extra)).experiment

    def tries(vals: dict) -> InputError | None:
        with tempfile.TemporaryDirectory(prefix="cosim_certify_check_") as tmp:
            try:
                run_scenario(scen, [*extra, *(f"{k}={set_text(v)}" for k, v in vals.items())],
                             Path(tmp) / "run", stop_time=ex.start_time + ex.step_size,
                             write_report=False, criteria=False, prediction=False)
            except InputError as exc:
                return exc
        return None

    ends = []
    for side in (0.0, 1.0 - 1e-12):
        vals: dict[str, Any] = {k: (ppf(d, side) if d.kind == "choice" else
                                    box(d)[0 if side == 0 else 1]) for k, d in dists.items()}
        vals.update({k: 1 for k in seeds})
        ends.append(vals)
    for vals in ends:
        first = tries(vals)
        if first is None:
            continue
        for k, v in vals.items():       # which key: each alone at this end
            exc = tries({k: v})
            if exc is not None:
                raise InputError(f"uncertainty {k}: {set_text(v)} gives no valid run ({exc})")
        raise InputError(f"uncertainty: the set's {'low' if vals is ends[0] else 'high'} ends "
                         f"together give no valid run ({first})")


def exit_code(result: dict) -> int:
    """1 when a run failed (crashed, bad input inside a run, missing), else 3 when a sample or the
    falsification's worst case failed a criterion, else 0."""
    if result["crashed"]:
        return 1
    fal = result.get("falsification") or {}
    return 3 if result["met"] < result["samples"] or fal.get("violation") else 0


def certify(scenario: str, samples: int, *, out: Path | str, seed: int = 0,
            confidence: float = 0.95, uncertainty: Sequence[str] = (), sets: Sequence[str] = (),
            stop_time: float | None = None, workers: int = 2, scheduler: str | None = None,
            client=None, falsify: int = 0, design: str = "mc", timeout: float | None = None,
            html: bool = True, progress: Callable[[str, dict], None] | None = None) -> dict:
    """Certify (or resume certifying) ``scenario`` over its uncertainty set; returns the content
    of ``certify.json`` (:func:`exit_code` maps it to the command's exit code). Everything is
    checked before the folder is touched; the runs go to long-lived local workers, or Dask with a
    ``scheduler`` or ``client``; ``progress(stage, record)`` sees each finished run."""
    from cosim.results.out_folder import FolderLock
    from cosim.scenario.schema import load_scenario
    from cosim.sweeps.pool import WorkerPool
    from cosim.sweeps.backends import pool_env, warm_request
    from cosim.paths import ROOT

    if workers is None or isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"--workers: must be >= 1, got {workers!r}")
    lower_bound(1, 1, confidence)                         # --confidence checked
    if isinstance(falsify, bool) or not isinstance(falsify, int) or falsify < 0:
        raise InputError(f"--falsify: must be an integer >= 0, got {falsify!r}")
    if stop_time is not None and not (stop_time > 0 and math.isfinite(stop_time)):
        raise InputError(f"--stop-time: must be positive, got {stop_time!r}")
    for s in sets:
        if "=" not in s:
            raise InputError(f"--set {s!r}: expected key=value")
    scen = resolve_scenario(scenario)
    extra = list(sets) + ([f"experiment.stop_time={stop_time!r}"] if stop_time is not None else [])
    sc = load_scenario(scen, extra)
    spec = with_entries(sc.sections.get("uncertainty"), uncertainty)
    dists = spec.distributions()
    if not dists and not spec.seeds:
        raise InputError(f"{scen}: uncertainty: the scenario has no uncertainty set; add an "
                         f"'uncertainty:' section or --uncertainty KEY=DIST(...)")
    if not sc.sections.get("criteria"):
        raise InputError(f"{scen}: criteria: the scenario has no acceptance criteria to certify")
    runs, points = make_samples(dists, spec.seeds, samples, seed, design)
    _check_keys(scen, extra, dists, spec.seeds)
    keys = list(dists) + list(spec.seeds)
    params = [Param(k) for k in keys]
    out = Path(out)
    dask = client is not None or scheduler is not None
    with FolderLock.acquire(out, f"--out {str(out)!r}", what="certification"):
        base = {"scenario": scen, "scenario_name": sc.name, "grid": [], "seed": seed,
                "sets": list(sets), "stop_time": stop_time, "params": keys, "scheduler": scheduler,
                "backend": "dask" if dask else "pool"}
        index = {**base, "mode": f"certify-{design}", "samples": samples,
                 "runs": [{"id": r["id"], "set": r["set"]} for r in runs]}
        pool = None
        if not dask:
            first = [f"{k}={v}" for k, v in runs[0]["set"].items()] + extra
            pool = WorkerPool(workers, cwd=str(ROOT), env=pool_env(),
                              warm=warm_request(scen, first, False))
        try:
            def batch(folder: Path, batch_runs: list[dict], idx: dict, stage: str) -> dict:
                return execute_runs(scen, batch_runs, params, folder, idx, extra, dask=dask,
                                    client=client, scheduler=scheduler, workers=workers, pool=pool,
                                    timeout=timeout, html=False, prediction=False,
                                    progress=(lambda rec: progress(stage, rec)) if progress else None)

            t0 = time.perf_counter()
            summary = batch(out / "samples", runs, index, "sample")
            wall = time.perf_counter() - t0
            table = read_samples(out / "samples", runs, keys)
            result = summarise(table, confidence=confidence, scenario=scenario, sets=sets,
                               stop_time=stop_time, folder=out / "samples")
            result.update(scenario=sc.name, scenario_file=scen, seed=seed, design=design,
                          uncertainty={k: {"dist": p.dist, "why": p.why} for k, p in spec.parameters.items()},
                          seeds=list(spec.seeds), stop_time=stop_time, sets=list(sets))
            result["throughput"] = _throughput(summary, table, wall, workers, dask)
            result["claims"] = [{"level": lv, "confidence": confidence,
                                 "runs": runs_needed(lv, confidence)} for lv in CLAIM_LEVELS]
            from cosim.certification.sensitivity import sensitivity

            result["sensitivity"] = sensitivity(table, list(dists), dists, design, points)
            result["falsification"] = None
            if falsify:
                from cosim.certification.falsify import falsify as search

                result["falsification"] = search(
                    dists, spec.seeds, table, falsify, seed, lambda b, idx: batch(
                        out / "falsify", b, {**base, "mode": "falsify", "samples": falsify,
                                             "runs": idx}, "falsify"),
                    out / "falsify", keys, scenario=scenario, sets=sets, stop_time=stop_time)
                result["crashed"] += result["falsification"]["crashed"]
        finally:
            if pool is not None:
                pool.close()
        result["exit_code"] = exit_code(result)
        write_json_atomic(out / "certify.json", result)
        if html:
            from cosim.certification.page import write_certify_page

            write_certify_page(out, result, table)
        return result


def _throughput(summary: dict, table, wall: float, workers: int, dask: bool) -> dict:
    """Runs per minute of the runs this certification executed; the share of a worker's time per
    run that is not the simulation loop (loading, building the system, metrics, files, hand-over):
    ``1 - (mean simulation wall time) / (workers * wall / runs)``; and the share of it that is the
    run's start-up, before its first step (``setup_wall_s``: loading, building and checking the
    system). On a machine shared with other work both stretch, the shares less than either."""
    n = summary["executed"]
    sim = [float(w) for w in table["wall_time_s"] if isinstance(w, (int, float)) and w == w]
    if not n or wall <= 0:
        return {"executed": n, "wall_s": wall, "runs_per_min": None, "overhead_fraction": None,
                "workers": workers}
    per_run = workers * wall / n
    simulated = sum(sim) / len(sim) if sim else None
    frac = None if simulated is None else max(0.0, 1.0 - simulated / per_run)
    setups = [float(w) for w in table.get("setup_wall_s", ()) if isinstance(w, (int, float)) and w == w]
    setup = sum(setups) / len(setups) / per_run if setups else None
    load = None
    try:
        import os

        load = list(os.getloadavg())
    except (OSError, AttributeError):
        pass
    return {"executed": n, "wall_s": wall, "runs_per_min": 60.0 * n / wall, "workers": workers,
            "backend": "dask" if dask else "pool", "worker_s_per_run": per_run,
            "simulation_s_per_run": simulated, "overhead_fraction": frac, "setup_fraction": setup,
            "load_average": load}
