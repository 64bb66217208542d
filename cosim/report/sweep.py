"""The sweep's page ``<out>/sweep.html``, laid out as the run's report is (docs/design.md, The
report): first each run's verdict and its failed criteria with how far beyond their bounds they
ended; then each criterion's metric against the swept parameters with the criterion's bounds
drawn (a line over a one-parameter grid, a heat map over a two-parameter grid, scatters
otherwise); the other metrics; the timings last. Self-contained, plotly.js embedded once; a
sweep of more runs than pixel columns is drawn as the min/max envelope over them.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from cosim.atomic import write_atomic

__all__ = ["write_sweep_page", "TIMINGS"]

#: the timings, drawn last
TIMINGS = ("wall_time_s", "realtime_factor", "setup_wall_s", "finished_after_s")
_SKIP_METRICS = {"step_size_s", "sim_time_s", "steps", "exit_code", "verdict", "criteria",
                 "status", *TIMINGS}
_PASS, _FAIL, _NONE = "#2ca02c", "#d62728", "#7f7f7f"
#: rows of a table on the page; the rest are in sweep.parquet (the failed runs come first)
TABLE_ROWS = 200


def _numeric(vals) -> list[float | None]:
    out = []
    for v in vals:
        if isinstance(v, str) and v.startswith("["):
            try:
                v = json.loads(v)
            except ValueError:
                v = None
        if isinstance(v, list):
            nums = [x for x in v if isinstance(x, (int, float)) and not isinstance(x, bool)
                    and math.isfinite(x)]
            v = max(nums) if nums else None
        if isinstance(v, bool) or v is None or not isinstance(v, (int, float)) or not math.isfinite(v):
            out.append(None)
        else:
            out.append(float(v))
    return out


def _criteria(cell: Any) -> list[dict]:
    if isinstance(cell, str):
        try:
            cell = json.loads(cell)
        except ValueError:
            return []
    return [r for r in cell or [] if isinstance(r, dict)]


def _colour_range(metric: str) -> dict:
    """A fraction (``*_fraction``) or a utilisation is coloured on the fixed range [0, 1], so
    that 0.9 looks the same on every page; other metrics on their own range."""
    if metric.endswith("_fraction") or "utilisation" in metric:
        return {"zmin": 0.0, "zmax": 1.0}
    return {}


def _verdict_rows(data: dict, params: list[str]) -> list[dict]:
    """Per run: its parameters, status, verdict and failed criteria in words, failed runs first."""
    from cosim.results.criteria import describe, margin, margin_words

    rows = []
    for i, rid in enumerate(data["run_id"]):
        crit = _criteria(data.get("criteria", [None] * len(data["run_id"]))[i])
        failed = [r for r in crit if not r.get("passed")]
        scored = sorted(((margin(r), r) for r in crit if margin(r) is not None), key=lambda x: x[0])
        worst = f"{scored[0][0]:+.3g} ({scored[0][1]['metric']})" if scored else ""
        status = data["status"][i]
        verdict = (data.get("verdict") or [None] * len(data["run_id"]))[i]
        why = "; ".join(f"{describe(r).rsplit(' (', 1)[0]} ({margin_words(r) or 'failed'})" for r in failed)
        if status != "ok":
            why = (data["error"][i] or "failed") + ("; " + why if why else "")
        rows.append({"cls": "ok" if status == "ok" and verdict != "fail" else "bad",
                     "cells": [rid] + [_fmt(data[p][i]) for p in params] +
                              [status, verdict or "not judged",
                               worst, why or "none"],
                     "failed": bool(failed) or status != "ok"})
    rows.sort(key=lambda r: not r["failed"])
    return rows


def _fmt(v: Any) -> str:
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def _bounds(data: dict, metric: str) -> list[tuple[str, float]]:
    """The criterion's bounds on ``metric`` (the first run that has it): ``[("min"|"max", b)]``."""
    for cell in data.get("criteria") or []:
        for r in _criteria(cell):
            if r.get("metric") == metric:
                return [(s, float(r[s])) for s in ("min", "max") if isinstance(r.get(s), (int, float))]
    return []


def _passed(data: dict, metric: str) -> list[bool | None]:
    out = []
    for cell in data.get("criteria") or [None] * len(data["run_id"]):
        row = next((r for r in _criteria(cell) if r.get("metric") == metric), None)
        out.append(None if row is None else bool(row.get("passed")))
    return out


def _thin(x: list, y: list) -> np.ndarray:
    """Indices of the runs to draw: all of them, or per pixel column of the swept parameter the
    runs of the lowest and highest value (the report's envelope)."""
    from cosim.report.figure import PIXEL_COLUMNS, _envelope_index

    n = len(y)
    if n <= 2 * PIXEL_COLUMNS + 2:
        return np.arange(n)
    try:
        order = np.argsort(np.asarray(x, float), kind="stable")
    except (TypeError, ValueError):
        order = np.arange(n)
    yy = np.asarray([np.nan if v is None else v for v in y], float)[order]
    return order[_envelope_index(n, yy, PIXEL_COLUMNS)]


