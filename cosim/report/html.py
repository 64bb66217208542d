"""Self-contained HTML reports: one file, plotly.js embedded once, opens offline.

The run's page is laid out by importance (docs/design.md, The report): the status and the
verdict with each criterion and how far inside or outside its bound it ended, the stability
prediction in words, the key plots (:data:`cosim.report.key_plots.KEY_PLOTS`), then the detail
plots and the tables. Display traces are envelopes; the full data stays in results.parquet.
"""
from __future__ import annotations

import datetime as _dt
import json
import math
import re
from pathlib import Path
from typing import Any, Sequence

import jinja2
from markupsafe import Markup

from cosim.atomic import write_atomic
from cosim.errors import InputError
from cosim.results.columns import flatten
from cosim.results.metrics.definitions import METRIC_KEYS, METRICS
from cosim.results.out_file import output_file
from cosim.report import plots
from cosim.report.bundle import plotly_script
from cosim.report.data import RunData, load_run
from cosim.report.figure import PIXEL_COLUMNS, display_columns, to_json
from cosim.report.key_plots import FIRST_SCREEN, KEY_PLOTS
from cosim.report.prediction import in_words as prediction_words, panel as prediction_panel

TEMPLATE_DIR = Path(__file__).resolve().parents[1] / "templates"

#: the report's unit and one line for each metric, from their definitions
METRIC_UNITS = {m.key: m.unit for m in METRICS if m.unit}
METRIC_HELP = {m.key: m.summary for m in METRICS}
NOT_RECORDED = "not recorded"
PROVENANCE_PACKAGES = ("numpy", "scipy", "fmpy", "exudyn", "casadi", "pythonfmu", "control",
                       "pyarrow", "plotly", "jinja2", "pyyaml", "typer")
#: what a stats.json value of ``{}`` means, by key
EMPTY_STATS = {"energy_residual_J": "none: no power bonds declared (the residual is per bond)",
               "energy_residual_signed_J": "none: no power bonds declared (the residual is per bond)",
               "component_steps": "none recorded"}


def _env() -> jinja2.Environment:
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(TEMPLATE_DIR)),
                             autoescape=jinja2.select_autoescape(["html", "j2"]),
                             undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True)
    env.filters["fmt"] = fmt
    return env


def fmt(v: Any) -> str:
    """A value for a table cell."""
    if v is None:
        return "null"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        if not math.isfinite(v):
            return str(v)
        return f"{v:.6g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(fmt(x) for x in v) + "]"
    if isinstance(v, dict):
        return json.dumps(v, default=str)
    return str(v)


def figure_html(fig, div_id: str, when: str = "now") -> Markup:
    """The figure's div and its JSON, drawn by the page shell's script in page order: ``now``
    before the page's load event, ``later`` after it (``_base.html.j2``)."""
    spec = fig.spec()
    return Markup('<div id="%s" class="plotly-graph-div" style="height:%dpx; width:100%%;"></div>'
                  '<script type="application/json" class="cosim-figure" data-div="%s" data-draw="%s">') % (
        div_id, int(fig.height), div_id, when) + Markup(to_json(spec)) + Markup("</script>")


def _entries(builders):
    """``(id, title, build)`` of plot entries: :mod:`cosim.report.key_plots` entries (left out
    where the run lacks their signals: ``shown``) or ``(id, title, build)`` tuples."""
    for b in builders:
        if isinstance(b, tuple):
            yield b
        else:
            yield b.id, b.title, b.build


def _sections(builders, *args, prefix: str = "", skip=None, when: str = "now") -> list[dict[str, Any]]:
    out = []
    for key, default_title, fn in _entries(builders):
        if skip is not None and skip(key):
            continue
        try:
            fig, note = fn(*args)
        except Exception as exc:  # a plot must never break the report
            fig, note = None, f"plot failed: {type(exc).__name__}: {exc}"   # text: the template escapes it
        title = (getattr(fig, "title", None) if fig is not None else None) or default_title
        warn = bool(note) and (str(note).startswith(("not shown", "plot failed")) or fig is None)
        out.append({"id": prefix + key, "title": title, "note": note, "note_cls": "note" if warn else "info",
                    "html": figure_html(fig, f"plot-{prefix}{key}", when) if fig is not None else None})
    return out


