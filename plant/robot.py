"""The Panda variant: Franka Emika Panda (Exudyn's ``ManipulatorPANDA``) as an Exudyn kinematic tree.

The arm stands in for the paper's 7-DOF Baxter. It is built from ``exudyn.robotics.models.
ManipulatorPANDA()`` with its standard DH parameters (``LinkDict2Robot``; Exudyn's modified-DH
branch is not implemented) and converted with ``Robot.CreateKinematicTree`` into one
``ObjectKinematicTree`` (7 joint coordinates, base at the W origin, gravity -9.81 m/s^2 along z).

* Joint torques ``robot.tau`` enter the tree's ``jointForceVector`` (positive about each joint axis),
  held constant over the communication step.
* The ultrasound probe and its holder are one rigid body (``probe.mass``, its centre
  ``probe.com`` along the flange z axis and its inertia ``probe.inertia``), merged into the last
  link of the tree; mounted on the flange (origin of the last link frame,
  0.107 m past joint 7) along the flange z axis; the tip is ``probe.length`` past the flange.
* A 6-axis force/torque sensor sits at the flange, between flange and probe. It measures the
  contact wrench moved to the flange, force ``F`` and torque ``(p_tip - p_flange) x F``, plus what
  the probe puts on it: its weight less its inertia ``m (g - a_c)`` at its centre (``a_c`` over the
  step), all in W (:mod:`plant.step_kernel`).
* Contact: the tissue force ``F`` of :mod:`plant.tissue` at the tip state predicted at mid-step
  (joints ``q + qd h/2``: tip position and velocity there) acts on the joints as ``J_tip^T F``
  (N m, ``J_tip`` the tip's translational Jacobian at the same predicted joints), added to the joint
  torques in ``jointForceVector``; set before every internal step (the first from the plant's
  step, later ones in a ``PreStepUserFunction``; both from :class:`plant.step_kernel.PandaStepKernel`,
  which computes the outputs and this load in one compiled call). This is semi-explicit (the force is held over one
  internal step of ``h / plant.substeps``); with tissue tangent stiffness ~1 kN/m against the arm's
  effective tip mass of a few kg, omega h ~ 0.03 at h = 1 ms, far inside the stability limit. The
  tip kinematics are compiled (:mod:`plant.kinematics`, checked against the tree's markers at
  every start): a force load on a tree marker would make every right-hand-side evaluation dearer.

Default start pose (``DEFAULT_Q_START``): the tip at W (0.45, 0.05, 0.30) m, probe pointing straight
down (flange z = -W z), elbow up, 15 cm above the top of the default abdomen (which peaks at
z = 0.15 m at x = 0.5 m). Computed once with :func:`solve_tip_pose` and stored.
"""
from __future__ import annotations

import functools
from operator import add

import numpy as np
import exudyn as exu
import exudyn.itemInterface as eii
from exudyn.robotics.models import ManipulatorPANDA, LinkDict2Robot
import exudyn.robotics as rob

from robots.panda import Q_START, with_load

from plant.breathing import Breathing
from plant.kinematics import PandaKinematics
from plant.step_kernel import PandaStepKernel
from plant.tissue import TissueParams

__all__ = ["PandaModel", "DEFAULT_PROBE", "make_robot", "gravity_torques", "forward_kinematics", "solve_tip_pose",
           "DEFAULT_Q_START", "FLANGE_OFFSET", "DEFAULT_PROBE_LENGTH", "DEFAULT_TIP_START"]

#: the probe and its holder (mass (kg), centre along the flange z (m), inertia diagonal about it
#: (kg m^2)): a 0.4 kg solid cylinder 0.2 m long, 25 mm in radius, from the flange to the tip
DEFAULT_PROBE = (0.4, 0.1, (1.396e-3, 1.396e-3, 1.25e-4))
#: distance from the last link frame origin (joint 7) to the flange (m), stdDH d_7
FLANGE_OFFSET = 0.107
#: flange -> probe tip along the flange z axis (m): hand/adapter plus ultrasound probe
DEFAULT_PROBE_LENGTH = 0.20
#: tip position of the default start pose (m, W)
DEFAULT_TIP_START = (0.45, 0.05, 0.30)
#: joint angles (rad) of the default start pose: solve_tip_pose(DEFAULT_TIP_START, q0=(0, -0.3, 0,
#: -2.2, 0, 1.9, 0.78)) rounded to 1e-4 rad (tip within 0.05 mm, probe axis within 0.01 deg)
DEFAULT_Q_START = Q_START

