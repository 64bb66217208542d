"""Self-contained HTML reports: one file, plotly.js inlined once, opens offline."""
from __future__ import annotations

import datetime as _dt
import json
import math
import re
from pathlib import Path
from typing import Any, Sequence

import jinja2
import plotly.io as pio
from plotly.offline import get_plotlyjs

from cosim.results.metrics import METRIC_KEYS, flatten
from cosim.atomic import write_atomic
from cosim.report import plots
from cosim.report.data import RunData, load_run
from cosim.report.prediction import panel as prediction_panel

TEMPLATE_DIR = Path(__file__).resolve().parents[1] / "templates"

METRIC_UNITS = {
    "step_size_s": "s", "sim_time_s": "s", "wall_time_s": "s", "realtime_factor": "1",
    "force_rms_error_N": "N", "force_abs_error_p95_N": "N", "force_settle_time_s": "s",
    "force_within_1N_fraction": "1", "tracking_error_max_m": "m", "barrier_margin_min_m": "m",
    "po_energy_J": "J", "max_contact_force_N": "N",
    "port_energy_delivered_J": "J", "port_energy_delivered_max_J": "J",
    "environment_stored_energy_J": "J", "environment_dissipated_J": "J", "passivity_budget_J": "J",
    "passivity_margin_min_J": "J", "force_below_desired_fraction": "1",
    "force_error_dominant_frequency_Hz": "Hz", "force_error_oscillation_amplitude_N": "N",
    "force_error_sign_change_rate_Hz": "1/s",
}
METRIC_HELP = {
    "status": "ok or failed",
    "master": "master algorithm",
    "step_size_s": "communication step",
    "sim_time_s": "simulated time",
    "wall_time_s": "wall-clock time of the run",
    "realtime_factor": "simulated s per wall s",
    "steps": "communication steps",
    "force_rms_error_N": "RMS of F_e − F_d along the normal, evaluation window",
    "force_abs_error_p95_N": "95th percentile of |F_e − F_d|, evaluation window",
    "force_settle_time_s": "per setpoint change: time until |error| ≤ band and stays",
    "force_within_1N_fraction": "fraction of window samples with |F_e − F_d| ≤ 1 N",
    "tracking_error_max_m": "max over run and axes of |e₁|",
    "barrier_margin_min_m": "min over run and axes of γ − |e₁| (< 0: violated)",
    "po_energy_J": "the observer's view: ∫P_tot dt (eq. 28: commanded velocities, filtered force, planner rate)",
    "port_energy_delivered_J": "true port energy the probe delivered to the tissue, −∫ξ̇·F_e dt, at the end",
    "port_energy_delivered_max_J": "its maximum over the run",
    "environment_stored_energy_J": "tissue's elastic energy at the end",
    "environment_dissipated_J": "delivered − change of stored: the tissue's dissipation (or field work)",
    "passivity_budget_J": "S(0): initial kinetic energy + energy-tank budget",
    "passivity_margin_min_J": "min over t of S(0) − delivered(t) (< 0: not passive)",
    "passivity_verdict": "passive if the margin never falls below 0",
    "force_below_desired_fraction": "fraction of contact samples with F_e < F_d",
    "force_error_dominant_frequency_Hz": "largest spectral peak of F_e − F_d, evaluation window",
    "force_error_oscillation_amplitude_N": "amplitude of that peak",
    "force_error_sign_change_rate_Hz": "sign changes of F_e − F_d per s (±0.1 N hysteresis)",
    "verdict": "the scenario's acceptance criteria: pass, fail or null (none)",
    "criteria": "each criterion: value, bounds, passed",
    "max_contact_force_N": "max |F| of the tissue contact force",
}
METRIC_UNITS.update({
    "scan_start_s": "s", "scan_end_s": "s", "scan_force_rms_error_N": "N", "scan_force_max_error_N": "N",
    "scan_distance_m": "m", "scan_speed_mean_m_s": "m/s", "scan_speed_max_m_s": "m/s",
    "scan_contact_losses": "1", "scan_contact_loss_time_s": "s", "joint_torque_utilisation_max": "1",
    "joint_velocity_utilisation_max": "1", "limits_time_saturated_s": "s",
})
METRIC_HELP.update({
    "scan_start_s": "start of the sliding segment (shaded in the plots)",
    "scan_end_s": "end of the sliding segment",
    "scan_force_rms_error_N": "RMS of F_e − F_d along the normal while sliding",
    "scan_force_max_error_N": "max |F_e − F_d| while sliding",
    "scan_distance_m": "distance slid in contact (tangential tip speed integrated)",
    "scan_speed_mean_m_s": "mean tangential tip speed in contact while sliding",
    "scan_speed_max_m_s": "max tangential tip speed in contact while sliding",
    "scan_contact_losses": "contact losses while sliding",
    "scan_contact_loss_time_s": "time out of contact while sliding",
    "joint_torque_utilisation_max": "per joint: max |τ| / τ_max (Panda limits)",
    "joint_velocity_utilisation_max": "per joint: max |q̇| / q̇_max (Panda limits)",
    "limits_time_saturated_s": "time with a torque or torque-rate clip in the plant (saturate mode)",
})
NOT_RECORDED = "not recorded"
PROVENANCE_PACKAGES = ("numpy", "scipy", "fmpy", "exudyn", "casadi", "pythonfmu", "control",
                       "pyarrow", "plotly", "jinja2", "pyyaml", "typer")
