"""Run a scenario end to end: load, override, build the system, run the master, write the folder."""
from __future__ import annotations

import time as _time
from pathlib import Path
from typing import Any, Callable

from cosim.components.base import bad_parameter
from cosim.errors import InputError, SimulationFailed
from cosim.master.core import Master
from cosim.master.result import RunResult
from cosim.runs.folder import checkpointing, write_run

__all__ = ["run_scenario"]


def _overrides(overrides, step_size, stop_time, master, adaptive) -> dict[str, Any]:
    """The dotted-key overrides: ``overrides`` (mapping, or CLI ``key=value`` strings), then the
    experiment keywords."""
    from cosim.scenario.overrides import parse_sets

    ov: dict[str, Any] = {}
    if isinstance(overrides, (list, tuple)):   # CLI form: "dotted.key=value" strings
        ov.update(parse_sets(overrides))
    else:
        ov.update(overrides or {})
    for key, value in (("experiment.step_size", step_size), ("experiment.stop_time", stop_time),
                       ("experiment.master", master), ("experiment.adaptive.enabled", adaptive)):
        if value is not None:
            ov[key] = value
    return ov


def _bad_parameter(result: RunResult) -> str | None:
    """The block's message if the run failed in initialisation with a BlockError (a bad parameter;
    the FMU shell reports it as ``BlockError: ...`` too), else None."""
    if result.status == "ok" or result.steps or not result.reason:
        return None
    if result.safety_events:      # a component's own safety stop (a reflex) is a failed run
        return None
    if (result.failed_time_s or 0.0) != 0.0:
        return None
    call, _, msg = result.reason.partition(": ")
    return bad_parameter(call, msg)


def run_scenario(path_or_name, overrides: dict | list | None = None, out_dir: Path | str | None = None,
                 *, step_size: float | None = None, stop_time: float | None = None,
                 master: str | None = None, adaptive: bool | None = None,
                 controller: str | None = None, progress: Callable[[float], None] | None = None,
                 trace: list | None = None, write_report: bool = True,
                 on_start: Callable[["Master"], None] | None = None,
                 criteria: bool = True, prediction: bool = True,
                 on_prediction: Callable[[dict], None] | None = None) -> RunResult:
    """Load a scenario (path or name), apply overrides, run it, write the run folder.

    ``overrides`` are dotted keys (``{"components.plant.parameters.tissue.stiffness": 900}``) or
    ``key=value`` strings; ``step_size``/``stop_time`` (s), ``master``/``adaptive`` override the
    experiment; ``controller`` (``fmu`` | ``python``) picks the source of dual-source components.
    With ``out_dir`` the folder gets ``results.parquet``, ``resolved.yaml``, ``stats.json``,
    ``metrics.json`` and (if :mod:`cosim.report` exists) ``report.html``
    (:mod:`cosim.runs.folder`).
    ``criteria=False`` skips the scenario's acceptance criteria (``verdict`` null in metrics.json).
    ``prediction`` (default on) asks the ``cosim.predictors`` (:mod:`cosim.prediction`) about the
    resolved scenario before the system is built; the answer goes to ``on_prediction``, to stderr as
    a warning when it predicts instability, and to metrics.json under ``prediction``.
    Raises :class:`InputError` on bad input; a failed run returns ``status == 'failed'``.
    """
    from cosim.scenario.schema import allow_local_plugins, load_scenario

    entered = _time.perf_counter()
    scenario = load_scenario(path_or_name, _overrides(overrides, step_size, stop_time, master, adaptive))
    allow_local_plugins(scenario)
    prefer = None if controller is None else {"fmu": "fmu", "python": "block", "block": "block"}.get(controller)
    if controller is not None and prefer is None:
        raise InputError(f"--controller: expected fmu or python, got {controller!r}")
    folder = None
    if out_dir is not None:   # validated, locked and marked running before anything is built
        from cosim.results.out_folder import RunFolder

        folder = RunFolder.open(Path(out_dir))
    try:
        return _run(scenario, prefer, folder, progress, trace, write_report, on_start, criteria,
                    prediction, on_prediction, entered)
    except KeyboardInterrupt as exc:   # set-up: the stepping loop turns it into a failed result
        if folder is None or folder.completed:   # or after the run: its folder stands
            raise
        reason = f"{exc or 'interrupted (SIGINT)'} during set-up"
        folder.mark_failed(reason)
        if not folder.started:
            raise
        raise SimulationFailed(f"{reason} (nothing simulated; {folder.path})") from None
    except InputError:
        if folder is not None:      # bad input found once the run started: the folder as it was
            folder.rollback()
        raise
    except BaseException as exc:
        if folder is not None and not isinstance(exc, SimulationFailed) and folder.metrics is None:
            folder.mark_failed(f"{type(exc).__name__}: {exc}".splitlines()[0])
        raise
    finally:
        if folder is not None:
            folder.release()


def _predict(scenario, on_prediction) -> dict:
    from cosim import prediction

    pred = prediction.predict(scenario.to_dict(), str(scenario.path or scenario.name))
    if on_prediction is not None:
        on_prediction(pred)
    prediction.warn_if_unstable(pred)
    return pred


def _run(scenario, prefer, folder, progress, trace, write_report, on_start, criteria,
         prediction=True, on_prediction=None, entered=None) -> RunResult:
    from cosim.system import build_system, parameter_rows

    pred = _predict(scenario, on_prediction) if prediction else None   # before anything is built
    system = build_system(scenario, prefer=prefer)
    try:
        if folder is not None:
            progress = checkpointing(progress, folder.path, scenario)
        m = Master.from_scenario(scenario, system, progress=progress, trace=trace)
        progress_owner = getattr(progress, "bind", None)
        if progress_owner is not None:
            progress_owner(m)
        if folder is not None:      # everything checked that can be without running: the
            folder.start()          # previous run is set aside, this run writes the folder
    except BaseException:
        system.terminate()
        raise
    if on_start is not None:
        on_start(m)
    started = _time.perf_counter()
    result = m.run()
    result.setup_wall_s = None if entered is None else started - entered
    result.scenario = scenario
    result.prediction = pred
    result.fmus = {n: c.source for n, c in system.components.items() if c.kind == "fmu"}
    result.parameters = parameter_rows(system, scenario)
    bad = _bad_parameter(result)
    if bad is not None:   # a block rejected its parameters while initialising: bad input, exit 2
        raise InputError(f"{scenario.path or scenario.name}: system.components.{result.failed_component}"
                         f".parameters: {bad}")
    if folder is not None:
        write_run(result, scenario, folder.path, write_report=write_report, fmus=result.fmus,
                  folder=folder, criteria=criteria)
    return result
