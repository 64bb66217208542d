"""The contact working point of a scenario, in the frame the reduced model uses.

The reduced loop (:mod:`analysis.model`) is a flat patch: x tangential, z along the outward normal,
the nominal DS a straight line ``f = Q (xi_g - xi)`` with ``xi_g = (0, -target_depth)``. What makes
it describe a scenario as it runs is what it is given at the working point, where the probe presses
``F_d`` into the scenario's own tissue while following the scenario's own DS:

* the contact law there (the scenario's ``tissue.law`` and its parameters with the local
  stiffness; the force field as Hunt-Crossley with ``k = K_e``, ``n = 2``, ``c = 0``);
* the DS's inward normal speed ``f_n = -n . f(xi*)`` (after the scenario's speed bound in contact)
  and its normal gradient ``Q = -n^T (df/dxi) n`` (1/s), evaluated with ``controller.ds`` (the
  field the controller runs) at ``xi* = surface point - d* n``. The straight line reproduces both:
  ``Q_eff = Q``, ``target_depth = d* + f_n / Q``;
* the point itself (for the Panda's task inertia there).

The DS's tangential part does not enter the normal loop at first order on a flat frictionless patch
(the modulation is diagonal in the normal/tangent basis while the force stays normal), so the
reduced model holds the tangential position still. Where the working point varies along the run
(case 2's superellipse, the abdomen's stiffness along x), the one with the largest sampled loop
gain ``k_eff (K_r + f_n / F_d)`` is taken: the boundary of the whole run is the boundary there.
Every choice is recorded in ``describe`` (docs/design.md, "Stability analysis of a scenario").
"""
from __future__ import annotations

import math
from functools import lru_cache
from dataclasses import dataclass, field

import numpy as np

from controller import ds as controller_ds
from controller.parameters import PARAMETERS
from analysis.contact import contact_law, static_indentation, tangent
from plant.contact_laws import DEFAULT_LAW, HUNT_CROSSLEY
from plant.tissue import TissueParams, abdomen_stiffness, superellipse_radius

#: the controller block's parameter defaults (controller/parameters.py)
_CONTROLLER_DEFAULTS = {p.name: p.default for p in PARAMETERS}
#: the plant's tissue defaults (plant/tissue.py)
_TISSUE_DEFAULTS = TissueParams()
#: numerical step of the DS gradient (m)
_GRADIENT_STEP = 1e-6
#: smallest normal gradient used for the equivalent straight line (1/s)
_MIN_NORMAL_GRADIENT = 1e-3
#: the force field's law: F = K_e d^2, Hunt-Crossley with k = K_e, n = 2, c = 0
_FIELD_LAW = (HUNT_CROSSLEY.name, HUNT_CROSSLEY.values(exponent=2.0, damping=0.0))


@dataclass
class WorkingPoint:
    """The contact working point (SI units; vectors in W)."""

    point: np.ndarray             # xi* (m): the probe pressing F_d
    normal: np.ndarray            # outward surface normal at xi*
    stiffness: float              # k of the contact law (its unit)
    law: str                      # the contact law (tissue.law)
    law_parameters: tuple         # its own parameters, in its order
    F_d: float                    # N
    penetration: float            # d* (m): the law's static indentation at F_d
    f_normal: float               # inward normal speed of the nominal DS there (m/s)
    Q: float                      # normal gradient of the nominal DS (1/s)
    describe: list = field(default_factory=list)

    @property
    def target_depth(self) -> float:
        """Depth (m) below the surface of the equivalent straight-line attractor."""
        return self.penetration + self.f_normal / self.Q

    def loop_gain(self, K_r: float) -> float:
        """``k_eff (K_r + f_n / F_d)`` (1/s): the sampled force loop's gain per unit step, with
        ``k_eff`` the law's tangent stiffness at d*."""
        k_eff = tangent(contact_law(self.law), self.stiffness, self.law_parameters, self.penetration)[0]
        return k_eff * (K_r + self.f_normal / self.F_d)


def _get(d: dict, key: str, default):
    return d.get(key, default)


def _vec(d: dict, key: str, default) -> list[float]:
    if key in d and isinstance(d[key], (list, tuple)):
        return [float(v) for v in d[key]]
    out = [float(v) for v in default]
    for i in range(len(out)):
        if f"{key}[{i + 1}]" in d:
            out[i] = float(d[f"{key}[{i + 1}]"])
    return out