def _figure(data: dict, index: dict, metric: str, bounds: list[tuple[str, float]]):
    from cosim.report.figure import Figure, layout, typed

    params = data["_params"]
    y = _numeric(data[metric])
    n = len(data["run_id"])
    passed = _passed(data, metric) if bounds else [None] * n
    colours = [_NONE if p is None else (_PASS if p else _FAIL) for p in passed]
    title = metric + (" with its criterion's bounds" if bounds else "")
    if index["mode"] == "grid" and len(params) == 2:
        px, py = params
        xs = list(dict.fromkeys(data[px]))
        ys = list(dict.fromkeys(data[py]))
        z = [[None] * len(xs) for _ in ys]
        text = [[""] * len(xs) for _ in ys]
        for i in range(n):
            xi, yi = xs.index(data[px][i]), ys.index(data[py][i])
            z[yi][xi] = y[i]
            mark = "" if passed[i] is None else (" (pass)" if passed[i] else " (FAIL)")
            text[yi][xi] = data["status"][i] + mark + ("" if data["error"][i] is None else f": {data['error'][i]}")
        fig = Figure(1, height=380)
        fig.add({"type": "heatmap", "x": [str(v) for v in xs], "y": [str(v) for v in ys], "z": z, "text": text,
                 "texttemplate": "%{z:.3g}", "colorbar": {"title": {"text": metric}},
                 "hovertemplate": f"{px}=%{{x}}<br>{py}=%{{y}}<br>{metric}=%{{z}}<br>%{{text}}<extra></extra>",
                 **_colour_range(metric)})
        fig.xaxis(title={"text": px}, type="category")
        fig.yaxis(1, title={"text": py}, type="category")
        note = ", ".join(f"{metric} {'≥' if s == 'min' else '≤'} {b:g}" for s, b in bounds) or None
        return layout(fig, title), (f"criterion: {note}; the cells' hover says which runs pass" if note else None)
    cols = params if not (index["mode"] == "grid" and len(params) == 1) else params[:1]
    fig = Figure(1, height=300)
    for j, p in enumerate(cols):
        keep = _thin(data[p], y)
        xv = [data[p][i] for i in keep]
        numeric_x = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in xv)
        tr = {"type": "scatter", "mode": "lines+markers" if len(cols) == 1 and index["mode"] == "grid" else "markers",
              "name": p, "x": typed(xv) if numeric_x else [str(v) for v in xv],
              "y": typed([np.nan if y[i] is None else y[i] for i in keep]),
              "text": [data["run_id"][i] for i in keep], "line": {"color": "#1f77b4", "width": 1},
              "marker": {"color": [colours[i] for i in keep], "size": 8}}
        if j:
            tr["xaxis"] = f"x{j + 1}"
        fig.add(tr)
    if len(cols) > 1:        # one panel per parameter, side by side on one y axis
        w = 1.0 / len(cols)
        for j, p in enumerate(cols):
            key = "xaxis" if j == 0 else f"xaxis{j + 1}"
            fig._axes[key] = {**fig._axes.get("xaxis", {}), "domain": [j * w + 0.02, (j + 1) * w - 0.02],
                              "anchor": "y", "title": {"text": p}}
            fig._axes[key].pop("matches", None)
    else:
        fig.xaxis(title={"text": cols[0]})
    for side, b in bounds:
        fig.hline(b, color="orange", dash="dash", text=f"criterion {'≥' if side == 'min' else '≤'} {b:g}")
    fig.yaxis(1, title={"text": metric})
    fig.layout["hovermode"] = "closest"
    return layout(fig, title), ("green: the run meets this criterion, red: it does not" if bounds else None)


def write_sweep_page(out: Path, data: dict, index: dict) -> Path:
    """``<out>/sweep.html`` from the table :func:`cosim.sweeps.table.gather` returns."""
    from cosim.report.html import figure_html, render_page

    params = data["_params"]
    n = len(data["run_id"])
    keys = [k for k in data["_metric_keys"] if k not in _SKIP_METRICS]
    keys = [k for k in keys if any(v is not None for v in _numeric(data.get(k, [])))]
    judged = [k for k in keys if _bounds(data, k)]
    other = [k for k in keys if k not in judged]
    timings = [k for k in TIMINGS if k in data and any(v is not None for v in _numeric(data[k]))]
    sections = []
    for group, names in (("criteria", judged), ("other", other), ("timings", timings)):
        for k in names:
            fig, note = _figure(data, index, k, _bounds(data, k) if group == "criteria" else [])
            sections.append({"group": group, "id": f"m-{k}", "title": fig.title, "note": note,
                             "html": figure_html(fig, f"plot-m-{k}", "now" if group == "criteria" else "later")})
    by: dict[str, int] = {}
    for s in data["status"]:
        by[s] = by.get(s, 0) + 1
    verdicts: dict[str, int] = {}
    for v in data.get("verdict") or []:
        verdicts[v or "not judged"] = verdicts.get(v or "not judged", 0) + 1
    summary = ", ".join(f"{v} {k}" for k, v in by.items()) + \
        ("; verdicts: " + ", ".join(f"{v} {k}" for k, v in verdicts.items()) if verdicts else "")
    head = ["run_id"] + params + ["status", "exit_code", "error"]
    rows = [{"cls": "ok" if data["status"][i] == "ok" else "bad", "cells": [str(data[c][i]) for c in head]}
            for i in range(min(n, TABLE_ROWS))]
    verdict_rows = _verdict_rows(data, params)
    doc = render_page("sweep.html.j2", f"Sweep: {index['scenario_name']}",
                      scenario_name=index["scenario_name"], mode=index["mode"], seed=index["seed"],
                      samples=index.get("samples"), n_runs=n, summary=summary, grid=list(index["grid"]),
                      sets=" ".join(index["sets"]), stop_time=index["stop_time"],
                      verdict_head=["run"] + params + ["status", "verdict", "worst margin", "failed criteria"],
                      verdict_rows=verdict_rows[:TABLE_ROWS], sections=sections, head=head, rows=rows,
                      more=max(0, n - TABLE_ROWS))
    p = Path(out) / "sweep.html"
    return write_atomic(p, doc, encoding="utf-8")