#: the graphics of each link of the Panda: the plant is never drawn, and a link with graphics of
#: its own (one line of zero length) keeps Exudyn from building the joint and link meshes it
#: draws by default, most of the system's build time
_UNDRAWN = {"type": "Line", "data": [0.0] * 6, "color": [0.0] * 4}

_POSITION = exu.OutputVariableType.Position
_VELOCITY = exu.OutputVariableType.Velocity


def make_robot(probe_length: float = DEFAULT_PROBE_LENGTH, probe=DEFAULT_PROBE):
    """The Exudyn ``Robot`` of the Panda (stdDH), tool = probe tip, gravity on, the rigid probe
    ``probe = (mass (kg), centre along the flange z (m), inertia diagonal about it (kg m^2))``
    merged into the last link (:func:`robots.panda.with_load`)."""
    d = ManipulatorPANDA()
    d["dhMode"] = "stdDH"
    d.pop("Pcontrol", None)  # no built-in joint PD control: torques come from the controller
    d.pop("Dcontrol", None)
    last, merged = d["links"][-1], with_load(*probe)
    last["mass"], last["COM"], last["inertia"] = (float(merged["mass"][6]), list(merged["com"][6]),
                                                  merged["inertia"][6].tolist())
    robot = LinkDict2Robot(d)
    robot.tool = rob.RobotTool(HT=exu.HT(translation=[0.0, 0.0, float(probe_length)]))
    for link in robot.links:
        link.visualization = rob.VRobotLink(showMBSjoint=False, showCOM=False, graphicsData=[dict(_UNDRAWN)])
    return robot


def forward_kinematics(robot, q):
    """Tip position (m, W), flange position (m, W) and flange rotation matrix (W) at joints q."""
    T = robot.LinkHT(list(q))[-1]
    A = np.asarray(T.rotation)
    pf = np.asarray(T.translation)
    pt = pf + A @ np.asarray(robot.tool.HT.translation)
    return pt, pf, A


def gravity_torques(robot, q) -> np.ndarray:
    """Joint torques (N m) that hold the arm against gravity at joints q (massless probe)."""
    return -np.asarray(robot.StaticTorques(robot.JointHT(list(q))))


def solve_tip_pose(robot, tip, q0=DEFAULT_Q_START):
    """Joint angles placing the tip at ``tip`` (m, W) with the probe pointing down (-W z).

    Least squares on position and the flange z axis, with a small pull towards q0 for a unique,
    natural (elbow-up) solution. Used offline to compute :data:`DEFAULT_Q_START`.
    """
    from scipy.optimize import least_squares

    tip = np.asarray(tip, float)
    q0 = np.asarray(q0, float)

    def res(q):
        pt, _, A = forward_kinematics(robot, q)
        return np.concatenate([(pt - tip) * 10.0, A[:, 2] - [0.0, 0.0, -1.0], 1e-3 * (q - q0)])

    lim = [link["jointLimits"] for link in ManipulatorPANDA()["links"]]
    lo = np.array([a for a, _ in lim]) + 1e-3
    hi = np.array([b for _, b in lim]) - 1e-3
    sol = least_squares(res, np.clip(q0, lo, hi), bounds=(lo, hi), xtol=1e-15, ftol=1e-15,
                        gtol=1e-15)
    return sol.x


