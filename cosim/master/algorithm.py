"""The algorithm interface: how a co-simulation algorithm drives the master.

The master (:class:`cosim.master.core.Master`) owns time, the components and their state, the
signal vector and the observers; an algorithm decides which communication steps are taken and how
the components exchange values within one. This is libcosim's split between its execution and
its ``algorithm``.

What an algorithm may call on the master (:class:`MasterView`):

* ``initialize()``: set up and initialise every component in the system's initialisation order,
  read every output at the start time and tell the observers;
* ``write_inputs(slot, t, h)``, ``step(slot, t, h)``, ``read(slot, t)``: the three exchanges of
  one component (its inputs from the signal vector, held over ``[t, t + h]``; its doStep; its
  outputs into the signal vector), from which an algorithm's :meth:`Algorithm.exchange` is made;
* ``communication_step(t, due, h)``: one communication step of the due components, the
  algorithm's own exchange followed by the master's checks and its step observers;
* ``point_reached(t)``: tell the output observers (the recorder) that the run's state at ``t`` is
  a point of its output grid;
* ``save_state()``, ``restore_state(s)``, ``free_state(s)``: roll every component and the
  master's signals back (adaptive step).

The algorithms are siblings behind :class:`Algorithm`: :class:`~cosim.master.fixed_step.Jacobi` and
:class:`~cosim.master.fixed_step.GaussSeidel` (fixed, multi-rate step) and
:class:`~cosim.master.adaptive.Adaptive` (step doubling over one of their exchanges). Their names
are :mod:`cosim.master.schemes`; :func:`cosim.master.registry.algorithm_for` picks one for an
experiment.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, Protocol, Sequence

__all__ = ["Algorithm", "MasterView"]


class MasterView(Protocol):
    """The part of the master an algorithm uses (see the module docstring). Times in s."""
    t0: float
    t_end: float
    h: float
    t: float
    steps: int
    rejected: int
    y: list[float]
    extrapolation: str
    record_every: int
    step_residual: float

    def initialize(self) -> None: ...
    def write_inputs(self, slot: Any, t: float, h: float) -> None: ...
    def step(self, slot: Any, t: float, h: float) -> None: ...
    def read(self, slot: Any, t: float) -> None: ...
    def communication_step(self, t: float, due: Sequence[Any], h: float) -> None: ...
    def point_reached(self, t: float) -> None: ...
    def save_state(self) -> Any: ...
    def restore_state(self, state: Any) -> None: ...
    def free_state(self, state: Any) -> None: ...


class Algorithm(ABC):
    """A co-simulation algorithm (see the module docstring).

    ``name`` is the coupling scheme recorded as ``master`` in ``metrics.json``.
    """
    name: str = ""

    def setup(self, master: MasterView) -> None:
        """Check that the master's system suits the algorithm (an :class:`~cosim.errors.InputError`
        names what does not) before anything is initialised."""

    def initialize(self, master: MasterView) -> None:
        """Initialise the components (the master's initialisation order)."""
        master.initialize()

    @abstractmethod
    def exchange(self, master: MasterView, due: Sequence[Any], t: float, h: float) -> None:
        """The due components' exchange over one communication step ``[t, t + h]``: whose inputs
        are written when, in which order they step, when their outputs are read."""

    @abstractmethod
    def advance(self, master: MasterView, count: int) -> None:
        """Take ``count`` base communication steps from the master's current one (fixed step), or
        the steps that cover them (adaptive)."""

    @abstractmethod
    def run(self, master: MasterView) -> tuple[float, float]:
        """Step from the master's current time to its stop time; return the smallest and largest
        communication step used (s)."""
