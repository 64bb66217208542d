"""The goals ``cosim bench`` prints beside its ratios (docs/design.md, "How performance is measured").

Each is a bound on a ratio or a realtime factor measured in one process run; no test asserts them.
"""
from __future__ import annotations

__all__ = ["GOAL_MONOLITHIC_RATIO", "GOAL_REALTIME_FACTOR", "GOAL_MAIN_JOB_RTF", "GOAL_FLOOR_RATIO",
           "GOAL_DIRECT_RATIO", "GOAL_OUTSIDE_SOLVE_RATIO", "GOAL_LIBCOSIM_RATIO"]

#: co-sim / monolithic Exudyn script, at most
GOAL_MONOLITHIC_RATIO = 1.15
#: realtime factor (simulated s / wall s) of a variant with in-process blocks, at least
GOAL_REALTIME_FACTOR = 10.0
#: realtime factor of the main job (every component as its FMU), at least
GOAL_MAIN_JOB_RTF = 25.0
#: the main job's step / the plant's bare Exudyn step (the solver's advance), at most
GOAL_FLOOR_RATIO = 1.8
#: co-sim / a hand-written loop over the same blocks (the master's own cost), at most
GOAL_DIRECT_RATIO = 1.25
#: everything of a step outside Exudyn's SolveSteps / SolveSteps itself, at most
GOAL_OUTSIDE_SOLVE_RATIO = 1.0
#: libcosim's step on the same FMUs / the main job's step, at least
GOAL_LIBCOSIM_RATIO = 4.0