PLOT_CONFIG = {"displaylogo": False, "responsive": True, "scrollZoom": False,
               "toImageButtonOptions": {"format": "png"}}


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


def _figure_html(fig, div_id: str) -> str:
    height = fig.layout.height or 420
    return pio.to_html(fig, full_html=False, include_plotlyjs=False, include_mathjax=False,
                       div_id=div_id, config=PLOT_CONFIG, default_height=f"{height}px",
                       default_width="100%", validate=False)


def _sections(builders, *args, prefix: str = "") -> list[dict[str, Any]]:
    out = []
    for key, fn in builders:
        try:
            fig, note = fn(*args)
        except Exception as exc:  # a plot must never break the report
            fig, note = None, f"plot failed: {type(exc).__name__}: {exc}"   # text: the template escapes it
        title = ((fig.layout.title.text if fig is not None else None) or plots.TITLES.get(key)
                 or key.replace("-", " "))
        if fig is not None:  # the section heading carries the title
            fig.update_layout(title=None, margin=dict(t=30))
        warn = bool(note) and (note.startswith(("not shown", "plot failed")) or fig is None)
        out.append({"id": prefix + key, "title": title, "note": note, "note_cls": "note" if warn else "info",
                    "html": _figure_html(fig, f"plot-{prefix}{key}") if fig is not None else None})
    return out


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
        if isinstance(v, dict):
            for k2, v2 in flatten(v, key).items():
                rows.append((k2, fmt(v2)))
        else:
            rows.append((key, fmt(v)))
    return rows


def _provenance_rows(run: RunData) -> list[tuple[str, str]]:
    prov = run.provenance
    if not prov:
        return []
    rows = [(k, fmt(v)) for k, v in flatten(prov).items()]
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
    """The criteria banner: the verdict and one line per criterion; ``None`` without criteria."""
    from cosim.results.criteria import describe

    m = run.metrics or {}
    verdict = m.get("verdict")
    if verdict not in ("pass", "fail"):
        return None
    rows = [r for r in (m.get("criteria") or []) if isinstance(r, dict)]
    return {"verdict": verdict, "cls": "ok" if verdict == "pass" else "failed",
            "text": f"acceptance criteria: {verdict.upper()} "
                    f"({sum(bool(r.get('passed')) for r in rows)} of {len(rows)} hold)",
            "rows": [{"passed": bool(r.get("passed")), "text": describe(r), "why": r.get("why") or ""}
                     for r in rows]}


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


