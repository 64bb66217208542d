"""The Panda plant's compiled tip kinematics and contact load against Exudyn's own computation, and
the solver's Newton scheme (mass-matrix iteration) against per-step Jacobians."""
from __future__ import annotations

import exudyn as exu
import exudyn.itemInterface as eii
import numpy as np
import pytest

from plant.block import PandaPlant
from plant.robot import DEFAULT_Q_START, PandaModel
from plant.tissue import TissueParams

_P = exu.OutputVariableType.Position
_V = exu.OutputVariableType.Velocity


def _model(q, qd, env="none"):
    m = PandaModel(TissueParams(environment=env), q)
    m.mbs.systemData.SetODE2Coordinates_t(list(qd))
    return m


def test_kinematics_match_exudyn_markers_and_mid_step_prediction():
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = np.array(DEFAULT_Q_START) + rng.uniform(-0.6, 0.6, 7)
        qd = rng.uniform(-1.0, 1.0, 7)
        m = _model(q, qd)
        mo = m.mbs.GetMarkerOutput
        hh = 0.0005
        p, v, pf, pm, vm, J = m.kin(q, qd, hh)
        assert np.allclose(p, mo(m.tip_marker, _P), atol=1e-12)
        assert np.allclose(v, mo(m.tip_marker, _V), atol=1e-12)
        assert np.allclose(pf, mo(m.flange_marker, _P), atol=1e-12)
        # the mid-step values are the same kinematics at q + hh qd
        m2 = _model(q + hh * qd, qd)
        assert np.allclose(pm, m2.mbs.GetMarkerOutput(m2.tip_marker, _P), atol=1e-12)
        assert np.allclose(vm, m2.mbs.GetMarkerOutput(m2.tip_marker, _V), atol=1e-12)
        # J maps joint rates to the tip velocity
        assert np.allclose(np.reshape(J, (3, 7)) @ qd, vm, atol=1e-12)


def test_contact_joint_load_equals_exudyn_tip_force_load():
    """J_tip^T F on the joints is what Exudyn applies for a force F on the tip marker."""
    rng = np.random.default_rng(4)
    q = np.array(DEFAULT_Q_START) + rng.uniform(-0.4, 0.4, 7)
    F = np.array([3.0, -2.0, 7.5])
    m = _model(q, np.zeros(7))
    J = np.reshape(m.kin(q, np.zeros(7))[5], (3, 7))
    from plant.solver import simulation_settings

    s = exu.MainSolverImplicitSecondOrder()
    sim = simulation_settings(1, 1e-3)  # no solution file
    s.InitializeSolver(m.mbs, sim)
    s.ComputeODE2RHS(m.mbs)
    r0 = np.array(s.GetSystemResidual())[:7]
    m.mbs.AddLoad(eii.LoadForceVector(markerNumber=m.tip_marker, loadVector=list(F)))
    m.mbs.Assemble()
    s.InitializeSolver(m.mbs, sim)
    s.ComputeODE2RHS(m.mbs)
    r1 = np.array(s.GetSystemResidual())[:7]
    assert np.allclose(r1 - r0, J.T @ F, rtol=1e-10, atol=1e-10)


#: liver-scan to 0.44 s past the first contact (3.86 s, at the approach speed), F_d ramping
STOP, STEPS = 4.3, 4300


def _liver_scan(stop_time, per_step_jacobian, substeps=1, integrator="trapezoidal"):
    """The closed-loop liver-scan (in-process blocks) to ``stop_time`` (the Newton counts are the
    implicit integrator's); returns the plant block, its Exudyn solver and the recorded data."""
    from cosim.master import Master
    from cosim.scenario.schema import load_scenario
    from cosim.system import build_system

    sc = load_scenario("liver-scan", {"experiment.stop_time": stop_time,
                                      "components.plant.use": "block",
                                      "components.controller.use": "block",
                                      "components.plant.parameters.plant.substeps": substeps,
                                      "components.plant.parameters.plant.integrator": integrator})
    system = build_system(sc)
    try:
        m = Master.from_scenario(sc, system)
        m.initialize()
        plant = system.components["plant"].block
        s = plant.solver.solver
        if per_step_jacobian:  # Exudyn re-requests a Jacobian after the pre-step hook: one every step
            s.newton.modifiedNewtonJacUpdatePerStep = True
        m.advance(m.n_steps())
        counts = (s.it.newtonStepsCount, s.it.newtonJacobiCount) if integrator == "trapezoidal" else None
        return plant, counts, m.recorder.data()
    finally:
        system.terminate()


