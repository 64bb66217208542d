"""The Python API: run, load, compare and sweep scenarios from a notebook or a script.

The ``cosim`` command is built on these functions, so a run started here gives bitwise the results,
metrics and verdict of ``cosim run`` on the same scenario::

    import cosim
    run = cosim.run("case2", set={"components.controller.parameters.adapt.K_r": 0.3}, stop_time=4)
    run.results["plant.contact.force_normal"]      # pandas Series indexed by time (s)
    run.metrics["force_rms_error_N"], run.verdict
    run.report("case2.html")

Errors are exceptions carrying the one-line message the command line prints:
:class:`~cosim.errors.InputError` (bad input, exit 2 there), :class:`RunFailed` (the simulation
failed part-way, exit 1; ``exc.run`` holds the results so far) and :class:`CriteriaFailed` (the run
completed but failed its scenario's acceptance criteria, exit 3; ``exc.run`` holds the run).
"""
from __future__ import annotations

import functools
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from cosim.errors import InputError, SimulationFailed

__all__ = ["Run", "Sweep", "RunFailed", "CriteriaFailed", "run", "load_run", "compare", "scenarios",
           "sweep", "stability", "certify"]


from cosim.api.checks import _checked, checked_call  # noqa: F401 - the API's one argument check


class RunFailed(SimulationFailed):
    """The simulation failed part-way; ``run`` holds what it computed (status ``failed``).

    Examples
    --------
    >>> try:
    ...     cosim.run("case2", set={"components.plant.parameters.tissue.stiffness": -1})
    ... except cosim.RunFailed as exc:
    ...     exc.run.status
    'failed'
    """

    def __init__(self, message: str, run: "Run"):
        super().__init__(message)
        self.run = run


class CriteriaFailed(Exception):
    """The run completed but failed its acceptance criteria; ``run`` holds it (verdict ``fail``).

    Examples
    --------
    >>> try:
    ...     cosim.run("liver-scan", set={"components.controller.parameters.adapt.K_r": 0.4})
    ... except cosim.CriteriaFailed as exc:
    ...     [c["metric"] for c in exc.run.metrics["criteria"] if not c["passed"]]
    """

    def __init__(self, message: str, run: "Run"):
        super().__init__(message)
        self.run = run


