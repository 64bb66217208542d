"""The implicit integrator's Newton tolerance (plant.solver.NEWTON_RELATIVE_TOLERANCE; the Panda's
``plant.integrator=trapezoidal``) against a tight one: the liver-scan's closed loop stays within
1e-6 rad over its contact phase; dropping the per-step restart, an integration error of the kind
the bound is there to catch, leaves it."""
from __future__ import annotations

import numpy as np
import pytest

from cosim.paths import SCENARIO_DIR
import plant.solver as plant_solver

pytestmark = pytest.mark.skipif(not (SCENARIO_DIR / "liver-scan.yaml").is_file(),
                                reason="liver-scan not present")

#: s: the whole run, its contact phase from the first contact (3.08 s) to the lift-off (12 s)
STOP = 13.0
BOUND_RAD = 1e-6


def _joints(monkeypatch, rel=None, ab=None, restart=True):
    """robot.q (rad, steps x 7) and the contact force (N) of liver-scan to STOP, in-process, with
    the given Newton tolerances (default the plant's), with or without the per-step restart."""
    import cosim

    with monkeypatch.context() as mp:
        if rel is not None:
            mp.setattr(plant_solver, "NEWTON_RELATIVE_TOLERANCE", rel)
            mp.setattr(plant_solver, "NEWTON_ABSOLUTE_TOLERANCE", ab)
        if not restart:   # the start acceleration recomputed at the first step only
            init = plant_solver.IncrementalSolver.__init__

            def once(self, *a, **k):
                init(self, *a, **k)
                real, done = self._init_ic, []

                def first(mbs, sim):
                    if not done:
                        done.append(True)
                        real(mbs, sim)

                self._init_ic = first

            mp.setattr(plant_solver.IncrementalSolver, "__init__", once)
        run = cosim.run("liver-scan", {"components.plant.parameters.plant.integrator": "trapezoidal"},
                        stop_time=STOP, use="block", criteria=False, prediction=False,
                        check=restart)
    c = run.columns
    return np.column_stack([c[f"plant.robot.q[{i}]"] for i in range(1, 8)]), np.asarray(c["plant.contact.force_normal"])


def test_the_plants_tolerance_holds_the_closed_loop_within_1e_6_rad_in_contact(monkeypatch):
    ref, f_ref = _joints(monkeypatch, 1e-12, 1e-14)
    contact = f_ref > 0.0
    assert contact.sum() > 1000 and f_ref.max() > 4.0          # pressing on the abdomen, near F_d
    q, _ = _joints(monkeypatch)
    err = np.abs(q - ref).max(axis=1)
    assert 0.0 < err[contact].max() < BOUND_RAD               # a difference, and within the bound
    # the case built to fail: without the per-step restart the loop leaves the bound by far
    q_no_restart, _ = _joints(monkeypatch, restart=False)
    n = min(len(q_no_restart), len(ref))
    assert np.abs(q_no_restart[:n] - ref[:n]).max(axis=1)[contact[:n]].max() > 100 * BOUND_RAD
