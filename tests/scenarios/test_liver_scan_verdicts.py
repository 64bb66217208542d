"""The liver scan's verdicts each come out the other way on a variant built to fail them: an impact
too fast, a contact without its force ramp, too much friction on the skin, switching without
smooth acceleration (the robot's limits), and the soft tissue that the window without the
lift-off no longer fails."""
from __future__ import annotations

import pytest

import cosim

CTRL = "components.controller.parameters."
PLANT = "components.plant.parameters."


def _run(stop=None, **sets):
    r = cosim.run("liver-scan", set=sets, use="block", prediction=False, check=False, stop_time=stop)
    assert r.status == "ok", r.metrics.get("reason")
    return r.metrics


def _criterion(m, metric):
    [row] = [c for c in m["criteria"] if c["metric"] == metric]
    return row


@pytest.fixture(scope="module")
def nominal():
    return _run()


def test_the_shipped_scan_meets_every_criterion(nominal):
    failed = [c["metric"] for c in nominal["criteria"] if not c["passed"]]
    assert failed == [] and nominal["verdict"] == "pass"
    assert nominal["impact_speed_m_s"] < 0.05
    assert nominal["contact_transition_force_error_max_N"] < 2.0
    assert max(nominal["joint_acceleration_utilisation_max"]) < 1.0
    assert max(nominal["joint_torque_rate_utilisation_max"]) <= 0.8


def test_a_fast_impact_fails_the_impact_speed():
    m = _run(stop=4.0, **{CTRL + "ds.approach_speed": 0.12, CTRL + "ds.speed_max": 0.12})
    assert m["impact_speed_m_s"] > 0.05
    assert not _criterion(m, "impact_speed_m_s")["passed"]


def test_a_contact_without_its_force_ramp_fails_the_transition(nominal):
    # the transition kept 0.5 s long (scan.settle_time): liver-scan's slide starts where its ramp ends
    m = _run(stop=6.0, **{CTRL + "force.ramp_time": 0.0, CTRL + "scan.settle_time": 0.5})
    assert m["contact_transition_force_error_max_N"] > 2.0 > nominal["contact_transition_force_error_max_N"]
    assert not _criterion(m, "contact_transition_force_error_max_N")["passed"]
    # with neither ramp nor settling there is no transition: its criteria fail unmeasured and the
    # force step's error lands in the slide
    m = _run(stop=6.0, **{CTRL + "force.ramp_time": 0.0})
    assert m["contact_transition_force_error_max_N"] is None
    assert not _criterion(m, "contact_transition_force_error_max_N")["passed"]
    assert m["scan_force_max_error_N"] > 2.0 and not _criterion(m, "scan_force_max_error_N")["passed"]


def test_a_slippery_gel_gone_dry_fails_the_shear(nominal):
    m = _run(stop=6.0, **{PLANT + "tissue.friction": 0.6})
    assert m["tangential_force_max_N"] > 2.0 > nominal["tangential_force_max_N"]
    assert not _criterion(m, "tangential_force_max_N")["passed"]


def test_switching_without_smooth_acceleration_is_beyond_the_robots_accelerations():
    """ds.accel_max = 0: the reference steps at the start and at contact, the robust term steps
    the torques at the controller's rate clip and the wrist accelerates beyond its limit (at
    contact: the slow approach's step at the start stays within it)."""
    m = _run(stop=6.0, **{CTRL + "ds.accel_max": 0.0})
    assert max(m["joint_acceleration_utilisation_max"]) > 1.0
    assert not _criterion(m, "joint_acceleration_utilisation_max")["passed"]


@pytest.mark.parametrize("stiffness", [1000.0, 2000.0])
def test_soft_tissue_is_not_failed_by_its_commanded_lift_off(stiffness):
    """The commanded lift-off (F_d dropped to 0) is outside the force window, so soft tissue,
    which unloads slowly, is judged on its scan."""
    m = _run(**{PLANT + "tissue.stiffness": stiffness})
    assert _criterion(m, "force_within_1N_fraction")["passed"]
    assert m["withdrawal_force_excess_max_N"] < 1.0


@pytest.mark.parametrize("sets", [{CTRL + "force.setpoints": "3"}, {PLANT + "tissue.stiffness": 12000.0}],
                         ids=["light press", "stiff tissue"])
def test_the_force_loop_acts_unbounded_along_the_normal(sets):
    """The smooth switching bounds only the part of the planner's output across the normal: along
    it, a rate limit inside the force loop sustains a 1 Hz oscillation that, at F_d = 3 N, lifts
    the probe off the skin twice and, on a tissue twice as stiff, fails nine criteria."""
    m = _run(**sets)
    assert m["scan_contact_losses"] == 0 and m["force_error_oscillation_amplitude_N"] < 0.5
    assert m["contact_transition_force_error_max_N"] < 2.0
    assert m["scan_force_max_error_N"] < 0.6 and m["verdict"] == "pass"
