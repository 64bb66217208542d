"""Parameter sweeps of a scenario on local workers or Dask: grid or Monte-Carlo, resumable, one Parquet.

* **Runs**: a grid (Cartesian product of ``NAME=v1,v2,...`` over dotted ``--set`` keys, e.g.
  ``components.controller.parameters.adapt.K_r`` or ``experiment.step_size``) or Monte-Carlo samples
  (``NAME=low:high`` uniform ranges, ``samples`` draws from ``numpy.random.default_rng(seed)``;
  integer bounds without a decimal point draw integers in ``[low, high]``). Every run gets a stable id
  (``<index>-<hash of its parameters>``) and its own folder ``<out>/runs/<id>``.
* **Where runs go** (``backend``, docs/design.md, Sweeps): by default on long-lived local worker
  processes (:mod:`cosim.pool`): each worker imports once and runs many scenarios, each with a
  fresh system; a crash or a hang (``timeout``) ends only that run and the worker is replaced.
  With ``backend="dask"``, a ``scheduler`` address or a caller's ``client``, each run is a fresh
  Python subprocess (``python -m cosim.sweeps --child ...``, which calls
  :func:`cosim.master.run_scenario` and maps errors to the exit codes of ``cosim run``; or
  ``cosim run`` itself with ``report=True``) on Dask, so no two Python FMUs ever share an
  interpreter: the Dask task is :func:`subprocess.run` itself and workers need nothing of this
  package; without a scheduler a ``LocalCluster(processes=True, n_workers=workers,
  threads_per_worker=1)``.
* **Verdicts**: each row carries its run's ``verdict`` (``pass`` | ``fail`` | null, the scenario's
  acceptance criteria) and ``criteria``; a run failing its criteria (exit 3) has status ``ok``.
* **Failures** are recorded, not lost: ``status`` ``ok`` | ``failed`` (exit 1: the simulation failed)
  | ``bad-input`` (exit 2) | ``error`` (any other exit code, a crash, a timeout), the exit code and the
  error line, in ``<run>/sweep_run.json`` and in the table.
* **Resume**: a run whose folder holds a complete ``metrics.json`` (written atomically by the run) is
  not executed again. ``<out>/sweep.json`` (the index) records the scenario, the grid or ranges, the
  seed and every run's id and parameters.
* **Results**: ``<out>/sweep.parquet``, one row per run: ``run_id``, the parameters (column = dotted
  key), ``status``, ``exit_code``, ``error``, ``finished_after_s`` (seconds from the sweep's first submission) and every ``metrics.json`` key (lists and
  mappings as JSON text); and ``<out>/sweep.html``, self-contained (plotly.js inline once): a heatmap
  of each metric over a two-parameter grid, a line over a one-parameter grid, scatters otherwise.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from cosim.errors import InputError
from cosim.paths import ROOT
from cosim.atomic import atomic_path, write_atomic
from cosim.scenario.overrides import parse_scalar, split_assignment

__all__ = ["Param", "parse_grid", "make_runs", "run_sweep", "gather", "write_report",
           "throughput", "STATUS_BY_EXIT", "BACKENDS"]

#: exit 3 is a completed run that fails its criteria: status ok, ``verdict`` fail in its row
STATUS_BY_EXIT = {0: "ok", 1: "failed", 2: "bad-input", 3: "ok"}
#: where the runs go: long-lived local workers (default) or fresh subprocesses on Dask
BACKENDS = ("pool", "dask")


@dataclass
class Param:
    """One swept key: grid values (text as given, parsed value) or a Monte-Carlo range."""
    key: str
    values: list[tuple[str, Any]] = field(default_factory=list)
    low: float | None = None
    high: float | None = None
    integer: bool = False

    @property
    def is_range(self) -> bool:
        return self.low is not None


def parse_grid(specs: Sequence[str], *, ranges: bool = False) -> list[Param]:
    """``NAME=v1,v2,...`` (grid) or ``NAME=low:high`` (``ranges``); :class:`InputError` names the spec."""
    out: list[Param] = []
    seen = set()
    for spec in specs:
        where = f"--grid {spec!r}"
        name, rest = split_assignment(spec) or ("", "")
        if not name or not rest.strip() or any(c.isspace() for c in name):
            raise InputError(f"{where}: expected NAME=v1,v2,... (or NAME=low:high with --samples)")
        if name in seen:
            raise InputError(f"{where}: {name!r} is swept twice")
        seen.add(name)
        if ranges:
            lo_s, colon, hi_s = rest.partition(":")
            try:
                lo, hi = float(lo_s), float(hi_s)
            except ValueError:
                lo = hi = None
            if not colon or lo is None or not (math.isfinite(lo) and math.isfinite(hi)) or not lo < hi:
                raise InputError(f"{where}: with --samples expected NAME=low:high with low < high")
            integer = all(s.strip().lstrip("+-").isdigit() for s in (lo_s, hi_s))
            out.append(Param(name, low=lo, high=hi, integer=integer))
        else:
            texts = [t.strip() for t in rest.split(",")]
            if any(not t for t in texts):
                raise InputError(f"{where}: empty value in the list")
            if any(":" in t for t in texts) and len(texts) == 1:
                raise InputError(f"{where}: a low:high range needs --samples N")
            out.append(Param(name, values=[(t, parse_scalar(t)) for t in texts]))
    if not out:
        raise InputError("--grid: at least one NAME=... is required")
    return out


def _run_id(i: int, params: dict[str, str]) -> str:
    h = hashlib.sha1(json.dumps(params, sort_keys=True).encode()).hexdigest()[:10]
    return f"{i:04d}-{h}"


def make_runs(params: Sequence[Param], samples: int | None = None, seed: int = 0) -> list[dict]:
    """The runs: ``[{"id", "set": {key: text}, "values": {key: value}}]`` (grid or Monte-Carlo)."""
    runs = []
    if samples is None:
        if any(p.is_range for p in params):
            raise InputError("--grid: low:high ranges need --samples N")
        for i, combo in enumerate(itertools.product(*[p.values for p in params])):
            st = {p.key: t for p, (t, _) in zip(params, combo)}
            runs.append({"id": _run_id(i, st), "set": st,
                         "values": {p.key: v for p, (_, v) in zip(params, combo)}})
        return runs
    import numpy as np

    if samples < 1:
        raise InputError(f"--samples: must be >= 1, got {samples}")
    if not all(p.is_range for p in params):
        raise InputError("--samples: every --grid must be NAME=low:high")
    rng = np.random.default_rng(seed)
    for i in range(samples):
        st, vals = {}, {}
        for p in params:
            if p.integer:
                v: Any = int(rng.integers(int(p.low), int(p.high) + 1))
                st[p.key] = str(v)
            else:
                v = float(rng.uniform(p.low, p.high))
                st[p.key] = repr(v)
            vals[p.key] = v
        runs.append({"id": _run_id(i, st), "set": st, "values": vals})
    return runs


# -- one run (child process) -------------------------------------------------------------------
def _child_main(argv: Sequence[str]) -> int:
    """``python -m cosim.sweeps --child SCENARIO OUT [key=value ...]``: one run without report."""
    from cosim.master import run_scenario

    scenario, out, *sets = argv
    try:
        res = run_scenario(scenario, list(sets), Path(out), write_report=False)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if res.status != "ok":
        print(f"failed: {res.failed_component or 'run'} at t={res.failed_time_s} s: {res.reason}",
              file=sys.stderr)
        return 1
    from cosim.results.criteria import report_verdict
    return 3 if report_verdict(out) == "fail" else 0   # the exit code of ``cosim run``


def _command(scenario: str, run_dir: Path, sets: dict[str, str], extra: Sequence[str],
             report: bool) -> list[str]:
    kv = [f"{k}={v}" for k, v in sets.items()] + list(extra)
    if report:
        cmd = [sys.executable, "-m", "cosim.cli", "run", scenario, "--out", str(run_dir), "-q"]
        for s in kv:
            cmd += ["--set", s]
        return cmd
    return [sys.executable, "-m", "cosim.sweeps", "--child", scenario, str(run_dir), *kv]


def _complete_metrics(run_dir: Path) -> dict | None:
    p = run_dir / "metrics.json"
    try:
        d = json.loads(p.read_text())
    except (OSError, ValueError):
        return None
    # "running": the process died before it finished writing; the run is redone
    return d if isinstance(d, dict) and d.get("status") not in (None, "running") else None


def _error_line(stderr: str) -> str | None:
    lines = [ln.strip() for ln in (stderr or "").splitlines() if ln.strip()]
    for ln in reversed(lines):
        if ln.startswith(("error:", "failed:")):
            return ln
    return lines[-1] if lines else None


# -- the sweep --------------------------------------------------------------------------------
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


def _checked_task_result(r) -> dict:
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


def _resolve_scenario(scenario: str) -> str:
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
        cp = _checked_task_result(result_or_exc)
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


def _run_on_dask(todo, scen, out, extra, report, timeout, env, client, scheduler, workers,
                 record) -> None:
    """Each run a fresh subprocess (:func:`run_task`) on a Dask cluster."""
    own = client is None
    cluster = None
    if own:
        client, cluster = _client(scheduler, workers)
    try:
        from dask.distributed import as_completed

        futs = {}
        for r in todo:
            cmd = _command(scen, out / "runs" / r["id"], r["set"], extra, report)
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


def pool_env() -> dict[str, str]:
    """The local workers' environment: this process's, with :func:`task_env` laid over it."""
    full = dict(os.environ)
    full.update(task_env())
    return full


def warm_request(scenario: str, sets: Sequence[str], report: bool = False) -> dict:
    """What a new local worker runs before its first run: the scenario with these overrides for a
    few steps (imports, FMU loading, compiled caches), outside every run's timing."""
    return {"op": "warm", "scenario": scenario, "sets": list(sets), "report": bool(report)}


