"""Panda kinematics of the controller against Exudyn's robot model (ManipulatorPANDA, stdDH)."""
import numpy as np
import pytest

import exudyn as exu
import exudyn.robotics as rob
from exudyn.robotics.models import ManipulatorPANDA, LinkDict2Robot

from robots import panda
from controller.panda import orientation_error, task_torque


def _robot(tool):
    d = ManipulatorPANDA()
    d["dhMode"] = "stdDH"
    r = LinkDict2Robot(d)
    if tool is not None:
        r.tool = rob.RobotTool(HT=exu.HT(translation=list(tool)))
    return r


QS = [np.random.default_rng(k).uniform(-2.5, 2.5, 7) for k in range(8)] + [np.array(panda.Q_START)]


def test_model_constants_from_exudyn():
    m = panda.panda_model()
    assert np.allclose(m["tool"], [0, 0, 0.11])
    assert m["dh"].shape == (7, 4) and m["dh"][0, 1] == 0.333


@pytest.mark.parametrize("tool", [None, (0.0, 0.0, 0.20)])
@pytest.mark.parametrize("q", QS)
def test_fk_joint_frames_jacobian_gravity_match_exudyn(q, tool):
    r = _robot(tool)
    HT = r.JointHT(list(q))
    for (R, p), T in zip(panda.joint_frames(q), HT):
        T = np.asarray(T)
        assert np.max(np.abs(R - T[:3, :3])) < 1e-9 and np.max(np.abs(p - T[:3, 3])) < 1e-9
    for (R, p), T in zip(panda.link_frames(q), r.LinkHT(list(q))):
        assert np.max(np.abs(p - np.asarray(T)[:3, 3])) < 1e-9
    Ttool = np.asarray(r.LinkHT(list(q))[-1] * r.tool.HT)
    p, R = panda.forward_kinematics(q, tool)
    assert np.max(np.abs(p - Ttool[:3, 3])) < 1e-9
    assert np.max(np.abs(R - Ttool[:3, :3])) < 1e-9
    J = r.Jacobian(HT, toolPosition=Ttool[:3, 3])
    assert np.max(np.abs(panda.jacobian(q, tool) - J)) < 1e-9
    assert np.max(np.abs(panda.gravity_torque(q) + np.asarray(r.StaticTorques(HT)))) < 1e-9


def test_jacobian_matches_finite_difference():
    q = QS[0]
    J = panda.jacobian(q, (0, 0, 0.2))
    for j in range(7):
        dq = np.zeros(7); dq[j] = 1e-7
        dp = (panda.forward_kinematics(q + dq, (0, 0, 0.2))[0] - panda.forward_kinematics(q - dq, (0, 0, 0.2))[0]) / 2e-7
        assert np.allclose(J[:3, j], dp, atol=1e-7)


def test_start_pose_points_down_and_torque_map_properties():
    q = np.array(panda.Q_START)
    p, R = panda.forward_kinematics(q, (0, 0, 0.2))
    assert np.allclose(p, [0.45, 0.05, 0.30], atol=1e-4)
    assert R[:, 2] @ [0, 0, -1] > 0.9999
    # at rest, on target, no task force: only gravity compensation
    tau = task_torque(q, np.zeros(7), np.zeros(3), R, q, tool_offset=(0, 0, 0.2))
    assert np.allclose(tau, panda.gravity_torque(q), atol=1e-9)
    # the null-space posture term produces (almost) no task-space wrench
    J = panda.jacobian(q, (0, 0, 0.2))
    tau_n = task_torque(q, np.zeros(7), np.zeros(3), R, q + 0.1, K_o=0.0, D_o=0.0,
                              tool_offset=(0, 0, 0.2), gravity_comp=False)
    wrench = np.linalg.lstsq(J.T, tau_n, rcond=None)[0]
    assert np.linalg.norm(wrench) < 1e-2 * np.linalg.norm(tau_n)  # damped pseudo-inverse (mu = 1e-3)
    # the task force maps through J_v^T
    tau_f = task_torque(q, np.zeros(7), [1.0, 2.0, 3.0], R, q, tool_offset=(0, 0, 0.2), gravity_comp=False)
    assert np.allclose(tau_f, J[:3].T @ [1.0, 2.0, 3.0], atol=1e-9)
    # orientation error: a small rotation about x is recovered
    a = 1e-3
    Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    assert np.allclose(orientation_error(np.eye(3), Rx), [a, 0, 0], atol=1e-9)
