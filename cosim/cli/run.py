"""``cosim run SCENARIO``: run one scenario and write its run folder."""
from __future__ import annotations

import sys
from pathlib import Path
from typing import List, Optional

import typer

from cosim.errors import InputError, SimulationFailed


def _progress_bar(total: float, t0: float, quiet: bool):
    from cosim.cli.conventions import terminal_bar

    bar = None if quiet else terminal_bar(round(total, 9), unit="s", leave=False,
                                          bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} s [{elapsed}<{remaining}]")
    if bar is None:
        return None, None

    def update(t):
        bar.n = round(t - t0, 9)
        bar.refresh()

    return bar, update


_FMU_CODES: set = set()
_PENDING: list[str] = []
_RECEIVED: list[int] = []      # the signals received by this command, in order
_THIS_RUN: dict = {}           # "out": the output folder of this command's run, once known
_INTERRUPTS_API: list = []     # interrupts_held, note_interrupt (cosim.master.interrupts)


def _inside_fmu(frame) -> bool:
    """True if ``frame`` is Python code an FMU runs in this interpreter (pythonfmu), called from an
    :class:`FMUComponent` method: an exception raised there would cross the FMU's C boundary."""
    if not _FMU_CODES:
        # no import here: a signal may land while cosim.components itself is importing, and
        # before FMUComponent exists no FMU can be running
        fmu_component = getattr(sys.modules.get("cosim.components"), "FMUComponent", None)
        if fmu_component is None:
            return False
        _FMU_CODES.update(v.__code__ for v in vars(fmu_component).values() if hasattr(v, "__code__"))
    depth = 0
    while frame is not None:
        if frame.f_code in _FMU_CODES:
            return depth > 0
        frame, depth = frame.f_back, depth + 1
    return False


def _in_import_machinery(frame) -> bool:
    """True if ``frame`` is importlib's own code (a module lock's weakref callback, the import
    system): an exception raised there is printed as ignored and the interrupt lost."""
    return frame is not None and frame.f_code.co_filename.startswith("<frozen importlib")


def _on_signal(signum, frame):
    """Raise KeyboardInterrupt in the master, never inside an FMU's Python code, importlib's
    machinery nor while the master holds interrupts
    (:func:`cosim.master.interrupts.holding_interrupts`): there it is deferred (re-checked every
    2 ms with SIGALRM) until the FMU call or the held block is done."""
    import signal

    interrupts_held, note_interrupt = _INTERRUPTS_API
    if signum != signal.SIGALRM:
        _RECEIVED.append(signum)
        msg = f"interrupted ({signal.Signals(signum).name})"
        if not _PENDING:
            note_interrupt(msg)
        _PENDING.append(msg)
    if not _PENDING:
        return
    if _inside_fmu(frame) or _in_import_machinery(frame) or interrupts_held():
        signal.signal(signal.SIGALRM, _on_signal)
        signal.setitimer(signal.ITIMER_REAL, 0.002)
        return
    msg = _PENDING[0]
    _PENDING.clear()
    raise KeyboardInterrupt(msg)


def install_signal_handlers() -> dict:
    """SIGINT, SIGTERM and SIGHUP end the run alike: status failed, results so far written, exit 1."""
    import signal
    import threading

    old = {}
    _PENDING.clear()
    if threading.current_thread() is not threading.main_thread():
        return old
    # imported now, never inside the handler: a signal landing in the middle of an import would
    # otherwise import into a half-initialised package
    from cosim.master.interrupts import interrupts_held, note_interrupt

    _INTERRUPTS_API[:] = [interrupts_held, note_interrupt]
    old[signal.SIGALRM] = signal.getsignal(signal.SIGALRM)
    for name in ("SIGINT", "SIGTERM", "SIGHUP"):
        sig = getattr(signal, name, None)
        if sig is not None:
            old[sig] = signal.signal(sig, _on_signal)
    return old


def restore_signal_handlers(old: dict) -> None:
    """Put back the handlers :func:`install_signal_handlers` replaced."""
    import signal

    for sig, h in old.items():
        if h is not None:
            signal.signal(sig, h)


def begin_command() -> None:
    """Forget the signals and the run of a previous command in this process."""
    from cosim.results.out_folder import COMPLETED

    _RECEIVED.clear()
    _THIS_RUN.clear()
    COMPLETED.clear()