@dataclass(repr=False)
class Run:
    """One run: its recorded columns, units, metrics and statistics.

    ``columns`` maps ``time`` (s) and ``component.variable`` to NumPy arrays (SI units, frames as
    the variables' descriptions state); ``folder`` is the run folder, or None for a run kept in
    memory only. In a notebook a run shows its verdict and its criteria (``_repr_html_``);
    ``repr`` is one short line.

    Examples
    --------
    >>> run = cosim.run("case2", stop_time=2, criteria=False)
    >>> run
    <Run case2: ok, not judged, 2001 rows x 75 signals, in memory>
    >>> run.results["plant.contact.force_normal"].max()     # N
    """

    columns: dict[str, np.ndarray]
    units: dict[str, str]
    descriptions: dict[str, str]
    metrics: dict[str, Any]
    stats: dict[str, Any]
    scenario: dict[str, Any] | None = None
    folder: Path | None = None
    _result: Any = field(default=None, repr=False)
    _scenario_obj: Any = field(default=None, repr=False)

    @property
    def name(self) -> str:
        """The scenario's name (the folder's name for a run without one)."""
        sc = self.scenario or {}
        return str(sc.get("name") or (self.folder.name if self.folder is not None else "run"))

    def __repr__(self) -> str:
        from cosim.report.summary import run_repr

        return run_repr(self.name, self.metrics, len(self.columns.get("time", ())),
                        len(self.columns) - 1, self.folder)

    def _repr_html_(self) -> str:
        from cosim.report.summary import run_html

        return run_html(self.name, self.metrics, len(self.columns.get("time", ())),
                        len(self.columns) - 1, self.folder)

    @property
    def status(self) -> str | None:
        """``ok`` or ``failed``."""
        return self.metrics.get("status") or self.stats.get("status")

    @property
    def verdict(self) -> str | None:
        """``pass`` or ``fail`` against the scenario's acceptance criteria; None without criteria."""
        return self.metrics.get("verdict")

    @property
    def variables(self) -> list[str]:
        """The recorded signals' names (every column but ``time``)."""
        return [c for c in self.columns if c != "time"]

    @functools.cached_property
    def results(self):
        """The results table as a pandas DataFrame indexed by ``time`` (s); units in
        ``df.attrs["units"]`` (and in :attr:`units`). Built once per run."""
        import pandas as pd

        df = pd.DataFrame({k: v for k, v in self.columns.items() if k != "time"},
                          index=pd.Index(self.columns["time"], name="time"))
        df.attrs["units"] = {k: self.units.get(k, "") for k in self.columns}
        df.attrs["descriptions"] = dict(self.descriptions)
        return df

    @_checked
    def report(self, path: Path | str | None = None) -> Path:
        """Write the HTML report (self-contained) and return its path: ``folder/report.html`` by
        default; a run kept in memory needs ``path``."""
        from cosim.report import write_report

        if self.folder is not None:
            return write_report(self.folder, path)
        if path is None:
            raise InputError("Run.report: this run has no folder; give the report's path")
        with tempfile.TemporaryDirectory(prefix="cosim_report_") as tmp:
            self.save(tmp, report=False)
            return write_report(tmp, path)

    @_checked
    def save(self, folder: Path | str, report: bool = True) -> Path:
        """Write the run folder (as ``cosim run --out folder`` does) and return its path."""
        from cosim.runs.folder import write_run

        if self._result is None:
            raise InputError("Run.save: only a run made by cosim.run can be saved; this one was loaded")
        folder = Path(folder)
        write_run(self._result, self._scenario_obj, folder, write_report=report, fmus=self._result.fmus)
        return folder

    @_checked
    def plot(self, *variables: str, out: Path | str | None = None):
        """A quick plotly figure of the given variables over time (HTML written to ``out`` if
        given); returns the figure."""
        import plotly.graph_objects as go

        missing = [v for v in variables if v not in self.columns]
        if not variables or missing:
            raise InputError(f"Run.plot: unknown variable {missing[0]!r}" if missing
                             else "Run.plot: name at least one variable")
        fig = go.Figure()
        for v in variables:
            unit = self.units.get(v, "")
            fig.add_trace(go.Scatter(x=self.columns["time"], y=self.columns[v], mode="lines",
                                     name=f"{v} [{unit}]" if unit else v))
        fig.update_layout(xaxis_title="time [s]", template="plotly_white")
        if out is not None:
            from cosim.results.out_file import written

            with written(out, f"Run.plot: out {str(out)!r}") as part:
                fig.write_html(str(part), include_plotlyjs=True)
        return fig


def _units(result) -> tuple[dict[str, str], dict[str, str]]:
    units, descs = {"time": "s"}, {"time": "simulation time"}
    for col in result.recorder.columns:
        units[col.name] = col.unit or ""
        descs[col.name] = col.description or ""
    return units, descs