def test_mass_matrix_newton_matches_per_step_jacobians():
    a, (na, ja), da = _liver_scan(STOP, per_step_jacobian=False)
    assert max(da["plant.contact.force_normal"]) > 2.0   # in contact with the abdomen
    assert ja == 0                                       # no numerical Jacobian was needed
    assert na / STEPS < 3.5
    b, (nb, jb), db = _liver_scan(STOP, per_step_jacobian=True)
    assert jb >= STEPS                                    # the reference differentiated every step
    # both to the plant's Newton tolerance: differences ~1e3 times below the discretisation error
    # (halving the internal step moves the force by 0.12 N, the tip by 47 um)
    assert np.max(np.abs(da["plant.robot.q[1]"] - db["plant.robot.q[1]"])) < 2e-6
    assert np.max(np.abs(da["plant.probe.position[3]"] - db["plant.probe.position[3]"])) < 1e-6
    assert np.max(np.abs(da["plant.contact.force_normal"] - db["plant.contact.force_normal"])) < 1e-3


@pytest.mark.parametrize("integrator", ["trapezoidal", "rk4"])
def test_internal_substeps_refresh_the_contact_load_in_the_pre_step(monkeypatch, integrator):
    """plant.substeps = 2: the second internal step's contact load comes from the pre-step (state
    read from Exudyn); the trajectory stays within the discretisation error of one substep."""
    implicit = integrator == "trapezoidal"
    # contact loads set alone (the pre-step's, and once at initialisation), and joint loads handed
    # to Exudyn (the torques with the contact load, at a step's start or after the pre-step's)
    alone, loads = [], []
    orig, init = PandaModel._set_contact_torque, PandaModel.__init__
    monkeypatch.setattr(PandaModel, "_set_contact_torque",
                        lambda self, tau_c: (alone.append(1), orig(self, tau_c))[1])

    def counted(self, *a, **k):
        init(self, *a, **k)
        set_load = self.set_joint_load
        self.set_joint_load = lambda tau: (loads.append(1), set_load(tau))[1]

    monkeypatch.setattr(PandaModel, "__init__", counted)
    _, c1, d1 = _liver_scan(STOP, False, integrator=integrator)
    assert len(alone) == 1                         # none in a step
    assert len(loads) == STEPS + 1                 # once per step (and once at initialisation)
    alone.clear()
    loads.clear()
    _, c2, d2 = _liver_scan(STOP, False, substeps=2, integrator=integrator)
    assert len(alone) == STEPS + 1                 # once more per step, in the pre-step
    # and handed on where it changed (in contact; free space's is zero throughout)
    assert STEPS + 1 < len(loads) <= 2 * STEPS + 1
    if implicit:                                   # two Newton solves per step, still no Jacobian
        assert c2[1] == 0 and c2[0] > c1[0]
    f1, f2 = d1["plant.contact.force_normal"], d2["plant.contact.force_normal"]
    assert max(f2) > 2.0
    assert np.max(np.abs(f1 - f2)) < 0.3          # N; 0.12 N measured
    assert np.max(np.abs(d1["plant.probe.position[3]"] - d2["plant.probe.position[3]"])) < 2e-4


def test_the_panda_is_built_without_the_meshes_exudyn_draws_by_default(monkeypatch):
    """The plant is never drawn: the kinematic tree gets no joint or link meshes (Exudyn's default
    robot graphics, triangle lists, most of the system's build time)."""
    built = []
    real = eii.VObjectKinematicTree

    def recording(*a, **k):
        built.append(k.get("graphicsDataList", []))
        return real(*a, **k)

    monkeypatch.setattr(eii, "VObjectKinematicTree", recording)
    PandaModel(TissueParams(environment="none"), DEFAULT_Q_START)
    (links,) = built
    assert len(links) == 7
    kinds = {g["type"] for link in links for g in link}
    assert kinds == {"Line"}      # nothing but each link's empty line: no TriangleList
