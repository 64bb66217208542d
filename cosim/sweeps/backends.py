"""Where a sweep's runs go: long-lived local workers (:mod:`cosim.sweeps.pool`, the default) or a
fresh subprocess per run on Dask (``python -m cosim.runs.exit ...``), so no two Python FMUs ever
share an interpreter there: the Dask task is :func:`run_task`, a :func:`subprocess.run`, and Dask's
workers need nothing of this package; without a scheduler a ``LocalCluster(processes=True,
n_workers=workers, threads_per_worker=1)``. Either way each run's answer is plain data: its exit
code, its stderr, the command, the timeout if it struck.
"""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Sequence

from cosim.errors import InputError
from cosim.paths import ROOT

__all__ = ["check_options", "BACKENDS", "task_env", "pool_env", "warm_request", "run_task", "checked_task_result",
           "run_on_dask", "run_on_pool"]

#: where the runs go: long-lived local workers (default) or fresh subprocesses on Dask
BACKENDS = ("pool", "dask")

SCHEDULER_TIMEOUT_S = 10.0     # s, to connect to an existing scheduler


#: environment variables a run reads besides PYTHONPATH (passed to the worker's run; nothing else
#: of the submitting process's environment travels with a task)
TASK_ENV_PREFIXES = ("COSIM_",)
TASK_ENV_NAMES = ("PYTHONPATH", "XDG_CACHE_HOME", "OMP_NUM_THREADS")


def task_env() -> dict[str, str]:
    """What a sweep task sends to its worker: PYTHONPATH (the project first) and the variables the
    run reads (:data:`TASK_ENV_PREFIXES`, :data:`TASK_ENV_NAMES`), not the whole environment
    (tokens and keys of the submitting shell stay on its machine)."""
    env = {k: v for k, v in os.environ.items()
           if k in TASK_ENV_NAMES or k.startswith(TASK_ENV_PREFIXES)}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return env


def pool_env() -> dict[str, str]:
    """The local workers' environment: this process's, with :func:`task_env` laid over it."""
    full = dict(os.environ)
    full.update(task_env())
    return full


def warm_request(scenario: str, sets: Sequence[str], report: bool = False) -> dict:
    """What a new local worker runs before its first run: the scenario with these overrides for a
    few steps (imports, FMU loading, compiled caches), outside every run's timing."""
    return {"op": "warm", "scenario": scenario, "sets": list(sets), "report": bool(report)}


def _command(scenario: str, run_dir: Path, sets: dict[str, str], extra: Sequence[str],
             report: bool, prediction: bool = True) -> list[str]:
    kv = [f"{k}={v}" for k, v in sets.items()] + list(extra)
    if not prediction:
        kv.insert(0, "--no-prediction")
    if report:
        return [sys.executable, "-m", "cosim.runs.exit", scenario, str(run_dir), "--report", *kv]
    return [sys.executable, "-m", "cosim.runs.exit", scenario, str(run_dir), *kv]


def run_task(cmd: list[str], cwd: str, env: dict[str, str], timeout: float | None) -> dict:
    """One sweep run on a worker: ``cmd`` in a child process whose environment is the worker's own
    with ``env`` laid over it. Returns plain data (exit code, stderr, the command, the timeout if
    it struck), so the client reads back strings and numbers only."""
    full = dict(os.environ)
    full.update(env)
    try:
        cp = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, env=full, timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        return {"returncode": None, "stderr": "", "args": list(cmd), "timeout": exc.timeout}
    return {"returncode": cp.returncode, "stderr": (cp.stderr or "")[-20000:], "args": list(cmd),
            "timeout": None}


def checked_task_result(r) -> dict:
    """A task result as :func:`run_task` makes it, else ValueError (a worker or scheduler that
    answers something else)."""
    ok = (isinstance(r, dict) and set(r) == {"returncode", "stderr", "args", "timeout"}
          and (r["returncode"] is None or isinstance(r["returncode"], int))
          and isinstance(r["stderr"], str) and isinstance(r["args"], list)
          and all(isinstance(a, str) for a in r["args"])
          and (r["timeout"] is None or isinstance(r["timeout"], (int, float))))
    if not ok:
        raise ValueError(f"unexpected task result of type {type(r).__name__}")
    return r


def _client(scheduler: str | None, workers: int):
    from dask.distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout=SCHEDULER_TIMEOUT_S), None
        except Exception as exc:  # noqa: BLE001 - unreachable, not an address, or not a Dask
            # scheduler at all (an HTTP server's reply read as a frame length: MemoryError)
            msg = " ".join(f"{type(exc).__name__}: {exc}".split())[:200]
            raise InputError(f"--scheduler {scheduler!r}: cannot connect to a Dask scheduler "
                             f"({msg})") from None
    if workers < 1:
        raise InputError(f"--workers: must be >= 1, got {workers}")
    cluster = LocalCluster(processes=True, n_workers=workers, threads_per_worker=1,
                           dashboard_address=":0", silence_logs=40)
    return Client(cluster), cluster


def run_on_dask(todo, scen, out, extra, report, timeout, env, client, scheduler, workers,
                 record, prediction: bool = True) -> None:
    """Each run a fresh subprocess (:func:`run_task`) on a Dask cluster."""
    own = client is None
    cluster = None
    if own:
        client, cluster = _client(scheduler, workers)
    try:
        from dask.distributed import as_completed

        futs = {}
        for r in todo:
            cmd = _command(scen, out / "runs" / r["id"], r["set"], extra, report, prediction)
            f = client.submit(run_task, cmd, str(ROOT), env, timeout,
                              key=f"run-{r['id']}-{time.time_ns()}", pure=False)
            futs[f] = r
        for f in as_completed(list(futs)):
            try:
                res = f.result()
            except Exception as exc:  # noqa: BLE001 - a lost worker: recorded
                res = exc
            record(futs[f], res)
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()


def run_on_pool(todo, scen, out, extra, report, timeout, env, pool, workers, record,
                prediction: bool = True) -> None:
    """The runs on long-lived local workers (:mod:`cosim.sweeps.pool`)."""
    from cosim.sweeps.pool import WorkerPool

    own = pool is None
    if own:
        if workers < 1:
            raise InputError(f"--workers: must be >= 1, got {workers}")
        first = [f"{k}={v}" for k, v in todo[0]["set"].items()] + list(extra)
        pool = WorkerPool(min(workers, len(todo)), cwd=str(ROOT), env=pool_env(),
                          warm=warm_request(scen, first, report))
    try:
        reqs = [(i, {"op": "run", "scenario": scen, "out": str(out / "runs" / r["id"]),
                     "sets": [f"{k}={v}" for k, v in r["set"].items()] + list(extra),
                     "report": bool(report), "prediction": bool(prediction)})
                for i, r in enumerate(todo)]
        pool.map(reqs, timeout, lambda i, ans: record(todo[i], ans))
    finally:
        if own:
            pool.close()


def check_options(grid, samples, stop_time, backend: str) -> list[str]:
    """The ``--grid`` specs of a sweep, checked with its ``--samples`` (ranges or values), its
    ``--stop-time`` (s, > 0 when given) and its ``--backend``: bad input is an InputError naming
    the option, before anything is made."""
    from cosim.sweeps.grid import parse_grid

    specs = list(grid or [])
    parse_grid(specs, ranges=samples is not None)
    if stop_time is not None and not stop_time > 0:
        raise InputError(f"--stop-time: must be positive, got {stop_time!r}")
    if backend not in BACKENDS:
        raise InputError(f"--backend: expected one of {', '.join(BACKENDS)}, got {backend!r}")
    return specs