def interrupt_exit_code() -> int:
    """The exit code of a command ended by an interrupt: 1 (the run failed; its folder says so),
    unless the run's folder was already complete and says ``ok`` (the signal landed while the
    summary printed, at shut-down): then -N for the signal N received, which
    :func:`cosim.process.exit_process` turns into the process ending by that signal, as an
    interrupted program ends, and the folder stands."""
    import signal

    from cosim.results.out_folder import COMPLETED, read_status

    out = _THIS_RUN.get("out")
    if out is None or out.resolve() not in {p.resolve() for p in COMPLETED} or read_status(out) != "ok":
        print("interrupted", file=sys.stderr)
        return 1
    signum = _RECEIVED[-1] if _RECEIVED else signal.SIGINT
    report = "" if (out / "report.html").is_file() else \
        f"; its report was not written (cosim report {out} writes it)"
    print(f"interrupted ({signal.Signals(signum).name}) after the run completed: {out} is complete"
          f"{report}", file=sys.stderr)
    return -signum


def _print_prediction(pred: dict) -> None:
    from cosim.prediction import line

    text = line(pred)
    if text is not None:
        typer.echo(text)
    elif pred.get("reason"):      # a system the predictors do not model: said at -v only
        import logging
        logging.getLogger("cosim.prediction").info("no prediction: %s", pred["reason"])


def register(app: typer.Typer) -> None:
    @app.command("run")
    def run(scenario: str = typer.Argument(..., help="scenario YAML/SSP path or name in cosim/scenarios/"),
            step_size: Optional[float] = typer.Option(None, "--step-size", help="base communication step (s)"),
            stop_time: Optional[float] = typer.Option(None, "--stop-time", help="stop time (s)"),
            master: Optional[str] = typer.Option(None, "--master", help="coupling scheme: jacobi | gauss-seidel"),
            adaptive: bool = typer.Option(False, "--adaptive", help="adaptive communication step"),
            set_: Optional[List[str]] = typer.Option(None, "--set", help="override key=value (dotted)"),
            use: Optional[str] = typer.Option(None, "--use",
                                              help="fmu | block: source of every component declaring both"),
            controller: Optional[str] = typer.Option(None, "--controller", hidden=True,
                                                     help="deprecated alias of --use (python = block)"),
            out: Optional[Path] = typer.Option(None, "--out", help="output folder (default reports/<name>)"),
            quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress bar"),
            no_criteria: bool = typer.Option(False, "--no-criteria",
                                             help="skip the scenario's acceptance criteria"),
            no_prediction: bool = typer.Option(False, "--no-prediction",
                                               help="skip the stability prediction before the run"),
            seeds: Optional[int] = typer.Option(None, "--seeds",
                                                help="run the scenario for N noise seeds: each into "
                                                     "OUT/seed-<i>/, mean and worst in OUT/seeds.json")):
        """Run a scenario: results.parquet, resolved.yaml, stats.json, metrics.json, report.html.

        Exit codes: 0 done (criteria pass or none), 1 failed or interrupted, 2 bad input, 3 the
        run completed but fails its scenario's acceptance criteria."""
        old_handlers = install_signal_handlers()   # from here on an interrupt fails the run (exit 1)
        try:
            _run(scenario, step_size, stop_time, master, adaptive, set_, use, controller, out, quiet,
                 not no_criteria, not no_prediction, seeds)
        finally:
            restore_signal_handlers(old_handlers)