def _run_on_pool(todo, scen, out, extra, report, timeout, env, pool, workers, record) -> None:
    """The runs on long-lived local workers (:mod:`cosim.pool`)."""
    from cosim.pool import WorkerPool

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
                     "report": bool(report)}) for i, r in enumerate(todo)]
        pool.map(reqs, timeout, lambda i, ans: record(todo[i], ans))
    finally:
        if own:
            pool.close()


def run_sweep(scenario: str, grid: Sequence[str], *, out: Path | str, samples: int | None = None,
              seed: int = 0, scheduler: str | None = None, workers: int = 2,
              stop_time: float | None = None, sets: Sequence[str] = (), report: bool = False,
              timeout: float | None = None, html: bool = True,
              progress: Callable[[dict], None] | None = None, client=None,
              backend: str = "pool", pool=None) -> dict:
    """Run (or resume) a sweep; returns a summary (``executed``, ``skipped``, ``by_status``, ``wall_s``).

    ``sets`` are fixed ``key=value`` overrides for every run; ``stop_time`` overrides the experiment.
    ``backend``: ``pool`` (long-lived local workers, :mod:`cosim.pool`; ``pool`` an existing
    :class:`cosim.pool.WorkerPool`) or ``dask`` (each run a fresh subprocess on Dask; ``client`` an
    existing ``dask.distributed.Client``, else one is made from ``scheduler``/``workers``). A
    ``scheduler`` or a ``client`` means Dask. A KeyboardInterrupt stops the workers, writes the
    table of what completed and propagates.
    """
    from cosim.scenario.schema import load_scenario

    if backend not in BACKENDS:
        raise InputError(f"--backend: expected one of {', '.join(BACKENDS)}, got {backend!r}")
    dask = client is not None or scheduler is not None or backend == "dask"
    params = parse_grid(grid, ranges=samples is not None)
    runs = make_runs(params, samples, seed)
    scen = _resolve_scenario(scenario)
    for s in sets:
        if "=" not in s:
            raise InputError(f"--set {s!r}: expected key=value")
    extra = list(sets) + ([f"experiment.stop_time={stop_time!r}"] if stop_time is not None else [])
    sc = load_scenario(scen, list(extra))    # fixed overrides must be valid for every run
    out = Path(out)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    index = {"scenario": scen, "scenario_name": sc.name, "mode": "grid" if samples is None else "monte-carlo",
             "grid": list(grid), "samples": samples, "seed": seed if samples is not None else None,
             "sets": list(sets), "stop_time": stop_time, "params": [p.key for p in params],
             "scheduler": scheduler,           # None: local workers (or the caller's client)
             "backend": "dask" if dask else "pool",
             "runs": [{"id": r["id"], "set": r["set"]} for r in runs]}
    from cosim.atomic import write_json_atomic
    write_json_atomic(out / "sweep.json", index)

    todo = [r for r in runs if _complete_metrics(out / "runs" / r["id"]) is None]
    env = task_env()
    t0 = time.perf_counter()
    executed = 0
    t_sub = time.perf_counter()

    def record(r, result_or_exc) -> None:
        nonlocal executed
        rd = out / "runs" / r["id"]
        rec = _record(r, result_or_exc)
        rec["finished_after_s"] = time.perf_counter() - t_sub
        write_json_atomic(rd / "sweep_run.json", rec)
        executed += 1
        if progress is not None:
            progress(rec)

    for r in todo:
        rd = out / "runs" / r["id"]
        rd.mkdir(parents=True, exist_ok=True)
        (rd / "metrics.json").unlink(missing_ok=True)
        (rd / "sweep_run.json").unlink(missing_ok=True)     # a stale record would outlive an interrupt
    try:
        if todo and dask:
            _run_on_dask(todo, scen, out, extra, report, timeout, env, client, scheduler, workers,
                         record)
        elif todo:
            _run_on_pool(todo, scen, out, extra, report, timeout, env, pool, workers, record)
    except KeyboardInterrupt:
        # what completed is written; the runs in flight say "running" and are redone on resume
        table = gather(out, runs, params)
        if html:
            write_report(out, table, index)
        raise
    wall = time.perf_counter() - t0
    table = gather(out, runs, params)
    if html:
        write_report(out, table, index)
    by: dict[str, int] = {}
    for s in table["status"]:
        by[s] = by.get(s, 0) + 1
    return {"runs": len(runs), "executed": executed, "skipped": len(runs) - len(todo),
            "by_status": by, "wall_s": wall, "out": str(out),
            "parquet": str(out / "sweep.parquet"), "html": str(out / "sweep.html") if html else None}


