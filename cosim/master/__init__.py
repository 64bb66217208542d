"""The co-simulation master (see :mod:`cosim.master.core` for the overview).

Modules: :mod:`.plan` (slots, ports, schedule of a system), :mod:`.fixed_step` and
:mod:`.adaptive` (the algorithms), :mod:`.safety` and :mod:`.watchdog` (the loop's monitors),
:mod:`.core` (:class:`Master`), :mod:`.result` (:class:`RunResult`), :mod:`.run`
(:func:`run_scenario`). The run folder is written by :mod:`cosim.results.run_folder`.
"""
from cosim.master.core import Master, note_interrupt
from cosim.master.plan import Plan, Slot, select_columns
from cosim.master.result import RunResult
from cosim.master.run import run_scenario

__all__ = ["Master", "RunResult", "run_scenario", "select_columns", "note_interrupt", "Plan", "Slot"]