def field_of(C: dict):
    """The controller's nominal DS ``f(xi)`` (m/s, W) with the scenario's ``ds.*`` parameters."""
    return controller_ds.make_field(str(_get(C, "ds.kind", _CONTROLLER_DEFAULTS["ds.kind"])), dict(
        plane=str(_get(C, "ds.plane", _CONTROLLER_DEFAULTS["ds.plane"])), goal=_vec(C, "ds.goal", _CONTROLLER_DEFAULTS["ds.goal"]),
        Q=_vec(C, "ds.Q", _CONTROLLER_DEFAULTS["ds.Q"]), center=_vec(C, "ds.center", _CONTROLLER_DEFAULTS["ds.center"]),
        K_a=float(_get(C, "ds.K_a", _CONTROLLER_DEFAULTS["ds.K_a"])), r0=float(_get(C, "ds.r0", _CONTROLLER_DEFAULTS["ds.r0"])),
        theta_dot=float(_get(C, "ds.theta_dot", _CONTROLLER_DEFAULTS["ds.theta_dot"]))))


def _bounded(f, v_max: float):
    """The nominal DS norm-bounded as the controller bounds it in contact (``ds.scan_speed``)."""
    if not v_max > 0:
        return lambda xi: np.asarray(f(xi), float).reshape(3)

    def g(xi):
        v = np.asarray(f(xi), float).reshape(3)
        n = float(np.linalg.norm(v))
        return v if n <= v_max else v * (v_max / n)
    return g


def _normal_terms(f, xi: np.ndarray, n: np.ndarray) -> tuple[float, float]:
    """``(f_n, Q)``: inward normal speed (m/s) and normal gradient (1/s) of f at xi."""
    f0 = f(xi)
    fp, fm = f(xi + _GRADIENT_STEP * n), f(xi - _GRADIENT_STEP * n)
    return float(-n @ f0), float(-n @ (fp - fm) / (2.0 * _GRADIENT_STEP))


def tissue_law(P: dict, file: str) -> tuple[str, tuple]:
    """The scenario's contact law (``tissue.law``) and its parameters' values (``tissue.<name>``,
    else their defaults); an unknown law is an InputError naming the key."""
    name = str(_get(P, "tissue.law", DEFAULT_LAW))
    law = contact_law(name, f"{file}: tissue.law")
    return name, tuple(float(_get(P, f"tissue.{q.name}", q.default)) for q in law.parameters)