# -- gathering -------------------------------------------------------------------------------
def _cell(v):
    if isinstance(v, (list, tuple, dict)):
        return json.dumps(v)
    return v


def _column(vals: list):
    import pyarrow as pa

    nn = [v for v in vals if v is not None]
    if nn and all(isinstance(v, bool) for v in nn):
        return pa.array(vals, pa.bool_())
    if nn and all(isinstance(v, int) and not isinstance(v, bool) for v in nn):
        return pa.array(vals, pa.int64())
    if nn and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in nn):
        return pa.array([None if v is None else float(v) for v in vals], pa.float64())
    if not nn:
        return pa.array(vals, pa.null()) if False else pa.array([None] * len(vals), pa.float64())
    return pa.array([None if v is None else (v if isinstance(v, str) else json.dumps(v)) for v in vals],
                    pa.string())


def gather(out: Path, runs: list[dict], params: Sequence[Param]) -> dict[str, list]:
    """One row per run into ``<out>/sweep.parquet``; returns the columns (name -> list)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows = []
    mkeys: list[str] = []
    for r in runs:
        rd = Path(out) / "runs" / r["id"]
        m = _complete_metrics(rd) or {}
        try:
            rec = json.loads((rd / "sweep_run.json").read_text())
        except (OSError, ValueError):
            rec = {}
        status = rec.get("status")
        if m:   # a complete metrics.json: the run's own status wins (e.g. resumed)
            status = "ok" if m.get("status") == "ok" else "failed"
        row = {"run_id": r["id"]}
        for p in params:
            row[p.key] = r["values"][p.key]
        err = rec.get("error")
        if m and m.get("status") != "ok" and not err:
            err = m.get("reason")
        row.update(status=status or "missing", exit_code=rec.get("exit_code", 0 if m.get("status") == "ok" else None),
                   error=err, finished_after_s=rec.get("finished_after_s"))
        for k, v in m.items():
            if k not in mkeys:
                mkeys.append(k)
            row[f"{k}"] = _cell(v)
        rows.append(row)
    base = ["run_id"] + [p.key for p in params] + ["status", "exit_code", "error", "finished_after_s"]
    cols = base + [k for k in mkeys if k not in base]
    data = {c: [row.get(c) for row in rows] for c in cols}
    arrays = [_column(data[c]) for c in cols]
    table = pa.Table.from_arrays(arrays, names=cols)
    table = table.replace_schema_metadata({"cosim.sweep.params": json.dumps([p.key for p in params]),
                                           "cosim.sweep.metrics": json.dumps(mkeys)})
    with atomic_path(Path(out) / "sweep.parquet") as part:
        pq.write_table(table, part)
    data["_metric_keys"] = mkeys
    data["_params"] = [p.key for p in params]
    return data


# -- report ----------------------------------------------------------------------------------
_SKIP_METRICS = {"step_size_s", "sim_time_s", "steps", "exit_code", "finished_after_s"}


def _numeric(vals):
    out = []
    for v in vals:
        if isinstance(v, bool) or v is None:
            out.append(None)
        elif isinstance(v, (int, float)) and math.isfinite(v):
            out.append(float(v))
        else:
            out.append(None)
    return out


def _colour_range(metric: str) -> dict:
    """A fraction (``*_fraction``) or a utilisation is coloured on the fixed range [0, 1], so
    that 0.9 looks the same on every page; other metrics on their own range."""
    if metric.endswith("_fraction") or "utilisation" in metric:
        return {"zmin": 0.0, "zmax": 1.0}
    return {}


def write_report(out: Path, data: dict, index: dict) -> Path:
    """``<out>/sweep.html`` on the report page shell: self-contained (plotly.js inline once)."""
    import plotly.graph_objects as go
    import plotly.io as pio

    params = data["_params"]
    metrics = [k for k in data["_metric_keys"] if k not in _SKIP_METRICS]
    metrics = [k for k in metrics if any(v is not None for v in _numeric(data.get(k, [])))]
    n = len(data["run_id"])
    figs = []
    grid2 = index["mode"] == "grid" and len(params) == 2
    grid1 = index["mode"] == "grid" and len(params) == 1
    ok = [s == "ok" for s in data["status"]]
    for mk in metrics:
        y = _numeric(data[mk])
        if grid2:
            px, py = params
            xs = list(dict.fromkeys(data[px]))
            ys = list(dict.fromkeys(data[py]))
            z = [[None] * len(xs) for _ in ys]
            text = [[""] * len(xs) for _ in ys]
            for i in range(n):
                xi, yi = xs.index(data[px][i]), ys.index(data[py][i])
                z[yi][xi] = y[i]
                text[yi][xi] = data["status"][i] + ("" if data["error"][i] is None else f": {data['error'][i]}")
            fig = go.Figure(go.Heatmap(x=[str(v) for v in xs], y=[str(v) for v in ys], z=z, text=text,
                                       texttemplate="%{z:.3g}",       # the value in each cell
                                       hovertemplate=f"{px}=%{{x}}<br>{py}=%{{y}}<br>{mk}=%{{z}}<br>%{{text}}"
                                                     "<extra></extra>", colorbar={"title": mk},
                                       **_colour_range(mk)))
            fig.update_xaxes(title=px, type="category")
            fig.update_yaxes(title=py, type="category")
        elif grid1:
            px = params[0]
            fig = go.Figure(go.Scatter(x=data[px], y=y, mode="lines+markers",
                                       text=data["status"], name=mk))
            fig.update_xaxes(title=px)
            fig.update_yaxes(title=mk)
        else:
            from plotly.subplots import make_subplots

            fig = make_subplots(rows=1, cols=len(params), shared_yaxes=True,
                                subplot_titles=[p for p in params])
            for j, p in enumerate(params):
                fig.add_trace(go.Scatter(x=data[p], y=y, mode="markers", name=p, showlegend=False,
                                         marker={"color": ["#1f77b4" if o else "#d62728" for o in ok]},
                                         text=data["run_id"]), row=1, col=j + 1)
                fig.update_xaxes(title=p, row=1, col=j + 1)
            fig.update_yaxes(title=mk, row=1, col=1)
        fig.update_layout(title=mk, height=380, margin={"l": 60, "r": 20, "t": 50, "b": 50})
        figs.append(fig)

    from cosim.report.html import render_page

    parts = [pio.to_html(fig, include_plotlyjs=False, full_html=False, config={"displaylogo": False})
             for fig in figs]
    head = ["run_id"] + params + ["status", "exit_code", "error"]
    rows = [{"cls": "ok" if data["status"][i] == "ok" else "bad", "cells": [str(data[c][i]) for c in head]}
            for i in range(n)]
    by: dict[str, int] = {}
    for s in data["status"]:
        by[s] = by.get(s, 0) + 1
    summary = ", ".join(f"{v} {k}" for k, v in by.items())
    doc = render_page("sweep.html.j2", f"Sweep: {index['scenario_name']}",
                      scenario_name=index["scenario_name"], mode=index["mode"], seed=index["seed"],
                      samples=index.get("samples"), n_runs=n, summary=summary, grid=list(index["grid"]),
                      sets=" ".join(index["sets"]), stop_time=index["stop_time"], figures=parts,
                      head=head, rows=rows)
    p = Path(out) / "sweep.html"
    return write_atomic(p, doc, encoding="utf-8")


# -- throughput -------------------------------------------------------------------------------
#: goals of ``cosim sweep --throughput`` on the pool: runs/s per worker against one run's
#: simulation (1 / its ``wall_time_s``), and two workers against one
GOAL_PER_WORKER = 0.8
GOAL_TWO_WORKERS = 1.8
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
    average before and after.
    """
    import statistics
    import tempfile

    if backend not in BACKENDS:
        raise InputError(f"--backend: expected one of {', '.join(BACKENDS)}, got {backend!r}")
    res: dict[str, Any] = {"workers": {}, "repeat": max(1, int(repeat)), "passes": [],
                           "backend": backend, "load": [os.getloadavg()[0]]}
    base = Path(out) if out is not None else Path(tempfile.mkdtemp(prefix="cosim_sweep_tp_"))
    scen = _resolve_scenario(scenario)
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
                from cosim.pool import WorkerPool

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
    res["out"] = str(base)
    return res


if __name__ == "__main__":
    if len(sys.argv) >= 4 and sys.argv[1] == "--child":
        from cosim.process import exit_process

        exit_process(_child_main(sys.argv[2:]))
    print("usage: python -m cosim.sweeps --child SCENARIO OUT [key=value ...]", file=sys.stderr)
    sys.exit(2)