def _window_info(run: RunData) -> str | None:
    """Where the evaluation window of the force metrics starts, in words."""
    from cosim.results.metrics import first_contact_time, load_config
    try:
        cfg = load_config((run.scenario or {}).get("metrics"))
    except Exception:
        return None
    tc = first_contact_time(run.columns, cfg)
    contact = (f"first contact (|F| > {cfg.contact_threshold_N:g} N) at t = {tc:.6g} s" if tc is not None
               else "no contact detected")
    if cfg.evaluation_start == "contact":
        win = (f"force metrics over t ≥ {tc + cfg.settle_after_contact_s:.6g} s "
               f"(contact + {cfg.settle_after_contact_s:g} s)" if tc is not None else "force metrics not evaluated")
    elif cfg.evaluation_start == "start":
        win = "force metrics over the whole run"
    else:
        win = f"force metrics over t ≥ {float(cfg.evaluation_start):.6g} s"
    return f"{contact}; {win}; settle band ±{cfg.settle_band_N:g} N"


def _scenario_title(run: RunData) -> str:
    sc = run.scenario or {}
    for k in ("name", "scenario", "title"):
        if isinstance(sc.get(k), str):
            return sc[k]
    return run.run_dir.resolve().name


def _column_rows(run: RunData) -> list[tuple[str, str, str]]:
    return [(k, run.units.get(k, ""), run.descriptions.get(k, "")) for k in run.columns]


def _common(title: str) -> dict[str, Any]:
    return {"title": title, "plotlyjs": get_plotlyjs(),
            "generated": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC"),
            "not_recorded": NOT_RECORDED}


def render_page(template: str, title: str, **ctx: Any) -> str:
    """A page on the shared shell (``_base.html.j2``): autoescaped, plotly.js inlined once.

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
    run = load_run(run_dir)
    out = Path(out) if out is not None else run.run_dir / "report.html"
    ctx = _common(f"Run report: {_scenario_title(run)}")
    ctx.update(
        run_dir=str(run.run_dir.resolve()),
        description=str((run.scenario or {}).get("description") or ""),
        banner=_banner(run),
        safety_lines=_safety_lines(run),
        verdict=_verdict(run),
        prediction=prediction_panel(run.metrics, run.scenario),
        metrics=_metric_rows(run.metrics),
        window_info=_window_info(run),
        metrics_note=("metrics.json not recorded; computed from the results at report time"
                      if run.metrics_computed else None),
        plots=_sections(plots.SINGLE_PLOTS, run),
        stats=_stat_rows(run) if (run.stats or run.metrics) else [],
        stats_recorded=run.stats is not None,
        parameters=[(k, fmt(v)) for k, v in flatten(run.scenario).items()] if run.scenario else [],
        provenance=_provenance_rows(run),
        columns=_column_rows(run),
        n_rows=len(run.columns["time"]),
        notes=run.notes,
    )
    return _write(out, _env().get_template("report.html.j2").render(**ctx))


def _labels(run_dirs: Sequence[Path], labels: Sequence[str] | None) -> list[str]:
    if labels is not None:
        if len(labels) != len(run_dirs):
            from cosim.errors import InputError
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
    ctx = _common("Comparison: " + ", ".join(labs))
    ctx.update(
        runs=[{"label": lab, "dir": str(r.run_dir.resolve()), "banner": _banner(r),
               "computed": r.metrics_computed} for lab, r in zip(labs, runs)],
        labels=labs,
        metrics=metric_rows,
        plots=_sections(plots.COMPARE_PLOTS, runs, labs),
        differ=differ,
    )
    return _write(Path(out), _env().get_template("comparison.html.j2").render(**ctx))


def count_plot_divs(html_text: str) -> int:
    """Number of plotly graph divs in a report (for tests and the browser check)."""
    return len(re.findall(r'class="plotly-graph-div"', html_text))