def _candidates(P: dict, C: dict, F_d: float, file: str):
    """(point, normal, k, (law, its parameters), label) along the scenario's contact path."""
    env = str(_get(P, "tissue.environment", "flat"))
    k = float(_get(P, "tissue.stiffness", _TISSUE_DEFAULTS.stiffness))
    law = tissue_law(P, file)
    if env == "force_field":
        if law[0] != DEFAULT_LAW:
            raise ValueError(f"{file}: tissue.law {law[0]!r} does not apply: the force_field "
                             "environment has its own law")
        K_e = float(_get(P, "tissue.field_gain", _TISSUE_DEFAULTS.field_gain))
        R0 = float(_get(P, "tissue.field_radius", _TISSUE_DEFAULTS.field_radius))
        cx, cy = _vec(P, "tissue.field_center", _TISSUE_DEFAULTS.field_center)
        start = _vec(P, "probe.position_start", (R0 + 1.0, 0.0, 0.0))
        e = np.array([start[0] - cx, start[1] - cy, 0.0])
        e = e / np.linalg.norm(e) if np.linalg.norm(e) > 0 else np.array([1.0, 0.0, 0.0])
        d = static_indentation(contact_law(_FIELD_LAW[0]), K_e, _FIELD_LAW[1], F_d)
        p = np.array([cx, cy, 0.0]) + (R0 - d) * e
        yield (p + d * e, e, K_e, _FIELD_LAW,
               f"force field, entered from the start position at r = {R0 - d:.4g} m")
    elif env == "irregular":
        a, b = _vec(P, "tissue.object_axes", _TISSUE_DEFAULTS.object_axes)
        m = float(_get(P, "tissue.object_exponent", _TISSUE_DEFAULTS.object_exponent))
        cx, cy = _vec(P, "tissue.object_center", _TISSUE_DEFAULTS.object_center)
        for nu in np.linspace(0.0, 2.0 * math.pi, 73)[:-1]:
            e = np.array([math.cos(nu), math.sin(nu), 0.0])
            R = superellipse_radius(nu, a, b, m)
            yield (np.array([cx, cy, 0.0]) + R * e, e, k, law,
                   f"superellipse boundary at polar angle {math.degrees(nu):.0f} deg (R = {R:.4g} m)")
    elif env == "abdomen":
        cx, _, cz = _vec(P, "tissue.abdomen_center", _TISSUE_DEFAULTS.abdomen_center)
        R = float(_get(P, "tissue.abdomen_radius", _TISSUE_DEFAULTS.abdomen_radius))
        var = float(_get(P, "tissue.stiffness_variation", _TISSUE_DEFAULTS.stiffness_variation))
        lam = float(_get(P, "tissue.stiffness_wavelength", _TISSUE_DEFAULTS.stiffness_wavelength))
        tp = TissueParams(stiffness=k, abdomen_center=(cx, 0.0, cz), stiffness_variation=var,
                          stiffness_wavelength=lam)
        goal = np.array(_vec(C, "ds.goal", _CONTROLLER_DEFAULTS["ds.goal"]))
        y = goal[1]
        # the scanned stretch: from where the approach from the start tip towards its target
        # (ds.goal + ds.approach_shift) first meets the body to above the goal (the slide follows
        # the DS's tangential part), on the body's top
        shift = np.array(_vec(C, "ds.approach_shift", _CONTROLLER_DEFAULTS["ds.approach_shift"]))
        x_hit = _first_contact_x(P, C, goal + shift, (cx, cz), R)
        x_end = float(np.clip(goal[0], cx - 0.8 * R, cx + 0.8 * R))
        x0 = x_hit if x_hit is not None else cx - 0.8 * R
        for x in np.linspace(x0, x_end, 41):
            s = (x - cx) / R
            e = np.array([s, 0.0, math.sqrt(max(1.0 - s * s, 0.0))])
            pt = np.array([cx, y, cz]) + R * e
            unit = contact_law(law[0]).stiffness_unit(law[1])
            yield (pt, e, abdomen_stiffness(float(x), tp), law,
                   f"abdomen surface at x = {x:.3f} m (k = {abdomen_stiffness(float(x), tp):.4g} {unit})")
    elif env in ("flat", "none"):
        h = float(_get(P, "tissue.surface_height", _TISSUE_DEFAULTS.surface_height))
        goal = _vec(C, "ds.goal", _CONTROLLER_DEFAULTS["ds.goal"])
        yield (np.array([goal[0], goal[1], h]), np.array([0.0, 0.0, 1.0]), k, law,
               f"flat surface z = {h:g} m below the DS goal")
    else:
        raise ValueError(f"{file}: tissue.environment {env!r} has no working point for the analysis")


def _first_contact_x(P: dict, C: dict, goal: np.ndarray, axis_xz: tuple, R: float) -> float | None:
    """x (m, W) where the straight path from the Panda's start tip to ``goal`` (m, W, the approach's
    target) first enters the abdomen cylinder; None if it does not."""
    from robots import panda as robot_panda

    q = _vec(P, "robot.q_start", _vec(C, "robot.q_start", _CONTROLLER_DEFAULTS["robot.q_start"]))
    tool = _vec(C, "robot.tool_offset", _CONTROLLER_DEFAULTS["robot.tool_offset"])
    start = np.array(robot_panda.forward_kinematics(np.array(q, float), np.array(tool, float))[0], float).ravel()
    for s in np.linspace(0.0, 1.0, 2001):
        p = start + s * (goal - start)
        if math.hypot(p[0] - axis_xz[0], p[2] - axis_xz[1]) <= R:
            return float(p[0])
    return None


def working_points(data: dict, file: str, F_d: float) -> list[WorkingPoint]:
    """Every candidate working point of the scenario ``data`` at force ``F_d`` (N) along its contact
    path, without those the DS pushes away from the surface (``f_n <= 0``: no pressing contact)."""
    comps = data["system"]["components"]
    P = comps["plant"].get("parameters", {}) or {}
    C = comps["controller"].get("parameters", {}) or {}
    f = _bounded(field_of(C), float(_get(C, "ds.scan_speed", _CONTROLLER_DEFAULTS["ds.scan_speed"])))
    out = []
    for surface, nrm, k, (law, params), label in _candidates(P, C, F_d, file):
        d = static_indentation(contact_law(law), k, params, F_d)
        xi = surface - d * nrm
        fn, Q = _normal_terms(f, xi, nrm)
        if fn > 0:
            out.append(WorkingPoint(xi, nrm, k, law, params, F_d, d, fn, max(Q, _MIN_NORMAL_GRADIENT),
                                    [label]))
    if not out:
        raise ValueError(f"{file}: the nominal DS presses nowhere into the tissue (no working point)")
    return out