def _detail_sections(run: RunData) -> list[dict[str, Any]]:
    with display_columns(plots.DETAIL_COLUMNS):
        return _sections(plots.DETAIL_PLOTS, run, when="later")


def _key_sections(run: RunData) -> list[dict[str, Any]]:
    shown = [k for k in KEY_PLOTS if k.shown(run)]
    return (_sections(shown[:FIRST_SCREEN], run) +
            _sections(shown[FIRST_SCREEN:], run, when="later"))


def _metric_rows(metrics: dict[str, Any] | None) -> list[dict[str, str]]:
    metrics = metrics or {}
    keys = list(METRIC_KEYS) + [k for k in metrics if k not in METRIC_KEYS and k != "prediction"]
    def value(k):
        if k not in metrics:
            return "missing"
        if k == "force_settle_time_s" and metrics[k] == []:
            return "no setpoint change"
        return fmt(metrics[k])

    return [{"key": k, "value": value(k), "unit": METRIC_UNITS.get(k, ""), "help": METRIC_HELP.get(k, "")}
            for k in keys]


def _stat_rows(run: RunData) -> list[tuple[str, str]]:
    st = run.stats or {}
    m = run.metrics or {}
    rows = []
    for key in ("status", "master", "step_size_s", "sim_time_s", "wall_time_s", "realtime_factor",
                "steps", "rejected_steps"):
        v = st.get(key, m.get(key))
        rows.append((key, fmt(v) if (key in st or key in m) else NOT_RECORDED))
    for key, v in st.items():
        if key in {r[0] for r in rows} or key == "provenance":
            continue
        if isinstance(v, dict) and not v:
            rows.append((key, EMPTY_STATS.get(key, "none")))
        elif isinstance(v, dict):
            for k2, v2 in flatten(v, key).items():
                rows.append((k2, fmt(v2)))
        else:
            rows.append((key, fmt(v)))
    return rows


def _parameter_rows(run: RunData) -> list[tuple[str, str, str, str]]:
    """``(key, value, unit, source)``: the resolved scenario, flattened (source ``scenario``, or
    what a component names for a value it also derives), and after each component's parameters
    the values its block takes from elsewhere (provenance.json's ``parameters``, a datasheet)."""
    prov = run.provenance if isinstance(run.provenance, dict) else {}
    derived = prov.get("parameters") if isinstance(prov.get("parameters"), dict) else {}
    derived = {str(k): d for k, d in derived.items() if isinstance(d, dict)}
    rows, last = [], {}
    for k, v in (flatten(run.scenario).items() if run.scenario else ()):
        d = derived.get(k, {})
        rows.append((k, fmt(v), str(d.get("unit", "")), str(d.get("source", "scenario"))))
        if ".parameters." in k:
            last[k.split(".parameters.")[0]] = len(rows)
    extra: dict[int, list] = {}
    shown = {r[0] for r in rows}
    for k, d in derived.items():
        if k in shown:
            continue
        at = last.get(k.split(".parameters.")[0], len(rows))
        extra.setdefault(at, []).append((k, fmt(d.get("value")), str(d.get("unit", "")),
                                         str(d.get("source", ""))))
    for at in sorted(extra, reverse=True):
        rows[at:at] = extra[at]
    return rows


def _provenance_rows(run: RunData) -> list[tuple[str, str]]:
    prov = run.provenance
    if not prov:
        return []
    # the parameters' sources are shown in the parameter table
    rows = [(k, fmt(v)) for k, v in flatten(prov).items() if not k.startswith("parameters.")]
    pk = prov.get("packages") if isinstance(prov, dict) else None
    if isinstance(pk, dict):
        lower = {str(k).lower() for k in pk}
        rows += [(f"packages.{p}", NOT_RECORDED) for p in PROVENANCE_PACKAGES if p not in lower]
    return rows


def _banner(run: RunData) -> dict[str, str]:
    status = run.status
    if status is None:
        return {"cls": "unknown", "text": "status not recorded"}
    if status.lower() in ("ok", "success", "succeeded", "passed"):
        return {"cls": "ok", "text": f"run status: {status}"}
    text = f"run {status.upper()}"
    f = run.failure
    if f:
        if f.get("time_s") is not None:
            text += f" at t = {fmt(f['time_s'])} s"
        if f.get("component"):
            text += f" in component {f['component']}"
        if f.get("message"):
            text += f": {f['message']}"
    return {"cls": "failed", "text": text}