@_checked
def run(scenario: str | Path, set: Mapping[str, Any] | Sequence[str] | None = None, *,
        step_size: float | None = None, stop_time: float | None = None, master: str | None = None,
        adaptive: bool | None = None, use: str | None = None, out: Path | str | None = None,
        criteria: bool = True, check: bool = True, prediction: bool = True,
        progress: Callable[[float], None] | None = None,
        on_start: Callable[[Any], None] | None = None,
        on_prediction: Callable[[dict], None] | None = None, seeds: int | None = None):
    """Run a scenario (a name from :func:`scenarios` or a YAML path).

    ``set``: overrides as a mapping of dotted keys or ``key=value`` strings (as ``--set``);
    ``step_size`` / ``stop_time`` (s), ``master`` (``jacobi`` | ``gauss-seidel``), ``adaptive``
    override the experiment; ``use`` (``fmu`` | ``block``) picks the source of every component that
    has both; ``out``: also write the run folder there (results, metrics, resolved scenario,
    report). ``criteria=False`` skips the scenario's acceptance criteria (verdict None).
    ``prediction=False`` skips the stability prediction made before the run (``metrics["prediction"]``,
    :mod:`cosim.prediction`; ``on_prediction`` receives it). With
    ``check`` a failed run raises
    :class:`RunFailed` and a failed verdict :class:`CriteriaFailed`; without, the run is returned.
    ``seeds=N`` runs the scenario for N noise seeds (:mod:`cosim.runs.seeds`; with ``out`` each
    into ``out/seed-<i>/``) and returns a :class:`cosim.runs.seeds.SeedRuns` whose ``results``
    are the :class:`Run` s and whose ``summary`` is ``seeds.json``'s; ``check`` then applies to
    the whole: any run failed, or any verdict failed.

    Examples
    --------
    >>> run = cosim.run("liver-scan", set={"components.controller.parameters.force.setpoints": 7},
    ...                 out="runs/liver-7N")
    >>> run.verdict, run.metrics["scan_force_rms_error_N"]
    >>> short = cosim.run("case2", stop_time=1.5, criteria=False, check=False)
    """
    if seeds is not None:
        return _run_seeds(scenario, set, seeds, out, check, dict(
            step_size=step_size, stop_time=stop_time, master=master, adaptive=adaptive, use=use,
            criteria=criteria, prediction=prediction, progress=progress, on_start=on_start,
            on_prediction=on_prediction))
    from cosim.runs.folder import run_metrics
    from cosim.runs.scenario import run_scenario

    if use is not None and use not in ("fmu", "block"):
        raise InputError(f"use: expected fmu or block, got {use!r}")
    overrides = list(set) if isinstance(set, (list, tuple)) else dict(set or {})
    res = run_scenario(scenario, overrides, out, step_size=step_size, stop_time=stop_time,
                       master=master, adaptive=adaptive,
                       controller=None if use is None else {"fmu": "fmu", "block": "python"}[use],
                       progress=progress, on_start=on_start, criteria=criteria,
                       prediction=prediction, on_prediction=on_prediction)
    sc = res.scenario
    if out is not None:
        r = load_run(out)
        r._result, r._scenario_obj = res, sc
    else:
        stats = res.stats()
        units, descs = _units(res)
        r = Run(columns=res.data(), units=units, descriptions=descs,
                metrics=run_metrics(res, sc, stats, criteria), stats=stats, scenario=sc.to_dict(),
                _result=res, _scenario_obj=sc)
    if check:
        if r.status != "ok":
            raise RunFailed(f"{res.failed_component or 'run'} at t={res.failed_time_s:.9g} s: {res.reason}"
                            + (f" (results so far in {out})" if out is not None else ""), r)
        if r.verdict == "fail":
            raise CriteriaFailed(_criteria_message(r), r)
    return r


def _run_seeds(scenario, overrides, n, out, check, options):
    from cosim.runs.seeds import run_seeds

    def one(ref, ov, sub):
        r = run(ref, ov, out=sub, check=False, **options)
        return r, r.metrics

    sr = run_seeds(scenario, n, out, overrides=list(overrides) if isinstance(overrides, (list, tuple))
                   else dict(overrides or {}), run=one)
    if check:
        failed = [i for i, r in enumerate(sr.results) if r.status != "ok"]
        if failed:
            raise RunFailed(f"seed run {failed[0]} failed: {sr.results[failed[0]].metrics.get('reason')}",
                            sr.results[failed[0]])
        if sr.verdict == "fail":
            bad = next(r for r in sr.results if r.verdict == "fail")
            raise CriteriaFailed(_criteria_message(bad), bad)
    return sr


def _criteria_message(r: Run) -> str:
    from cosim.results.criteria import describe

    failed = [c for c in (r.metrics.get("criteria") or []) if not c.get("passed")]
    return "acceptance criteria failed: " + ("; ".join(describe(c) for c in failed) or "see metrics.json")


