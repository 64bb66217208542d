"""The co-simulation master (see :mod:`cosim.master.core` for the overview).

Modules: :mod:`.schemes` (the coupling schemes' names), :mod:`.algorithm` (the interface an
algorithm implements and what it may call on the master), :mod:`.fixed_step` (Jacobi and
Gauss-Seidel) and :mod:`.adaptive` (the algorithms), :mod:`.registry` (which one runs an
experiment), :mod:`.plan` (slots, ports, schedule of a system), :mod:`.observers`,
:mod:`.safety` and :mod:`.watchdog` (what watches the loop), :mod:`.core` (:class:`Master`),
:mod:`.result` (:class:`RunResult`). A scenario is run end to end by :mod:`cosim.runs`.
"""
from cosim.master.core import Master, note_interrupt
from cosim.master.plan import Plan, Slot, select_columns
from cosim.master.result import RunResult

__all__ = ["Master", "RunResult", "select_columns", "note_interrupt", "Plan", "Slot"]