def _verdict(run: RunData) -> dict[str, Any] | None:
    """The criteria banner: the verdict and one line per criterion, failed ones first, each with
    how far inside (or outside) its bound the run ended; ``None`` without criteria."""
    from cosim.results.criteria import describe, margin, margin_words

    m = run.metrics or {}
    verdict = m.get("verdict")
    if verdict not in ("pass", "fail"):
        return None
    rows = [r for r in (m.get("criteria") or []) if isinstance(r, dict)]
    lines = [{"passed": bool(r.get("passed")), "text": describe(r), "margin": margin_words(r),
              "why": r.get("why") or ""} for r in rows]
    lines.sort(key=lambda r: r["passed"])      # failed first, each group in the scenario's order
    failed = [r for r in lines if not r["passed"]]
    # the criteria that held by the least, in units of their bounds (a bound of 0 has no unit
    # to scale by, so those come after)
    held = sorted((r for r in rows if r.get("passed") and margin(r) is not None),
                  key=lambda r: (all(not r.get(s) for s in ("min", "max")), margin(r)))
    closest = [f"{r['metric']} ({margin_words(r)})" for r in held[:3]]
    return {"verdict": verdict, "cls": "ok" if verdict == "pass" else "failed",
            "text": f"acceptance criteria: {verdict.upper()} "
                    f"({sum(r['passed'] for r in lines)} of {len(lines)} hold"
                    + (f"; failed: {', '.join(str(r.get('metric')) for r in rows if not r.get('passed'))}"
                       if failed else "") + ")",
            "failed": failed, "passed": [r for r in lines if r["passed"]], "closest": closest}


def _safety_lines(run: RunData) -> list[str]:
    """One line per safety breach recorded in ``metrics.json`` (``safety_events``)."""
    ev = (run.metrics or {}).get("safety_events") or []
    out = []
    for e in ev if isinstance(ev, list) else []:
        if not isinstance(e, dict):
            continue
        op = ">" if e.get("limit") == "max" else "<"
        out.append(f"SAFETY {str(e.get('action', '?')).upper()} at t = {fmt(e.get('time_s'))} s: "
                   f"{e.get('signal')} = {fmt(e.get('value'))} {op} {e.get('limit')} {fmt(e.get('bound'))}")
    return out


def _scenario_title(run: RunData) -> str:
    sc = run.scenario or {}
    for k in ("name", "scenario", "title"):
        if isinstance(sc.get(k), str):
            return sc[k]
    return run.run_dir.resolve().name


def _column_rows(run: RunData) -> list[tuple[str, str, str]]:
    return [(k, run.units.get(k, ""), run.descriptions.get(k, "")) for k in run.columns]


def _common(title: str, bundle: str = "cartesian") -> dict[str, Any]:
    return {"title": title, "plotlyjs": plotly_script(bundle),
            "generated": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC"),
            "not_recorded": NOT_RECORDED}


def render_page(template: str, title: str, **ctx: Any) -> str:
    """A page on the shared shell (``_base.html.j2``): autoescaped, plotly.js embedded once.

    For pages built outside this module (the sweep, the stability study); ``ctx`` holds what
    ``template`` needs besides the shell's ``title``, ``plotlyjs`` and ``generated``.
    """
    return _env().get_template(template).render(**{**_common(title), **ctx})


def _write(out: Path, text: str) -> Path:
    out.parent.mkdir(parents=True, exist_ok=True)
    return write_atomic(out, text, encoding="utf-8")


