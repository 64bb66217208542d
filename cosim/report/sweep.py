"""The sweep's page ``<out>/sweep.html``, on the report page shell: self-contained (plotly.js
inline once): a heatmap of each metric over a two-parameter grid, a line over a one-parameter
grid, scatters otherwise."""
from __future__ import annotations

import math
from pathlib import Path

from cosim.atomic import write_atomic

__all__ = ["write_sweep_page"]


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


def write_sweep_page(out: Path, data: dict, index: dict) -> Path:
    """``<out>/sweep.html`` from the table :func:`cosim.sweeps.table.gather` returns."""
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
