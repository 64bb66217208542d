"""HTML reports of saved runs (they read result files; they never simulate).

:func:`write_report` writes ``report.html`` of one run folder, :func:`write_comparison` a
side-by-side report of several. The run-folder layout is described in :mod:`cosim.report.data`.
"""
from cosim.report.data import RunData, load_run
from cosim.report.html import render_page, write_comparison, write_report

__all__ = ["RunData", "load_run", "render_page", "write_comparison", "write_report"]