class PandaModel:
    """Exudyn system of the Panda variant (see module docstring)."""

    def __init__(self, tissue: TissueParams, q_start, probe_length: float = DEFAULT_PROBE_LENGTH,
                 sensor: tuple = (False, False), breathing=None, probe=DEFAULT_PROBE, publish=None):
        self.tissue = tissue
        #: the surface's respiration (plant.breathing.Breathing): the later internal steps' load
        self.breathing = breathing if breathing is not None else Breathing()
        self.robot = robot = make_robot(probe_length, probe)
        self.SC = exu.SystemContainer()
        mbs = self.mbs = self.SC.AddSystem()
        kt = robot.CreateKinematicTree(mbs)
        self.node, self.tree = kt["nodeGeneric"], kt["objectKinematicTree"]
        mbs.SetNodeParameter(self.node, "initialCoordinates", [float(x) for x in q_start])
        mbs.SetObjectParameter(self.tree, "jointForceVector", [0.0] * 7)
        #: ``set_joint_load(tau)``: the tree's joint load (N m, 7 joints), bound once for the per-step path
        self.set_joint_load = functools.partial(mbs.SetObjectParameter, self.tree, "jointForceVector")
        last = robot.NumberOfLinks() - 1
        self.tip_marker = mbs.AddMarker(eii.MarkerKinematicTreeRigid(
            objectNumber=self.tree, linkNumber=last,
            localPosition=[0.0, 0.0, FLANGE_OFFSET + float(probe_length)]))
        self.flange_marker = mbs.AddMarker(eii.MarkerKinematicTreeRigid(
            objectNumber=self.tree, linkNumber=last, localPosition=[0.0, 0.0, FLANGE_OFFSET]))
        self.kin = PandaKinematics(0.0, float(probe_length))
        #: the per-step kinematics, contact, outputs and the F/T sensor's step (``sensor``: its
        #: configuration (active, filtered); ``publish``: its bias and resolution for the kernel to
        #: publish the sample with) in one call (plant.step_kernel)
        self.step_kernel = PandaStepKernel(tissue, self.kin, 0.0, float(probe_length), sensor, probe,
                                           publish)
        self.contact_on = tissue.environment != "none"
        self.substep = 1e-3
        self._tau = (0.0,) * 7    # joint torques from the controller (N m)
        self._tau_c = [0.0] * 7   # contact load J_tip^T F on the joints (N m)
        self._dirty = True        # jointForceVector not yet tau + tau_c
        self._fresh = False       # the coming internal step's contact load is already set
        sd = mbs.systemData

        def pre_step(mbs_, t):
            if self._fresh:   # first internal step: the plant's step set it from the outputs' state
                self._fresh = False
            elif self.contact_on:
                hh = 0.5 * self.substep
                self._set_contact_torque(self.step_kernel.contact_load(
                    sd.GetODE2Coordinates(), sd.GetODE2Coordinates_t(), hh,
                    self.breathing.at(t + hh)))
            if self._dirty:
                self._apply()
            return True

        #: the model's own PreStepUserFunction ``(mbs, t) -> bool`` (the contact load of the later
        #: internal steps); whoever owns the hook calls it
        self.pre_step = pre_step
        mbs.SetPreStepUserFunction(pre_step)
        mbs.Assemble()
        q0 = [float(x) for x in q_start]
        self.kin.check(mbs, self.tip_marker, self.flange_marker, q0, [0.0] * 7)

    def _apply(self) -> None:
        """jointForceVector = joint torques + contact load (N m)."""
        self._dirty = False
        self.set_joint_load(list(map(add, self._tau, self._tau_c)))

    def _set_contact_torque(self, tau_c) -> None:
        if tau_c != self._tau_c:
            self._tau_c = tau_c
            self._dirty = True

    def hold_contact_torque(self, tau_c) -> None:
        """Set the joint load for the first internal step of a communication step: the contact
        load ``tau_c`` (N m, 7 joints; :class:`plant.step_kernel.PandaStepKernel` at the predicted
        mid-step state) plus the held joint torques."""
        if self.contact_on:
            self._set_contact_torque(tau_c)
        if self._dirty:
            self._apply()
        self._fresh = True

    def apply_load(self, tau, tau_c, total) -> None:
        """:meth:`set_inputs` and :meth:`hold_contact_torque` in one: joint torques ``tau`` (N m,
        a 7-tuple, held over the step), the first internal step's contact load ``tau_c`` and
        ``total``, their sum per joint, as the limit guard's law computed it."""
        self._tau = tau
        if self.contact_on:
            self._tau_c = tau_c
        self._dirty = False
        self.set_joint_load(total)
        self._fresh = True

    def set_inputs(self, tau) -> None:
        """Joint torques (N m), held over the step (applied with the contact load)."""
        tau = tuple(tau)
        if tau != self._tau:
            self._tau = tau
            self._dirty = True

    def tip(self):
        """Tip position (m, W) and velocity (m/s, W); lists of 3 floats."""
        mo = self.mbs.GetMarkerOutput
        return mo(self.tip_marker, _POSITION).tolist(), mo(self.tip_marker, _VELOCITY).tolist()