@_checked
def load_run(folder: Path | str) -> Run:
    """A run folder written by ``cosim run`` (or :func:`run` with ``out``).

    Examples
    --------
    >>> run = cosim.load_run("reports/liver-scan")
    >>> run.metrics["verdict"], run.units["plant.contact.force_normal"]
    """
    from cosim.report.data import load_run as _load

    d = _load(folder)
    return Run(columns=d.columns, units=d.units, descriptions=d.descriptions,
               metrics=dict(d.metrics or {}), stats=dict(d.stats or {}), scenario=d.scenario,
               folder=Path(folder))


@_checked
def compare(runs: Sequence[Run | Path | str], labels: Sequence[str] | None = None, *,
            out: Path | str) -> Path:
    """A side-by-side comparison page of saved runs (folders, or runs with a folder).

    Examples
    --------
    >>> cosim.compare(["runs/liver-3N", "runs/liver-7N"], ["3 N", "7 N"], out="compare.html")
    """
    from cosim.report import write_comparison

    if not runs:
        raise InputError("compare: runs: at least one run is needed")
    folders = []
    for r in runs:
        folder = r.folder if isinstance(r, Run) else Path(r)
        if folder is None:
            raise InputError("compare: a run kept in memory has no folder; run it with out=...")
        folders.append(folder)
    return write_comparison(folders, out, labels)


@_checked
def scenarios() -> dict[str, str]:
    """The named scenarios: name -> one-line description (those `cosim list` prints).

    Examples
    --------
    >>> sorted(cosim.scenarios())
    ['case1', 'case2', 'liver-scan', 'paper-sec5']
    """
    from cosim.paths import SCENARIO_DIR
    from cosim.scenario.schema import load_scenario

    return {p.stem: load_scenario(p).description for p in sorted(SCENARIO_DIR.glob("*.yaml"))}


class Sweep:
    """A sweep's runs: ``table`` holds one row per run (its parameters, status, verdict and every
    metric) as a pandas DataFrame; ``folder`` is the sweep folder (None for a temporary one).
    Indexing, ``len`` and the DataFrame's methods act on the table; in a notebook a sweep shows
    each run's verdict and failed criteria (``_repr_html_``); ``repr`` is one short line.

    Examples
    --------
    >>> sw = cosim.sweep("case2", {"components.controller.parameters.adapt.K_r": [0.1, 0.2]},
    ...                  stop_time=2, workers=1)
    >>> sw
    <Sweep case2: 2 runs (2 ok), verdicts 2 pass, over K_r>
    >>> sw[["components.controller.parameters.adapt.K_r", "verdict", "max_contact_force_N"]]
    """

    def __init__(self, name: str, table, params: Sequence[str], folder: Path | None):
        self.name, self.table, self.params, self.folder = name, table, list(params), folder

    def __len__(self) -> int:
        return len(self.table)

    def __getitem__(self, key):
        return self.table[key]

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self.table, name)

    def _columns(self) -> dict:
        return {c: list(self.table[c]) for c in self.table.columns}

    def __repr__(self) -> str:
        from cosim.report.summary import sweep_repr

        return sweep_repr(self.name, self._columns(), self.params, self.folder)

    def _repr_html_(self) -> str:
        from cosim.report.summary import sweep_html

        return sweep_html(self.name, self._columns(), self.params, self.folder)