def write_report(run_dir: Path | str, out: Path | str | None = None) -> Path:
    """Write ``run_dir/report.html`` (or ``out``) from the saved run folder; return its path.

    Reads ``results.parquet`` (required), ``metrics.json``, ``resolved.yaml``, ``stats.json``,
    ``provenance.json``, ``surface.json`` (see :mod:`cosim.report.data`); a missing piece is shown as
    "not recorded", a plot whose columns are missing is replaced by a note.

    Raises
    ------
    InputError
        If the folder or its results are missing or unreadable.
    """
    if out is not None:           # checked before the run folder is read
        out = output_file(out, f"--out {str(out)!r}")
    run = load_run(run_dir)
    out = out if out is not None else run.run_dir / "report.html"
    ctx = _common(f"Run report: {_scenario_title(run)}", "basic")
    ctx.update(
        run_dir=str(run.run_dir.resolve()),
        description=str((run.scenario or {}).get("description") or ""),
        banner=_banner(run),
        safety_lines=_safety_lines(run),
        verdict=_verdict(run),
        prediction=prediction_panel(run.metrics, run.scenario),
        in_words=prediction_words(run.metrics),
        metrics=_metric_rows(run.metrics),
        window_info=plots.window_info(run),
        metrics_note=("metrics.json not recorded; computed from the results at report time"
                      if run.metrics_computed else None),
        key_plots=_key_sections(run),
        plots=_detail_sections(run),
        full_data=_full_data(run),
        stats=_stat_rows(run) if (run.stats or run.metrics) else [],
        stats_recorded=run.stats is not None,
        parameters=_parameter_rows(run),
        model_parameters=[(r["name"], fmt(r["value"]), r["unit"], r["description"])
                          for r in run.model_parameters or ()],
        provenance=_provenance_rows(run),
        columns=_column_rows(run),
        n_rows=len(run.columns["time"]),
        notes=run.notes,
    )
    return _write(out, _env().get_template("report.html.j2").render(**ctx))


def _full_data(run: RunData) -> dict[str, Any]:
    """What the page's traces are and where the full data is."""
    n = len(run.columns["time"])
    return {"rows": n, "columns": len(run.columns) - 1, "pixel_columns": PIXEL_COLUMNS,
            "decimated": n > 2 * PIXEL_COLUMNS + 2, "folder": str(run.run_dir),
            "example": next((k for k in ("plant.contact.force_normal",) if k in run.columns),
                            next((k for k in run.columns if k != "time"), "time"))}


def _labels(run_dirs: Sequence[Path], labels: Sequence[str] | None) -> list[str]:
    if labels is not None:
        if len(labels) != len(run_dirs):
            raise InputError(f"{len(labels)} labels given for {len(run_dirs)} runs")
        return [str(x) for x in labels]
    names = [Path(d).resolve().name for d in run_dirs]
    if len(set(names)) < len(names):
        names = [str(d) for d in run_dirs]
    return names


def write_comparison(run_dirs: Sequence[Path | str], out: Path | str,
                     labels: Sequence[str] | None = None) -> Path:
    """Write a side-by-side comparison of several runs to ``out``; return its path.

    Overlaid force tracking and error along the normal, probe paths, PO energy; the metrics table has
    one column per run, and the parameters that differ between the runs are listed.
    """
    if isinstance(run_dirs, (str, Path)) or not all(isinstance(d, (str, Path)) for d in run_dirs):
        raise InputError("compare: expected a list of run folders")
    if not run_dirs:
        raise InputError("compare: no run folder given")
    out = output_file(out, f"--out {str(out)!r}")
    dirs = [Path(d) for d in run_dirs]
    runs = [load_run(d) for d in dirs]
    labs = _labels(dirs, labels)
    keys = list(METRIC_KEYS)
    for r in runs:
        keys += [k for k in (r.metrics or {}) if k not in keys]
    metric_rows = [{"key": k, "unit": METRIC_UNITS.get(k, ""),
                    "values": [fmt((r.metrics or {}).get(k)) if k in (r.metrics or {}) else "missing"
                               for r in runs]} for k in keys]
    flats = [flatten(r.scenario) if r.scenario else {} for r in runs]
    all_keys = sorted(set().union(*[f.keys() for f in flats]))
    differ = []
    for k in all_keys:
        vals = [fmt(f[k]) if k in f else NOT_RECORDED for f in flats]
        if len(set(vals)) > 1:
            differ.append({"key": k, "values": vals})
    ctx = _common("Comparison: " + ", ".join(labs), "basic")
    ctx.update(
        runs=[{"label": lab, "dir": str(r.run_dir.resolve()), "banner": _banner(r),
               "computed": r.metrics_computed} for lab, r in zip(labs, runs)],
        labels=labs,
        metrics=metric_rows,
        plots=_sections(plots.COMPARE_PLOTS, runs, labs),
        differ=differ,
    )
    return _write(out, _env().get_template("comparison.html.j2").render(**ctx))


def count_plot_divs(html_text: str) -> int:
    """Number of plotly graph divs in a report (for tests and the browser check)."""
    return len(re.findall(r'class="plotly-graph-div"', html_text))
