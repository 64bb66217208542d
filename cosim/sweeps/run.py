"""A parameter sweep of a scenario on local workers or Dask: grid or Monte-Carlo, resumable, one
Parquet.

* **Runs** (:mod:`.grid`): a grid or Monte-Carlo samples over dotted ``--set`` keys; every run gets
  a stable id and its own folder ``<out>/runs/<id>``.
* **Where runs go** (``backend``, :mod:`.backends`, docs/design.md, Sweeps): by default on
  long-lived local worker processes (:mod:`.pool`): each worker imports once and runs many
  scenarios, each with a fresh system; a crash or a hang (``timeout``) ends only that run and the
  worker is replaced. With ``backend="dask"``, a ``scheduler`` address or a caller's ``client``,
  each run is a fresh Python subprocess on Dask. Either way a run ends with the exit code of
  ``cosim run`` (:func:`cosim.runs.exit.run_to_exit_code`).
* **Verdicts**: each row carries its run's ``verdict`` (``pass`` | ``fail`` | null, the scenario's
  acceptance criteria) and ``criteria``; a run failing its criteria (exit 3) has status ``ok``.
* **Failures** are recorded, not lost: ``status`` ``ok`` | ``failed`` (exit 1: the simulation failed)
  | ``bad-input`` (exit 2) | ``error`` (any other exit code, a crash, a timeout), the exit code and the
  error line, in ``<run>/sweep_run.json`` and in the table.
* **Resume**: a run whose folder holds a complete ``metrics.json`` (written atomically by the run) is
  not executed again. ``<out>/sweep.json`` (the index) records the scenario, the grid or ranges, the
  seed and every run's id and parameters.
* **Results**: ``<out>/sweep.parquet`` (:mod:`.table`), one row per run: ``run_id``, the
  parameters (column = dotted key), ``status``, ``exit_code``, ``error``, ``finished_after_s``
  (seconds from the sweep's first submission) and every ``metrics.json`` key; and
  ``<out>/sweep.html`` (:mod:`cosim.report.sweep`).
"""
from __future__ import annotations

import subprocess
import time
from pathlib import Path
from typing import Callable, Sequence

from cosim.atomic import write_json_atomic
from cosim.errors import InputError
from cosim.sweeps.backends import (BACKENDS, checked_task_result, run_on_dask, run_on_pool,
                                   task_env)
from cosim.sweeps.grid import MAX_RUNS, check_keys, check_runs_bound, make_runs, parse_grid
from cosim.sweeps.table import complete_metrics, gather

__all__ = ["STATUS_BY_EXIT", "exit_code", "run_sweep", "execute_runs", "resolve_scenario"]

#: exit 3 is a completed run that fails its criteria: status ok, ``verdict`` fail in its row
STATUS_BY_EXIT = {0: "ok", 1: "failed", 2: "bad-input", 3: "ok"}


def _error_line(stderr: str) -> str | None:
    lines = [ln.strip() for ln in (stderr or "").splitlines() if ln.strip()]
    for ln in reversed(lines):
        if ln.startswith(("error:", "failed:")):
            return ln
    return lines[-1] if lines else None


def resolve_scenario(scenario: str) -> str:
    from cosim.scenario.schema import resolve_scenario_path

    p = resolve_scenario_path(scenario)
    return str(Path(p).resolve())


def _record(r: dict, result_or_exc) -> dict:
    """A run's ``sweep_run.json`` from its task result (checked as plain data) or the exception
    that stood for it."""
    rec = {"id": r["id"], "set": r["set"], "values": r["values"], "command": None}
    try:
        if isinstance(result_or_exc, BaseException):
            raise result_or_exc
        cp = checked_task_result(result_or_exc)
        if cp["timeout"] is not None:
            raise subprocess.TimeoutExpired(cp["args"], cp["timeout"])
        rec.update(exit_code=cp["returncode"],
                   status=STATUS_BY_EXIT.get(cp["returncode"], "error"),
                   error=None if cp["returncode"] in (0, 3) else (_error_line(cp["stderr"])
                                                              or f"exit code {cp['returncode']}"),
                   stderr_tail=cp["stderr"][-2000:])
        rec["command"] = cp["args"]
    except subprocess.TimeoutExpired as exc:
        rec.update(exit_code=None, status="error", error=f"timeout after {exc.timeout} s")
    except Exception as exc:  # noqa: BLE001 - a lost worker, a crash: recorded
        rec.update(exit_code=None, status="error", error=f"{type(exc).__name__}: {exc}")
    return rec


def exit_code(summary: dict) -> int:
    """The sweep's exit code (docs/design.md, Contracts): 1 when any run failed (a simulation
    failure, bad input found in the run, a crash, a timeout, a run missing), else 3 when any run
    failed its acceptance criteria, else 0."""
    if any(status != "ok" for status in summary["by_status"]):
        return 1
    return 3 if summary.get("criteria_failed") else 0


