"""Observers of the master (libcosim's observers): what watches a run without being written into
the master's loop.

The master tells each observer

* :meth:`Observer.initialized` once its components are initialised and every output at the start
  time is read;
* :meth:`Observer.step_done` after every communication step it makes (adaptive trial steps
  included), with the outputs just read in the signal vector; an observer may end the run by
  raising (the safety monitor's :class:`~cosim.master.safety.SafetyStop`);
* :meth:`Observer.point_reached` at every point of the run's output grid (each accepted
  communication point, every ``record_every``-th on a fixed step, and the last one).

The recorder (:class:`RecordingObserver`) and the safety monitor
(:class:`~cosim.master.safety.SafetyMonitor`) are the observers every run has; a caller adds its
own with ``Master(..., observers=[...])``.
"""
from __future__ import annotations

from typing import Any

__all__ = ["Observer", "RecordingObserver"]


class Observer:
    """Base class: each hook does nothing unless overridden (the master calls only those that
    are)."""

    def initialized(self, master: Any) -> None:
        """The components are initialised; ``master.y`` holds every output at ``master.t0``."""

    def step_done(self, master: Any, t: float, h: float) -> None:
        """A communication step ``[t, t + h]`` (s) is done; ``master.y`` holds its outputs."""

    def point_reached(self, master: Any, t: float) -> None:
        """``t`` (s) is a point of the run's output grid; ``master.y`` holds the state there."""


class RecordingObserver(Observer):
    """Appends a row to the master's recorder at every output point: the recorded columns of the
    plan, gathered from the signal vector (and from the non-Real getters, which the signal vector
    does not hold)."""

    def __init__(self, recorder, plan):
        self.recorder, self.plan = recorder, plan
        self._row = [0.0] * len(plan.columns)

    def initialized(self, master) -> None:
        self.point_reached(master, master.t0)

    def point_reached(self, master, t: float) -> None:
        y = master.y
        plan = self.plan
        if plan.all_real_in_order:
            self.recorder.append(t, y)
            return
        if plan.rec_get is not None:
            self.recorder.append(t, plan.rec_get(y))
            return
        row = self._row
        for j, s in zip(plan.real_pos, plan.rec_slots):
            row[j] = y[s]
        for j, p, vi in plan.int_cols:
            row[j] = float(getattr(p.comp, f"get_{vi.type.lower()}")([vi.vr])[0])
        self.recorder.append(t, row)
