"""plant.solver.ExplicitSolver steps the Panda tree by exactly one communication step per
``advance``, whatever its start time: after a restore to an earlier time, and at a time before
the solver's previous ones, a step from the same state under the same held loads is the same
bits; with several internal steps per communication step it still ends at ``t + h``. Exudyn's
clock is set only where something reads it (plant.solver.reads_time): a load that depends on
time steps at the time it is given, which it does not without the clock."""
from __future__ import annotations

import exudyn.itemInterface as eii
import numpy as np
import pytest

from plant.block import PandaPlant
from plant.checks import make
from plant.robot import DEFAULT_Q_START, gravity_torques, make_robot
from plant.solver import ExplicitSolver, reads_time

H = 1e-3


def _plant():
    tau = list(gravity_torques(make_robot(), DEFAULT_Q_START))
    tau[3] += 2.0                        # the arm moves under the held torques
    return make(PandaPlant, {"robot.tau[*]": tau})


@pytest.mark.parametrize("t", [0.0, 0.25, 17.0, -3.0])
def test_one_advance_is_one_step_of_h_whatever_its_start_time(t):
    b = _plant()
    solver = b.solver
    assert isinstance(solver, ExplicitSolver) and solver.substeps == 1
    assert not solver.clocked            # nothing in the Panda's tree reads the time
    start = solver.get_state()
    for k in range(5):                   # the solver's time moves on ...
        solver.advance(1.0 + k * H, H)
    ahead = [a.copy() for a in solver.get_state()]
    solver.set_state(start)
    once = [a.copy() for a in solver.advance(t, H)]   # ... and a step starts before it
    solver.set_state(start)
    for k in range(5):
        solver.advance(t + k * H, H)
    assert all(np.array_equal(a, b) for a, b in zip(solver.get_state(), ahead))
    solver.set_state(start)
    again = solver.advance(0.5, H)
    assert all(np.array_equal(a, b) for a, b in zip(again, once))     # held loads: time-free
    assert not np.array_equal(once[0], start[0])                     # and the arm moved


def test_several_internal_steps_end_at_the_communication_points_end():
    b = _plant()
    four = ExplicitSolver(b.model.mbs, 4, H)
    four.advance(0.2, H)
    assert four.solver.it.currentTime == pytest.approx(0.2 + H, abs=1e-15)
    assert four.solver.it.currentStepIndex == 5      # four steps, the index one past the last


def _timed_load(b):
    """The plant's tree with a joint-4 torque growing with Exudyn's time (5 N m per s)."""
    mbs = b.model.mbs
    marker = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=b.model.node, coordinate=3))
    mbs.AddLoad(eii.LoadCoordinate(markerNumber=marker, load=0.0,
                                   loadUserFunction=lambda mbs_, t, load: 5.0 * t))
    mbs.Assemble()
    return mbs


def test_what_reads_the_time_is_found():
    b = _plant()
    assert not reads_time(b.model.mbs)
    assert reads_time(_timed_load(b))
    other = _plant().model.mbs
    other.SetPostNewtonUserFunction(lambda mbs_, t: [0.0, 0.0])
    assert reads_time(other)


@pytest.mark.parametrize("clocked", [True, False])
def test_a_load_that_reads_the_time_steps_at_the_time_given_only_with_the_clock(clocked):
    b = _plant()
    solver = ExplicitSolver(_timed_load(b), 1, H)
    assert solver.clocked
    solver.clocked = clocked             # False: the case built to fail, a clock left behind
    start = solver.get_state()
    early = [a.copy() for a in solver.advance(0.3, H)]
    solver.set_state(start)
    late = [a.copy() for a in solver.advance(60.0, H)]
    solver.set_state(start)
    solver.advance(0.3, H)
    solver.set_state(start)
    again = solver.advance(60.0, H)
    assert all(np.array_equal(a, c) for a, c in zip(again, late))
    # about 300 N m more on joint 4 in the late step: its joint 4 moves faster; without the
    # clock both steps see a stale time of a step or so
    faster = late[1][3] - early[1][3]
    assert bool(faster > 1e-3 if clocked else abs(faster) < 1e-4)
    assert bool(solver.solver.it.currentTime == pytest.approx(60.0 + H, abs=1e-12)) is clocked
