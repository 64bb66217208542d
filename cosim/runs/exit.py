"""One run to its exit code, as ``cosim run`` gives it (docs/design.md, Contracts): 0 done and the
criteria met (or none), 1 the simulation failed, 2 bad input, 3 the criteria failed.

The sweep's workers (:mod:`cosim.sweeps.pool`) and its fresh per-run processes on Dask
(``python -m cosim.runs.exit SCENARIO OUT [--report] [key=value ...]``) run their runs through
:func:`run_to_exit_code`, so a sweep's run and a ``cosim run`` of the same scenario end alike
without the sweep importing the command line.
"""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Sequence

from cosim.errors import InputError, SimulationFailed

__all__ = ["run_to_exit_code", "main"]


def run_to_exit_code(scenario: str, out: Path | str, sets: Sequence[str] = (), report: bool = False,
                     prediction: bool = True) -> int:
    """Run ``scenario`` with the ``key=value`` overrides ``sets`` into the run folder ``out`` (with
    ``report.html`` if ``report``; without the stability prediction unless ``prediction``); the
    error line goes to stderr as ``cosim run`` prints it."""
    from cosim.results.criteria import report_verdict
    from cosim.runs.scenario import run_scenario

    try:
        res = run_scenario(scenario, list(sets), Path(out), write_report=report,
                           prediction=prediction)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except SimulationFailed as exc:
        print(f"failed: {exc}", file=sys.stderr)
        return 1
    if res.status != "ok":
        print(f"failed: {res.failed_component or 'run'} at t={res.failed_time_s} s: {res.reason}",
              file=sys.stderr)
        return 1
    return 3 if report_verdict(out) == "fail" else 0


def main(argv: Sequence[str]) -> int:
    """``SCENARIO OUT [--report] [--no-prediction] [key=value ...]``."""
    args = list(argv)
    report = "--report" in args
    if report:
        args.remove("--report")
    prediction = "--no-prediction" not in args
    if not prediction:
        args.remove("--no-prediction")
    if len(args) < 2:
        print("usage: python -m cosim.runs.exit SCENARIO OUT [--report] [key=value ...]", file=sys.stderr)
        return 2
    scenario, out, *sets = args
    return run_to_exit_code(scenario, out, sets, report, prediction)


if __name__ == "__main__":
    from cosim.process import exit_process

    exit_process(main(sys.argv[1:]))