def _run(scenario, step_size, stop_time, master, adaptive, set_, use, controller, out, quiet, criteria,
         prediction=True, seeds=None):
    from cosim import api
    from cosim.cli.conventions import component_source, run_summary
    from cosim.master.schemes import check_scheme
    from cosim.results.criteria import report_verdict
    from cosim.results.out_folder import PREVIOUS, default_out
    from cosim.scenario.schema import load_scenario

    if master is not None:
        check_scheme(master, "--master")
    source = component_source(use, controller)
    if step_size is not None and not step_size > 0:
        raise InputError(f"--step-size: must be positive, got {step_size!r}")
    if out is None:
        sc0 = load_scenario(scenario, list(set_ or []))
        out = default_out(sc0.name, source=str(sc0.path or scenario))
    _THIS_RUN["out"] = Path(out)
    ov = list(set_ or [])
    prog_state = {}

    def progress(t):
        if "bar" not in prog_state:
            from cosim.scenario.schema import load_scenario as _ls
            sc = _ls(scenario, ov)
            prog_state["bar"], prog_state["up"] = _progress_bar(
                (stop_time or sc.experiment.stop_time) - sc.experiment.start_time,
                sc.experiment.start_time, quiet)
        if prog_state["up"] is not None:
            prog_state["up"](t)

    def started(m):
        if not quiet:
            mode = "adaptive" if m.adaptive is not None else f"{m.n_steps()} steps of {m.h:g} s"
            typer.echo(f"running {scenario} ({m.scheme}, {mode}) -> {out}", err=True)

    if seeds is not None:
        return _run_seeds(api, scenario, ov, seeds, out, quiet, dict(
            step_size=step_size, stop_time=stop_time, master=master,
            adaptive=True if adaptive else None, use=source, criteria=criteria,
            prediction=prediction))
    try:
        run = api.run(scenario, ov, step_size=step_size, stop_time=stop_time, master=master,
                      adaptive=True if adaptive else None, use=source, out=out, check=False,
                      criteria=criteria, progress=None if quiet else progress, on_start=started,
                      prediction=prediction, on_prediction=_print_prediction)
        res = run._result
    finally:
        bar = prog_state.get("bar")
        if bar is not None:
            bar.close()
    if res.status != "ok":
        kept = Path(out) / PREVIOUS
        also = f"; the last complete run is kept in {kept}" if (kept / "metrics.json").is_file() else ""
        raise SimulationFailed(f"{res.failed_component or 'run'} at t={res.failed_time_s:.9g} s: "
                               f"{res.reason} (results so far in {out}{also})")
    typer.echo(f"{out}: {res.steps} steps, {res.sim_time_s:.6g} s simulated in "
               f"{res.wall_time_s:.3f} s (realtime factor {res.realtime_factor:.3g} sim s / wall s)")
    verdict = report_verdict(out)
    for line in run_summary(out, res.status, criteria=criteria):
        typer.echo(line)
    if verdict == "fail":
        raise typer.Exit(3)


def _run_seeds(api, scenario, overrides, n, out, quiet, options):
    """``cosim run --seeds N``: the runs, then each criterion's metric as its mean and its worst
    over the seeds (cosim.runs.seeds); exit 1 if a run failed, 3 if a verdict failed."""
    from cosim.results.criteria import describe

    if not quiet:
        typer.echo(f"running {scenario} for {n} seeds -> {out}/seed-<i>/", err=True)
    sr = api.run(scenario, overrides, out=out, check=False, seeds=n, **options)
    summary = sr.summary
    typer.echo(f"{out}: {n} runs over the seeds {', '.join(sr.keys)}; {out / 'seeds.json'}")
    rows = (sr.results[0].metrics.get("criteria") or []) if sr.results else []
    for row in rows:
        if row["metric"] == "status":
            continue
        agg = summary["metrics"].get(row["metric"])
        held = sum(bool(c.get("passed")) for r in sr.results for c in (r.metrics.get("criteria") or [])
                   if c["metric"] == row["metric"])
        if agg is None:
            typer.echo(f"  {describe(row)}  (seed 0; {held}/{n} seeds pass)")
            continue
        fmt = (lambda v: "[" + ", ".join(f"{x:.4g}" for x in v) + "]") if isinstance(agg["mean"], list) \
            else (lambda v: f"{v:.4g}")
        typer.echo(f"  {row['metric']}: mean {fmt(agg['mean'])}, worst {fmt(agg['worst'])}  "
                   f"({held}/{n} seeds pass)")
    verdict = summary.get("verdict")
    typer.echo(f"status: {summary['status']}, verdict over {n} seeds: "
               f"{verdict.upper() if verdict else 'not judged'}")
    if summary["status"] != "ok":
        raise SimulationFailed(f"{sum(r.status != 'ok' for r in sr.results)} of {n} seed runs failed "
                               f"(their folders in {out})")
    if verdict == "fail":
        raise typer.Exit(3)