@_checked
def sweep(scenario: str | Path, grid: Mapping[str, Sequence[Any]] | Sequence[str], *,
          out: Path | str | None = None, workers: int = 2, stop_time: float | None = None,
          set: Sequence[str] = (), samples: int | None = None, seed: int = 0) -> Sweep:
    """Run a parameter grid (``{"key": [v1, v2]}`` or ``["key=v1,v2"]``) on local workers; a
    :class:`Sweep` of one row per run (parameters, status, verdict, metrics). The sweep folder
    is ``out`` (with ``sweep.html``), a temporary one if None.

    Examples
    --------
    >>> sw = cosim.sweep("case2", {"components.controller.parameters.adapt.K_r": [0.1, 0.2]},
    ...                  stop_time=2, workers=1)
    >>> sw.table["verdict"].value_counts()
    """
    import json

    import pyarrow.parquet as pq

    from cosim.sweeps import run_sweep

    specs = list(grid) if not isinstance(grid, Mapping) else \
        [f"{k}=" + ",".join(str(v) for v in vals) for k, vals in grid.items()]
    with tempfile.TemporaryDirectory(prefix="cosim_sweep_") as tmp:
        folder = Path(out) if out is not None else Path(tmp)
        run_sweep(str(scenario), specs, out=folder, samples=samples, seed=seed, workers=workers,
                  stop_time=stop_time, sets=list(set), html=out is not None)
        table = pq.read_table(folder / "sweep.parquet")
        meta = table.schema.metadata or {}
        params = json.loads(meta.get(b"cosim.sweep.params", b"[]"))
        try:
            idx = json.loads((folder / "sweep.json").read_text())
            name = str(idx.get("scenario_name") or Path(str(scenario)).stem)
        except (OSError, ValueError, AttributeError):
            name = Path(str(scenario)).stem
        return Sweep(name, table.to_pandas(), params, Path(out) if out is not None else None)


@_checked
def certify(scenario: str | Path, samples: int, *, out: Path | str | None = None, seed: int = 0,
            confidence: float = 0.95, uncertainty: Mapping[str, str] | Sequence[str] = (),
            set: Sequence[str] = (), stop_time: float | None = None, workers: int = 2,
            falsify: int = 0, design: str = "mc", scheduler: str | None = None):
    """Certify a scenario over its ``uncertainty:`` set (``cosim certify``); a
    :class:`cosim.certification.api.Certification`: ``samples`` (a pandas DataFrame of the samples'
    parameters and margins) and the fields of ``certify.json`` (``lower_bound``, ``worst``, ...).
    ``uncertainty`` adds or replaces entries (``{"key": "uniform(a, b)"}`` or ``["key=DIST"]``).
    The folder is ``out`` (with ``certify.html``), a temporary one if None.

    Examples
    --------
    >>> c = cosim.certify("liver-scan", 30, uncertainty={
    ...     "components.plant.parameters.tissue.friction": "uniform(0.05, 0.2)"})
    >>> c.lower_bound, c.worst["replay"], c.samples[["margin", "worst_criterion"]]
    """
    from cosim.certification.api import load_certification
    from cosim.certification.run import certify as _certify

    entries = list(uncertainty) if not isinstance(uncertainty, Mapping) else \
        [f"{k}={v}" for k, v in uncertainty.items()]
    with tempfile.TemporaryDirectory(prefix="cosim_certify_") as tmp:
        folder = Path(out) if out is not None else Path(tmp)
        _certify(str(scenario), samples, out=folder, seed=seed, confidence=confidence,
                 uncertainty=entries, sets=list(set), stop_time=stop_time, workers=workers,
                 falsify=falsify, design=design, scheduler=scheduler, html=out is not None)
        c = load_certification(folder)
        c.samples = c.samples.copy()
        if out is None:
            c.folder = None
        return c


@_checked
def stability(scenario: str | Path, **options) -> dict:
    """The numbers ``cosim stability`` writes (spectral radius, margins, maps as arrays), from the
    analysis package (installed with the project; an entry point of the group ``cosim.api``).

    Examples
    --------
    >>> res = cosim.stability("case2", master="gauss-seidel")
    >>> res["spectral_radius"], res["critical"]["K_r"]
    """
    from importlib.metadata import entry_points

    eps = {ep.name: ep for ep in entry_points(group="cosim.api")}
    if "stability" not in eps:
        raise InputError("stability: no analysis package installed (entry point cosim.api:stability)")
    return checked_call(eps["stability"].load(), (scenario,), options, name="stability")