def working_point(data: dict, file: str, F_d: float, K_r: float) -> WorkingPoint:
    """The candidate of :func:`working_points` with the largest ``k_eff (K_r + f_n / F_d)``: the
    most demanding for the sampled force loop of a probe that follows its commands."""
    pts = working_points(data, file, F_d)
    best = max(pts, key=lambda w: w.loop_gain(K_r))
    best.describe.append(
        f"worst of {len(pts)} points of the contact path: k_eff (K_r + f_n/F_d) = {best.loop_gain(K_r):.4g} 1/s; "
        f"f_n = {best.f_normal:.4g} m/s, DS normal gradient {best.Q:.4g} 1/s, d* = {best.penetration:.4g} m")
    return best


def _probe(P: dict) -> tuple:
    """The plant's rigid probe (mass (kg), centre along the flange z (m), inertia diagonal
    (kg m^2)) as the scenario sets it, the plant's defaults elsewhere."""
    from plant.robot import DEFAULT_PROBE

    mass, com, inertia = DEFAULT_PROBE
    return (float(_get(P, "probe.mass", mass)), float(_get(P, "probe.com", com)),
            tuple(float(_get(P, f"probe.inertia[{i + 1}]", x)) for i, x in enumerate(inertia)))


@lru_cache(maxsize=32)
def _panda_pose(point: tuple, q_start: tuple, tool: tuple, probe: tuple | None = None) -> tuple:
    """``(q, M(q), R_d)``: joints placing the tip at ``point`` (m, W) in the start orientation, the
    plant's joint-space mass matrix there (kg m^2, 7x7 row-major; with ``probe`` on the flange,
    :func:`_probe`, the plant's default one if None) and that orientation (3x3)."""
    import exudyn as exu
    from scipy.optimize import least_squares

    from plant.robot import PandaModel
    from robots import panda as robot_panda

    q0 = np.array(q_start, float)
    tool_v = np.array(tool, float)
    R0 = np.array(robot_panda.forward_kinematics(q0, tool_v)[1], float)
    target = np.array(point, float)

    def res(q):
        p, R = robot_panda.forward_kinematics(q, tool_v)
        return np.concatenate([10.0 * (np.asarray(p, float) - target),
                               (np.asarray(R, float) - R0).ravel(), 1e-3 * (q - q0)])

    q = least_squares(res, q0, xtol=1e-14, ftol=1e-14, gtol=1e-14).x
    extra = {} if probe is None else {"probe": probe}
    m = PandaModel(TissueParams(environment="none"), q, probe_length=float(tool_v[2]), **extra)
    sims = exu.SimulationSettings()
    sims.staticSolver.verboseMode = 0
    sims.solution.file.write = False     # no solution/ folder in the working directory
    s = exu.MainSolverStatic()
    exu.config.printToConsole = False      # the solver announces itself on stdout
    try:
        s.InitializeSolver(m.mbs, sims)
        s.ComputeMassMatrix(m.mbs)
    finally:
        exu.config.printToConsole = True
    M = np.array(s.GetSystemMassMatrix(), float)
    return tuple(q.tolist()), tuple(M.ravel().tolist()), tuple(R0.ravel().tolist())


def arm_point(C: dict, P: dict, wp: WorkingPoint) -> tuple:
    """The fields of :class:`analysis.arm.ArmPoint` (plain tuples) at the working point."""
    q_start = tuple(_vec(C, "robot.q_start", _vec(P, "robot.q_start", _CONTROLLER_DEFAULTS["robot.q_start"])))
    tool = tuple(_vec(C, "robot.tool_offset", _CONTROLLER_DEFAULTS["robot.tool_offset"]))
    q, M, R = _panda_pose(tuple(float(x) for x in wp.point), q_start, tool, _probe(P))
    gains = ()
    for key in ("blf.gamma", "blf.delta1", "blf.delta_p", "blf.delta_r"):
        gains += tuple(_vec(C, key, _CONTROLLER_DEFAULTS[key]))
    gains += (float(_get(C, "blf.boundary_layer", _CONTROLLER_DEFAULTS["blf.boundary_layer"])),)
    robot = tuple(float(_get(C, k, _CONTROLLER_DEFAULTS[k])) for k in ("robot.K_orient", "robot.D_orient", "robot.K_null", "robot.D_null"))
    return (tuple(float(x) for x in wp.point), tuple(float(x) for x in wp.normal), q, q_start, M, tool, R,
            gains, tuple(_vec(C, "adapt.mask", _CONTROLLER_DEFAULTS["adapt.mask"])), robot)


