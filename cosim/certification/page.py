"""``<out>/certify.html``, on the report's shell and plot machinery (:mod:`cosim.report`): first
the verdict with its confidence bound; then each criterion's margins over the samples, and the
failure region over the two most influential parameters (a scatter coloured by the run margin);
then the worst case's force against F_d (its run folder's results, the run report's plot); the
table of samples last."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from cosim.atomic import write_atomic
from cosim.certification.sensitivity import ranked

__all__ = ["write_certify_page", "TABLE_ROWS"]

TABLE_ROWS = 300      #: rows of the samples' table on the page (all of them in the parquet)
#: run margin colours: red beyond a bound, grey at it, green inside
_SCALE = [[0.0, "#d62728"], [0.5, "#e8e8e8"], [1.0, "#2ca02c"]]


def _short(key: str) -> str:
    return key.split(".parameters.")[-1]


def _margins_figure(result: dict, table):
    from cosim.report.figure import Figure, layout

    crits = [c for c in result["criteria"] if c["worst_margin"] is not None]
    crits.sort(key=lambda c: c["worst_margin"])
    fig = Figure(1, height=max(320, 22 * len(crits) + 120))
    for c in crits:
        ms = np.asarray(table[f"margin:{c['metric']}"], float)
        fig.add({"type": "box", "x": [float(v) for v in ms if np.isfinite(v)], "name": c["metric"],
                 "orientation": "h", "boxpoints": "outliers", "marker": {"size": 3},
                 "line": {"width": 1, "color": "#1f77b4"}, "fillcolor": "rgba(31,119,180,0.2)",
                 "hovertemplate": f"{c['metric']}<br>margin %{{x:.3g}}<extra></extra>"})
    fig.layout["showlegend"] = False
    fig.xaxis(title={"text": "margin (0 at the bound, > 0 inside, in units of the bound)"})
    fig.layout["shapes"] = [{"type": "line", "x0": 0, "x1": 0, "yref": "paper", "y0": 0, "y1": 1,
                             "line": {"color": "red", "dash": "dash", "width": 1}}]
    fig.yaxis(1, automargin=True)
    return layout(fig, "Each criterion's margin over the samples (worst first)")


def _region_figure(result: dict, table, keys: list[str]):
    from cosim.report.figure import Figure, layout

    fig = Figure(1, height=460)
    m = np.asarray(table["margin"], float)
    lim = float(np.nanmax(np.abs(m))) if np.isfinite(m).any() else 1.0
    x = table[keys[0]].tolist()
    y = table[keys[1]].tolist() if len(keys) > 1 else m.tolist()
    fig.add({"type": "scatter", "mode": "markers", "name": "samples", "x": x, "y": y,
             "text": table["run_id"].tolist(),
             "marker": {"color": m.tolist(), "colorscale": _SCALE, "cmin": -lim, "cmax": lim,
                        "size": 8, "line": {"width": [1.5 if not ok else 0 for ok in table["met"]],
                                            "color": "black"},
                        "colorbar": {"title": {"text": "run margin"}}},
             "hovertemplate": "%{text}<br>x %{x:.4g}<br>y %{y:.4g}<br>margin %{marker.color:.3g}<extra></extra>"})
    fal = (result.get("falsification") or {}).get("worst")
    if fal:
        fy = fal["parameters"][keys[1]] if len(keys) > 1 else fal["margin"]
        fig.add({"type": "scatter", "mode": "markers", "x": [fal["parameters"][keys[0]]], "y": [fy],
                 "name": "falsification's worst", "marker": {"symbol": "x", "size": 14, "color": "black"}})
    fig.xaxis(title={"text": _short(keys[0])})
    fig.yaxis(1, title={"text": _short(keys[1]) if len(keys) > 1 else "run margin"})
    fig.layout["hovermode"] = "closest"
    return layout(fig, "The failure region over the most influential parameters (colour: run margin; "
                       "outlined: a sample failing a criterion)")


def write_certify_page(out: Path, result: dict, table) -> Path:
    """``<out>/certify.html`` from :func:`cosim.certification.certify`'s result and samples table."""
    from cosim.report.html import figure_html, render_page

    sections = []
    if len(table) and table["margin"].notna().any():
        sections.append({"id": "margins", "title": "Margins per criterion",
                         "html": figure_html(_margins_figure(result, table), "plot-margins")})
        keys = [k for k in ranked(result.get("sensitivity") or {}) if k in table.columns] or \
            [k for k in result["uncertainty"] if k in table.columns]
        if keys:
            sections.append({"id": "region", "title": "Failure region",
                             "html": figure_html(_region_figure(result, table, keys[:2]), "plot-region")})
    worst = result.get("worst")
    fal = (result.get("falsification") or {}).get("worst")
    show = fal if fal and worst and fal["margin"] < worst["margin"] else worst
    force_html, force_note = None, None
    if show:
        try:
            from cosim.report.data import load_run
            from cosim.report.key_plots import force_against_desired

            fig, force_note = force_against_desired(load_run(show["run"]))
            force_html = figure_html(fig, "plot-worst-force", "later") if fig is not None else force_note
        except Exception as exc:  # noqa: BLE001 - a run without results: the page says so
            force_note = f"no force trace: {type(exc).__name__}: {exc}"
    keys = [k for k in list(result["uncertainty"]) + list(result["seeds"]) if k in table.columns]
    head = ["run", *map(_short, keys), "status", "met", "margin", "worst criterion"]
    order = table.sort_values("margin", na_position="first") if len(table) else table
    rows = []
    for _, r in order.head(TABLE_ROWS).iterrows():
        rows.append({"cls": "ok" if r["met"] else "bad",
                     "cells": [r["run_id"], *[f"{r[k]:.6g}" if isinstance(r[k], float) else str(r[k]) for k in keys],
                               r["status"], "yes" if r["met"] else "no",
                               "" if r["margin"] is None or r["margin"] != r["margin"] else f"{r['margin']:+.3g}",
                               r["worst_criterion"] or ""]})
    doc = render_page("certify.html.j2", f"Certification: {result['scenario']}", r=result,
                      sections=sections, shown=show, shown_is_falsified=show is fal and fal is not None,
                      force_html=force_html, force_note=force_note, head=head, rows=rows,
                      more=max(0, len(table) - TABLE_ROWS), short=_short)
    return write_atomic(Path(out) / "certify.html", doc, encoding="utf-8")
