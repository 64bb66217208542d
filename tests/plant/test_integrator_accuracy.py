"""The Panda plant's integrator (``plant.integrator`` rk4: one RK44 step per communication step,
plant.solver.ExplicitSolver) against a tight reference, the same plant integrated in 8 RK44 steps
per communication step under the same held loads: the liver-scan's closed loop stays within
1e-6 rad over its contact phase. A first-order integrator (Exudyn's explicit Euler), the kind of
error the bound is there to catch, leaves it by far."""
from __future__ import annotations

import numpy as np
import pytest

from cosim.paths import SCENARIO_DIR
import plant.block as plant_block
import plant.solver as plant_solver

pytestmark = pytest.mark.skipif(not (SCENARIO_DIR / "liver-scan.yaml").is_file(),
                                reason="liver-scan not present")

#: s: the run to past its first contact (3.86 s) and into the slide, whose contact phase it checks
STOP = 7.0
BOUND_RAD = 1e-6
REFERENCE_STEPS = 8


def _joints(monkeypatch, internal_steps=None, method=None, integrator=None):
    """robot.q (rad, steps x 7) and the contact force (N) of liver-scan to STOP, in-process: the
    plant's integrator, or RK44 in ``internal_steps`` steps per communication step with the loads
    the plant set held over all of them (no pre-step hook), or Exudyn's explicit ``method``."""
    import cosim

    with monkeypatch.context() as mp:
        if internal_steps is not None:
            mp.setattr(plant_block, "make_solver", lambda integrator, mbs, substeps, h=1e-3, pre_step=None:
                       plant_solver.ExplicitSolver(mbs, internal_steps, h))
        if method is not None:
            mp.setattr(plant_solver.ExplicitSolver, "method", method)
        overrides = {} if integrator is None else {"components.plant.parameters.plant.integrator": integrator}
        run = cosim.run("liver-scan", overrides, stop_time=STOP, use="block", criteria=False,
                        prediction=False, check=method is None)
    c = run.columns
    return (np.column_stack([c[f"plant.robot.q[{i}]"] for i in range(1, 8)]),
            np.asarray(c["plant.contact.force_normal"]))


def test_the_plants_integrator_holds_the_closed_loop_within_1e_6_rad_in_contact(monkeypatch):
    ref, f_ref = _joints(monkeypatch, internal_steps=REFERENCE_STEPS)
    contact = f_ref > 0.0
    assert contact.sum() > 1000 and f_ref.max() > 4.0          # pressing on the abdomen, near F_d
    q, _ = _joints(monkeypatch)
    err = np.abs(q - ref).max(axis=1)
    assert 0.0 < err[contact].max() < BOUND_RAD               # a difference, and within the bound
    # the case built to fail: a first-order step leaves the bound by far
    q_euler, _ = _joints(monkeypatch, method="ExplicitEuler")
    n = min(len(q_euler), len(ref))
    assert np.abs(q_euler[:n] - ref[:n]).max(axis=1)[contact[:n]].max() > 100 * BOUND_RAD


def test_each_integrator_steps_the_arm_and_a_bad_one_is_a_one_line_error():
    """Both integrators turn the arm alike under a held torque over a few steps (apart by less
    than the implicit one's error); an unknown name is the parameter's one-line error."""
    from cosim.block import BlockError
    from plant.block import PandaPlant
    from plant.checks import make
    from plant.robot import DEFAULT_Q_START, gravity_torques, make_robot

    tau = gravity_torques(make_robot(), DEFAULT_Q_START)
    hold = {"robot.tau[*]": list(tau)}
    push = {"robot.tau[*]": [tau[0] + 0.5, *tau[1:]]}    # 0.5 N m more on joint 1: the arm turns

    def q_after(integrator, steps=50):
        b = make(PandaPlant, push, **{"tissue.environment": "none", "plant.integrator": integrator})
        for k in range(steps):
            b.do_step(k * 1e-3, 1e-3)
        assert isinstance(b.solver, plant_solver.INTEGRATORS[integrator])
        return np.asarray(b.get_by_name("robot.q[*]"))

    q_rk4, q_trap = q_after("rk4"), q_after("trapezoidal")
    assert abs(q_rk4[0] - DEFAULT_Q_START[0]) > 1e-4          # joint 1 turned
    assert 0.0 < np.abs(q_rk4 - q_trap).max() < 1e-6
    with pytest.raises(BlockError, match=r"parameter 'plant.integrator' must be one of rk4, "
                                         r"trapezoidal, got 'euler'"):
        make(PandaPlant, hold, **{"tissue.environment": "none", "plant.integrator": "euler"})
