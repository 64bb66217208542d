"""Parameter sweeps: :mod:`.grid` (the runs of a grid or a Monte-Carlo sample), :mod:`.run` (the
sweep: resumable, each run's record, the table at the end), :mod:`.backends` and :mod:`.pool` (where
the runs go), :mod:`.table` (``sweep.parquet``); the page is :mod:`cosim.report.sweep`."""
from cosim.sweeps.grid import Param, make_runs, parse_grid
from cosim.sweeps.run import STATUS_BY_EXIT, run_sweep
from cosim.sweeps.table import gather

__all__ = ["Param", "parse_grid", "make_runs", "run_sweep", "gather", "STATUS_BY_EXIT"]
