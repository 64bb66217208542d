"""The run folder ``cosim run --out`` writes: the table, the resolved scenario, stats, metrics,
provenance and the report; and the periodic checkpoint of a run in progress.

Files (see ``docs/interfaces.md``): ``results.parquet``, ``resolved.yaml``, ``stats.json``,
``metrics.json`` (:mod:`cosim.results.metrics`), ``provenance.json`` and ``report.html``; while a run
is in progress ``results.partial.parquet``. Every file is written atomically.
"""
from __future__ import annotations

import sys
import time as _time
from pathlib import Path
from typing import Any

from cosim.atomic import write_atomic
from cosim.errors import InputError
from cosim.master.result import RunResult

__all__ = ["checkpointing", "run_metrics", "write_run"]

#: the master's own keys in metrics.json: kept as measured, never replaced by derived metrics
_MASTER_KEYS = ("status", "master", "step_size_s", "sim_time_s", "wall_time_s", "realtime_factor",
                "steps", "setup_wall_s")


def checkpointing(progress, out: Path, scenario):
    """Wrap ``progress``: every ``experiment.checkpoint_s`` wall seconds write the rows so far to
    ``results.partial.parquet`` (atomic; metadata ``cosim.incomplete = true``), so a run killed
    hard (SIGKILL, power loss) still leaves a readable partial table. Removed by :func:`write_run`.

    The wrapper's ``bind(master)`` names the master whose recorder it writes.
    """
    every = scenario.experiment.checkpoint_s
    if not every:
        return progress
    state = {"m": None, "next": _time.perf_counter() + every}

    def tick(t):
        if progress is not None:
            progress(t)
        now = _time.perf_counter()
        m = state["m"]
        if now >= state["next"] and m is not None:
            try:
                m.recorder.write_parquet(out / "results.partial.parquet",
                                         {"cosim.incomplete": True, "cosim.scenario": scenario.name,
                                          "cosim.sim_time_s": m.t - m.t0})
            except OSError as exc:   # disk full: the run goes on (its rows are in memory); said once
                if not state.get("warned"):
                    print(f"warning: checkpoint {out / 'results.partial.parquet'} not written "
                          f"({exc.strerror or exc}); the run goes on", file=sys.stderr)
                    state["warned"] = True
            state["next"] = _time.perf_counter() + every

    tick.bind = lambda m: state.__setitem__("m", m)
    return tick


def run_metrics(result: RunResult, scenario, stats: dict[str, Any], criteria: bool = True) -> dict[str, Any]:
    """metrics.json's content: the master's keys, the failure, the safety events, then the
    derived metrics (a failure to derive them is noted, not raised: the run's results count).
    ``criteria=False`` skips the scenario's acceptance criteria (``verdict`` null)."""
    from cosim.results.criteria import judge
    from cosim.results.metrics import METRIC_KEYS, compute, to_json_safe

    metrics: dict[str, Any] = {k: stats[k] for k in _MASTER_KEYS}
    metrics.update({k: None for k in METRIC_KEYS if k not in metrics})
    if result.status != "ok":
        metrics.update(failed_time_s=result.failed_time_s, failed_component=result.failed_component,
                       reason=result.reason)
    metrics["safety_events"] = list(result.safety_events)
    if getattr(result, "prediction", None) is not None:   # made before the run (cosim.prediction)
        metrics["prediction"] = result.prediction
    extra: dict[str, Any] = {}
    try:
        sc = scenario.to_dict()
        if not criteria:
            sc.pop("criteria", None)
        extra = to_json_safe(judge(compute(result.data(), sc, stats), sc))
    except InputError:
        raise
    except Exception as exc:  # noqa: BLE001 - derived output must not lose the run's results
        print(f"warning: cosim.results.metrics.compute failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        metrics["metrics_error"] = f"{type(exc).__name__}: {exc}"
    for k, v in extra.items():
        if k not in _MASTER_KEYS:
            metrics[k] = v
    return metrics


def write_run(result: RunResult, scenario, out: Path, write_report: bool = True,
              fmus: dict[str, str] | None = None, folder=None, criteria: bool = True) -> None:
    """results.parquet, resolved.yaml, stats.json, metrics.json (cosim.results.metrics), provenance.json
    (package versions, commit, the GUIDs of the FMUs ``fmus``: component -> path) and report.html.

    ``folder`` (:class:`~cosim.results.out_folder.RunFolder`) is the locked folder whose
    ``metrics.json`` says ``running`` (without it the folder is opened, started and released here,
    which settles the run it replaces). An interrupt or an I/O error (disk full) while writing keeps
    every file already written, records the run as failed in ``metrics.json`` (if that write still
    succeeds) and raises :class:`~cosim.errors.SimulationFailed` (exit 1).
    """
    from cosim.errors import SimulationFailed
    from cosim.results.out_folder import RunFolder

    if folder is None:
        folder = RunFolder.open(out)
        try:
            folder.start()
            return write_run(result, scenario, out, write_report, fmus, folder, criteria)
        except InputError:
            folder.rollback()
            raise
        finally:
            folder.release()
    from cosim.results.provenance import write_provenance
    from cosim.runs.parameters import parameter_sources
    from cosim.typed import dump_yaml
    from cosim.atomic import write_json_atomic

    result.out_dir = out
    stats = result.stats()
    stage = "results.parquet"
    try:
        if result.recorder is not None:
            result.recorder.write_parquet(out / "results.parquet", {"cosim.stats": stats,
                                                                    "cosim.scenario": scenario.name,
                                                                    "cosim.parameters": result.parameters})
        stage = "resolved.yaml"
        write_atomic(out / "resolved.yaml", dump_yaml(scenario.to_dict()), encoding="utf-8")
        stage = "stats.json"
        write_json_atomic(out / "stats.json", stats)
        stage = "metrics.json"
        metrics = run_metrics(result, scenario, stats, criteria)
        folder.metrics = metrics
        folder.write_metrics(metrics)
        stage = "provenance.json"
        write_provenance(out, fmus=fmus or {}, command=sys.argv, parameters=parameter_sources(scenario))
        try:
            (out / "results.partial.parquet").unlink()
        except FileNotFoundError:
            pass
        if write_report:
            from cosim.report import write_report as _write_report

            stage = "report.html"
            try:
                _write_report(out)
            except KeyboardInterrupt:
                # every file of the run and its final metrics are written; the report is derived
                # from them (cosim report rebuilds it), so the run stands complete and the
                # interrupt goes on as one that came after it
                folder.complete()
                raise
            except OSError:
                raise
            except Exception as exc:  # noqa: BLE001 - the report is derived from the files above
                print(f"warning: cosim.report.write_report failed: {type(exc).__name__}: {exc}",
                      file=sys.stderr)
        folder.complete()
    except KeyboardInterrupt as exc:
        if folder.completed:
            raise
        reason = f"{exc or 'interrupted (SIGINT)'} while writing {stage}"
        folder.mark_failed(reason, stats)
        raise SimulationFailed(f"{reason} (files written so far in {out})") from None
    except OSError as exc:
        reason = f"cannot write {stage}: {exc.strerror or exc}"
        folder.mark_failed(reason, stats)
        raise SimulationFailed(f"{reason} (files written so far in {out})") from None
