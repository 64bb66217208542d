"""The sweep's table: one row per run into ``<out>/sweep.parquet`` (``run_id``, the parameters,
``status``, ``exit_code``, ``error``, ``finished_after_s`` and every ``metrics.json`` key, lists and
mappings as JSON text)."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Sequence

from cosim.atomic import atomic_path
from cosim.sweeps.grid import Param

__all__ = ["complete_metrics", "gather"]


def complete_metrics(run_dir: Path) -> dict | None:
    p = run_dir / "metrics.json"
    try:
        d = json.loads(p.read_text())
    except (OSError, ValueError):
        return None
    # "running": the process died before it finished writing; the run is redone
    return d if isinstance(d, dict) and d.get("status") not in (None, "running") else None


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
        m = complete_metrics(rd) or {}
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
