"""A certification's samples as a table and their summary: how many met every criterion, the
Clopper-Pearson bound, each criterion's fraction and worst margin, the worst sample.

The table (pandas DataFrame, one row per run): ``run_id``, each uncertain key and seed (column =
dotted key), ``status``, ``verdict``, ``met`` (bool: the run completed and met every criterion),
``margin`` (the run's, :func:`cosim.results.criteria.run_margin`), ``worst_criterion``, one
``margin:<metric>`` column per criterion, ``run`` (the run folder), ``wall_time_s`` and ``setup_wall_s``.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Sequence

from cosim.certification.bound import lower_bound
from cosim.certification.distributions import set_text

__all__ = ["read_samples", "summarise", "criterion_margins", "replay_command"]


def criterion_margins(rows: Sequence[dict] | None) -> dict[str, tuple[float | None, bool]]:
    """``metric -> (margin, passed)`` of a run's criterion rows (the worst of a metric judged
    twice); a failing criterion without a number has the unmeasured margin."""
    from cosim.results.criteria import UNMEASURED_MARGIN, margin

    out: dict[str, tuple[float | None, bool]] = {}
    for r in rows or []:
        m = margin(r)
        if m is None and not r.get("passed"):
            m = UNMEASURED_MARGIN
        key = r.get("metric")
        old = out.get(key)
        if old is None or (m is not None and (old[0] is None or m < old[0])):
            out[key] = (m, bool(r.get("passed")) and (old is None or old[1]))
        elif old is not None:
            out[key] = (old[0], old[1] and bool(r.get("passed")))
    return out


def read_samples(folder: Path, runs: list[dict], keys: Sequence[str]):
    """The table of the runs in a sweep folder (each run's ``metrics.json``, its record)."""
    import pandas as pd

    from cosim.results.criteria import run_margin

    rows = []
    for r in runs:
        rd = Path(folder) / "runs" / r["id"]
        try:
            m = json.loads((rd / "metrics.json").read_text())
        except (OSError, ValueError):
            m = {}
        try:
            rec = json.loads((rd / "sweep_run.json").read_text())
        except (OSError, ValueError):
            rec = {}
        crit = m.get("criteria") if isinstance(m.get("criteria"), list) else None
        status = ("ok" if m.get("status") == "ok" else "failed") if m.get("status") not in (None, "running") \
            else (rec.get("status") or "missing")
        if status == "ok" and rec.get("status") not in (None, "ok"):
            status = rec["status"]
        margins = criterion_margins(crit)
        rm = m.get("margin") if isinstance(m.get("margin"), (int, float)) else run_margin(crit)
        worst = min((k for k, (v, _) in margins.items() if v is not None),
                    key=lambda k: margins[k][0], default=None)
        row: dict[str, Any] = {"run_id": r["id"], **{k: r["values"][k] for k in keys},
                               "status": status, "verdict": m.get("verdict"),
                               "met": status == "ok" and m.get("verdict") == "pass",
                               "margin": rm, "worst_criterion": worst,
                               "error": rec.get("error") or (m.get("reason") if status != "ok" else None),
                               "run": str(rd), "wall_time_s": m.get("wall_time_s"),
                               "setup_wall_s": m.get("setup_wall_s")}
        for k, (v, passed) in margins.items():
            row[f"margin:{k}"] = v
            row[f"passed:{k}"] = passed
        rows.append(row)
    return pd.DataFrame(rows)


def replay_command(scenario: str, sets: Sequence[str], values: dict, stop_time: float | None) -> str:
    """The ``cosim run`` command that repeats one run (its parameters and the fixed overrides)."""
    import shlex

    parts = ["cosim", "run", str(scenario)]
    for s in list(sets) + [f"{k}={set_text(v)}" for k, v in values.items()]:
        parts += ["--set", s]
    if stop_time is not None:
        parts += ["--stop-time", repr(float(stop_time))]
    return " ".join(shlex.quote(p) for p in parts)


def _num(v) -> float | None:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else None


def summarise(table, *, confidence: float, scenario: str, sets: Sequence[str],
              stop_time: float | None, folder: Path) -> dict:
    """``samples``, ``met``, ``fraction_met``, ``confidence``, ``lower_bound``, ``crashed``,
    ``criteria`` (per criterion: ``fraction_met``, ``lower_bound``, ``worst_margin``) and
    ``worst`` (``margin``, ``criterion``, ``parameters``, ``run``, ``replay``)."""
    n = len(table)
    met = int(table["met"].sum()) if n else 0
    crashed = int((table["status"] != "ok").sum()) if n else 0
    crit = []
    for c in [c[len("passed:"):] for c in table.columns if c.startswith("passed:")]:
        if c == "status":
            continue
        passed = table[f"passed:{c}"]
        # a run without the criterion's row (it crashed before judging) has not met it
        k = int(sum(bool(p is True or p == 1) and s == "ok" for p, s in zip(passed, table["status"])))
        ms = [_num(v) for v in table[f"margin:{c}"]]
        ms = [v for v in ms if v is not None]
        crit.append({"metric": c, "met": k, "fraction_met": k / n, "lower_bound": lower_bound(k, n, confidence),
                     "worst_margin": min(ms) if ms else None,
                     "median_margin": sorted(ms)[len(ms) // 2] if ms else None})
    keys = [c for c in table.columns if c not in _NOT_PARAMS and ":" not in c]
    worst = None
    margins = [(_num(v), i) for i, v in enumerate(table["margin"])] if n else []
    margins = [(v, i) for v, i in margins if v is not None]
    if margins:
        v, i = min(margins)
        row = table.iloc[i]
        values = {k: _plain(row[k]) for k in keys}
        worst = {"margin": v, "criterion": row["worst_criterion"], "run_id": row["run_id"],
                 "parameters": values, "run": row["run"], "met": bool(row["met"]),
                 "replay": replay_command(scenario, sets, values, stop_time)}
    return {"samples": n, "met": met, "fraction_met": met / n if n else None,
            "confidence": confidence, "lower_bound": lower_bound(met, n, confidence) if n else None,
            "crashed": crashed, "criteria": crit, "worst": worst, "folder": str(folder),
            "margin_min": worst["margin"] if worst else None}


_NOT_PARAMS = {"run_id", "status", "verdict", "met", "margin", "worst_criterion", "error", "run",
               "wall_time_s", "setup_wall_s"}


def _plain(v):
    """A NumPy scalar as the Python number it is (JSON, ``--set``)."""
    if hasattr(v, "item"):
        return v.item()
    return v
