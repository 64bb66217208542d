"""plant.solver.ExplicitSolver steps the Panda tree by exactly one communication step per
``advance``, whatever its start time: after a restore to an earlier time, and at a time before
the solver's previous ones, a step from the same state under the same held loads is the same
bits; with several internal steps per communication step it still ends at ``t + h``."""
from __future__ import annotations

import numpy as np
import pytest

from plant.block import PandaPlant
from plant.checks import make
from plant.robot import DEFAULT_Q_START, gravity_torques, make_robot
from plant.solver import ExplicitSolver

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
    start = solver.get_state()
    for k in range(5):                   # the solver's time moves on ...
        solver.advance(1.0 + k * H, H)
    ahead = [a.copy() for a in solver.get_state()]
    solver.set_state(start)
    once = [a.copy() for a in solver.advance(t, H)]   # ... and a step starts before it
    assert solver.solver.it.currentTime == pytest.approx(t + H, abs=1e-15)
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