def run_sweep(scenario: str, grid: Sequence[str], *, out: Path | str, samples: int | None = None,
              seed: int = 0, scheduler: str | None = None, workers: int = 2,
              stop_time: float | None = None, sets: Sequence[str] = (), report: bool = False,
              timeout: float | None = None, html: bool = True,
              progress: Callable[[dict], None] | None = None, client=None,
              backend: str = "pool", pool=None, max_runs: int = MAX_RUNS) -> dict:
    """Run (or resume) a sweep; returns a summary (``executed``, ``skipped``, ``by_status``,
    ``criteria_failed``, ``wall_s``; :func:`exit_code` maps it to the command's exit code).

    ``sets`` are fixed ``key=value`` overrides for every run; ``stop_time`` overrides the experiment.
    ``backend``: ``pool`` (long-lived local workers, :mod:`cosim.sweeps.pool`; ``pool`` an existing
    :class:`cosim.sweeps.pool.WorkerPool`) or ``dask`` (each run a fresh subprocess on Dask; ``client`` an
    existing ``dask.distributed.Client``, else one is made from ``scheduler``/``workers``). A
    ``scheduler`` or a ``client`` means Dask. Everything is checked before the folder is touched:
    the grid, its size against ``max_runs`` (counted, not made), the fixed overrides and every
    swept key against the scenario (:func:`cosim.sweeps.grid.check_keys`); then the folder is
    locked against a second sweep. A KeyboardInterrupt stops the workers, writes the table of what
    completed and propagates.
    """
    from cosim.results.out_folder import FolderLock
    from cosim.scenario.schema import load_scenario

    if backend not in BACKENDS:
        raise InputError(f"--backend: expected one of {', '.join(BACKENDS)}, got {backend!r}")
    if workers is None or isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"--workers: must be >= 1, got {workers!r}")
    dask = client is not None or scheduler is not None or backend == "dask"
    params = parse_grid(grid, ranges=samples is not None)
    check_runs_bound(params, samples, max_runs)
    runs = make_runs(params, samples, seed)
    scen = resolve_scenario(scenario)
    for s in sets:
        if "=" not in s:
            raise InputError(f"--set {s!r}: expected key=value")
    extra = list(sets) + ([f"experiment.stop_time={stop_time!r}"] if stop_time is not None else [])
    sc = load_scenario(scen, list(extra))    # fixed overrides must be valid for every run
    check_keys(scen, extra, params)
    out = Path(out)
    with FolderLock.acquire(out, f"--out {str(out)!r}", what="sweep"):   # one sweep at a time
        index = {"scenario": scen, "scenario_name": sc.name,
                 "mode": "grid" if samples is None else "monte-carlo", "grid": list(grid), "samples": samples, "seed": seed if samples is not None else None,
                 "sets": list(sets), "stop_time": stop_time, "params": [p.key for p in params],
                 "scheduler": scheduler,           # None: local workers (or the caller's client)
                 "backend": "dask" if dask else "pool",
                 "runs": [{"id": r["id"], "set": r["set"]} for r in runs]}
        return execute_runs(scen, runs, params, out, index, extra, dask=dask, client=client,
                            scheduler=scheduler, workers=workers, pool=pool, report=report,
                            timeout=timeout, html=html, progress=progress)


def execute_runs(scen: str, runs: list[dict], params: Sequence, out: Path, index: dict,
                 extra: Sequence[str], *, dask: bool = False, client=None, scheduler: str | None = None,
                 workers: int = 2, pool=None, report: bool = False, timeout: float | None = None,
                 html: bool = True, progress: Callable[[dict], None] | None = None,
                 prediction: bool = True) -> dict:
    """The runs (``[{"id", "set", "values"}]``, :func:`cosim.sweeps.grid.make_runs`) of a checked
    sweep into the folder ``out`` the caller holds locked: ``sweep.json`` (``index``), each run not
    yet complete executed (on local workers, or Dask when ``dask``), the table and, with ``html``,
    the page; ``prediction`` False runs without the stability prediction (the verdict does not
    use it). The summary of :func:`run_sweep`."""
    from cosim.report.sweep import write_sweep_page

    # absolute: the workers run in the project's folder, not the caller's
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "sweep.json", index)
    todo = [r for r in runs if complete_metrics(out / "runs" / r["id"]) is None]
    env = task_env()
    t0 = time.perf_counter()
    executed = 0
    t_sub = time.perf_counter()

    def record(r, result_or_exc) -> None:
        nonlocal executed
        rd = out / "runs" / r["id"]
        rec = _record(r, result_or_exc)
        rec["finished_after_s"] = time.perf_counter() - t_sub
        rd.mkdir(parents=True, exist_ok=True)      # (a run that never started made none)
        write_json_atomic(rd / "sweep_run.json", rec)
        executed += 1
        if progress is not None:
            progress(rec)

    for r in todo:      # each run makes its own folder when it starts
        rd = out / "runs" / r["id"]
        if rd.is_dir():
            (rd / "metrics.json").unlink(missing_ok=True)
            (rd / "sweep_run.json").unlink(missing_ok=True)   # would outlive an interrupt
    try:
        if todo and dask:
            run_on_dask(todo, scen, out, extra, report, timeout, env, client, scheduler,
                        workers, record, prediction)
        elif todo:
            run_on_pool(todo, scen, out, extra, report, timeout, env, pool, workers, record,
                        prediction)
    except KeyboardInterrupt:
        # what completed is written; the runs in flight say "running" and are redone on resume
        table = gather(out, runs, params)
        if html:
            write_sweep_page(out, table, index)
        raise
    wall = time.perf_counter() - t0
    table = gather(out, runs, params)
    if html:
        write_sweep_page(out, table, index)
    by: dict[str, int] = {}
    for s in table["status"]:
        by[s] = by.get(s, 0) + 1
    failed_criteria = sum(1 for v in table.get("verdict") or [] if v == "fail")
    return {"runs": len(runs), "executed": executed, "skipped": len(runs) - len(todo),
            "by_status": by, "criteria_failed": failed_criteria, "wall_s": wall,
            "out": str(out), "parquet": str(out / "sweep.parquet"),
            "html": str(out / "sweep.html") if html else None}