@lru_cache(maxsize=32)
def _panda_tip(point: tuple, q_start: tuple, tool: tuple, probe: tuple | None = None) -> tuple:
    """``(M, J_v)`` with the tip at ``point`` (m, W), the probe held in the start orientation
    (:func:`_panda_pose`): the joint-space mass matrix (7x7, kg m^2) and the tip's translational
    Jacobian (3x7, m/rad, W)."""
    from robots import panda as robot_panda

    q, M, _ = _panda_pose(point, q_start, tool, probe)
    Jv = np.array(robot_panda.jacobian(np.array(q), np.array(tool, float)), float)[0:3]
    return np.array(M, float).reshape(7, 7), Jv


def _task_inertia(M: np.ndarray, Jv: np.ndarray) -> np.ndarray:
    """``(J_v M^-1 J_v^T)^-1`` (kg, W): the orientation hold is soft, so the tip feels the arm with
    its rotation free."""
    return np.linalg.inv(Jv @ np.linalg.solve(M, Jv.T))


def _panda_inertia(point: tuple, q_start: tuple, tool: tuple) -> tuple:
    """Translational task inertia (kg, W) of the Panda with the tip at ``point`` (m, W)."""
    return tuple(_task_inertia(*_panda_tip(point, q_start, tool)).ravel().tolist())


#: the reduced model's plane for the torque plant: W's x (the reduced x) and z (the reduced z),
#: the plane of the abdomen's normal; the tan-BLF's per-axis gains act on these W axes
PLANE_XZ = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])


def tilt_in(plane: np.ndarray, normal: np.ndarray) -> float:
    """Angle (rad) of the normal from the plane's second axis toward its first."""
    nx, nz = plane.T @ np.asarray(normal, float)
    return float(math.atan2(nx, nz))


def controller_default(name: str):
    """The controller block's default of parameter ``name`` (controller/parameters.py)."""
    return _CONTROLLER_DEFAULTS[name]


def panda_frame_2d(C: dict, P: dict, wp: WorkingPoint, plane: np.ndarray = PLANE_XZ) -> tuple:
    """``((m_xx, m_xz, m_zz), J + M)`` at the working pose: the task inertia (kg) in the reduced
    plane (columns of ``plane``, W) with the motion out of the plane held (``B^T Lambda B``: the
    tan-BLF holds that axis with the same stiff velocity loop as the other two, so it does not move
    freely under in-plane forces), and the plane's rows of the tip's Jacobian (2x7, m/rad) followed
    by the joint-space mass matrix (7x7, kg m^2), flattened: what the torque-rate limit acts through."""
    q0 = tuple(_vec(C, "robot.q_start", _vec(P, "robot.q_start", _CONTROLLER_DEFAULTS["robot.q_start"])))
    tool = tuple(_vec(C, "robot.tool_offset", _CONTROLLER_DEFAULTS["robot.tool_offset"]))
    M, Jv = _panda_tip(tuple(float(x) for x in wp.point), q0, tool, _probe(P))
    M2 = plane.T @ _task_inertia(M, Jv) @ plane
    frame = tuple((plane.T @ Jv).ravel().tolist()) + tuple(M.ravel().tolist())
    return (float(M2[0, 0]), float(0.5 * (M2[0, 1] + M2[1, 0])), float(M2[1, 1])), frame


def blf_2d(C: dict, axes: tuple = (0, 2)) -> tuple:
    """The tan-BLF gains (per W axis, controller parameters) of the reduced axes (W indices)."""
    it, inn = axes
    out = []
    for key in ("blf.gamma", "blf.delta1", "blf.delta_p", "blf.delta_r"):
        g = _vec(C, key, _CONTROLLER_DEFAULTS[key])
        out += [g[it], g[inn]]
    return tuple(out) + (float(_get(C, "blf.boundary_layer", _CONTROLLER_DEFAULTS["blf.boundary_layer"])),)
