"""ControllerBlock: the paper's planner (adaptive DS + PO + potential factor learning) and the
tan-BLF/BFNN controller as one sampled block (ports as in docs/interfaces.md).

Sampling. The planner runs on a counted grid ``t_k = t0 + k T``, ``T = 1/controller.rate``
(paper: 100 Hz). In torque mode the BLF/BFNN/torque loop runs on a finer counted grid
``T_in = T / N``, ``N = controller.inner_rate / controller.rate`` (an integer; default 1 kHz, the
usual torque-loop rate: with Table I gains a 100 Hz sample-and-hold torque loop destabilises the
Panda's light wrist/lateral modes). In ``step(t, h)`` every sample with ``t_j <= t`` (within
1e-9 T_in) is processed with the inputs present at the step start; outputs are written at the
sample and held (zero-order hold) until the next one. All outputs declare ``depends_on=()``. If
``h > T_in`` the catch-up samples of a step see the same inputs.

Discrete-time limits (measured): the planner integrates the force error
with an effective gain ``K_eff = K_r + |f_n|/F_d + K_u |f|^2`` (m/(N s)); with tissue tangent
stiffness k the sampled planner needs roughly ``K_eff k T < 1`` (and less when the robot lags).
Table I gains (K_r 0.1, K_u 0.5) on ~850 N/m tissue oscillate at a 100 Hz planner in torque mode
and are stable at 1 kHz; at 100 Hz K_r 0.03, K_u 0.1 track 5 N. In torque mode the master must step
the block at the inner rate (e.g. every 1 ms); catch-up samples inside one long step see stale
inputs, which is a slower torque loop in disguise.

One sample k (inputs: F_e = sensor.force, xi = probe.position, xi_dot = probe.velocity, q, qd):

1. k = 0: the reference starts at the measured pose, ``xi_a = xi`` (so ``|e_1(0)| = 0 < gamma``);
   the BFNN input centre is ``xi``; the orientation to hold is ``R(q)`` (torque mode).
2. Contact detection: contact once ``|F_e| > force.contact_threshold`` (latched by default,
   ``force.contact_latch``; unlatched: contact ends below half the threshold). ``F_d = 0`` before
   contact (free space). The setpoint schedule ``force.setpoints`` ("5,9,13,17", N) advances every
   ``force.setpoint_period`` s counted from the first contact (or from t0 if
   ``force.schedule_from_contact`` is false). Direction: ``measured`` = ``F_e/|F_e|`` (falls back
   to ``force.normal`` while ``|F_e|`` is below half the threshold), ``fixed`` = ``force.normal``.
   Contact transition: with ``force.ramp_time`` ``t_r > 0`` the first setpoint is ramped,
   ``|F_d| = F_d,0 min(1, (t_k - t_c)/t_r)`` from the first contact ``t_c`` (later setpoint changes
   stay steps). The probe arrives with the DS speed; a step to F_d at first contact makes the
   planner's force loop start with a large error on top of the impact transient (default 0 = step).
   Before contact the planner sees ``F_e = 0`` (a reading below the threshold is treated as sensor
   offset/noise): the probe follows the nominal DS. Feeding the raw reading with ``F_d = 0`` would
   build a virtual wall where ``K_r |F_e| = |f(xi)|`` below the threshold, and contact would never be
   detected (seen in case 2: equilibrium at 0.39 N with a 1 N threshold).
3. Planner: :func:`controller.laws.planner_step` with ``xi_d_dot = f(xi_a)`` (the DS is evaluated
   on the reference state), then ``xi_a += T xi_a_dot`` after the outputs are written.
4. ``po.energy += T P_tot``, ``po.port_energy += T (-xi_dot . F_e)``.
5. every inner sample: ``e_1 = xi - xi_ref`` with ``xi_ref = xi_a,k + (t - t_k) xi_a_dot,k``;
   torque mode: BLF with ``alpha_1 = xi_a_dot - Delta_1 Y``,
   ``alpha_1_dot = (xi_a_dot,k - xi_a_dot,k-1)/T - Delta_1 Y'(e_1)(xi_dot - xi_a_dot)`` (finite
   difference of the planner velocity), BFNN estimates, ``F_c`` (:func:`controller.blf.blf_force`),
   ``tau`` (:func:`controller.panda.task_torque`), BFNN weights advanced by explicit Euler over T_in.
   If ``|e_1i| >= gamma_i`` (the constraint is already lost) the barrier terms use ``e_1`` clipped to
   ``0.999 gamma`` so the control stays finite; ``blf.margin`` then reports the negative margin.
   The torques pass :func:`actuator_limits` (torque and torque-rate clip below the Panda's
   limits); while a clip acts the BFNN weight laws are frozen (conditional integration,
   docs/design.md "Actuator limits and anti-windup"); ``limits.clip`` reports the cut.
   ideal mode: the BLF is bypassed (``robot.tau = 0``); ``probe.position_cmd = xi_a``,
   ``probe.velocity_cmd = xi_a_dot``.
6. Speed bounds and scan phases: the nominal DS is norm-bounded to ``ds.approach_speed`` before
   contact and ``ds.scan_speed`` in contact, ``xi_a_dot`` to ``ds.speed_max``
   (:func:`controller.laws.planner_step`); from ``scan.lift_off_time`` the planner withdraws along
   the last measured outward normal at ``scan.lift_off_speed`` with ``F_d = 0`` (the safety retract's
   motion); ``scan.sliding`` marks the sliding segment.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import math
from operator import itemgetter
from typing import Any, NamedTuple

import numpy as np

from cosim.block import Block, BlockError, Variable, real_vector
from cosim.codegen import fast_function, flat_function
from cosim.ops import ops

from controller import bfnn, blf, ds, laws, panda
from controller.layout import PLAN_IN, PLAN_OUT, inner_layouts
from controller.parameters import PARAM_INDEX, PARAMETERS, Parameter, parse_setpoints
from controller.state import ControllerState
from robots.panda import LIMITS

#: what the compiled laws are written in (their on-disk cache is keyed by these sources)
_SOURCES = (Path(__file__).resolve().parent, Path(__file__).resolve().parents[1] / "robots")

__all__ = ["ControllerBlock", "PARAMETERS", "Parameter", "parse_setpoints"]




def _variables() -> list[Variable]:
    vs: list[Variable] = []
    for name, n, typ, unit, default, _chk, desc in PARAMETERS:
        if n is None:
            vs.append(Variable(name, "parameter", typ, default, unit if typ == "Real" else "",
                               f"{desc} [{unit}]" if unit else desc))
        else:
            vs += real_vector(name, n, "parameter", unit, f"{desc} [{unit}]", default)
    vs += real_vector("sensor.force", 3, "input", "N", "measured force of tissue on probe, W")
    vs += real_vector("probe.position", 3, "input", "m", "probe tip position, W")
    vs += real_vector("probe.velocity", 3, "input", "m/s", "probe tip velocity, W")
    vs += real_vector("robot.q", 7, "input", "rad", "joint angles", list(panda.Q_START))
    vs += real_vector("robot.qd", 7, "input", "rad/s", "joint velocities")
    out = dict(causality="output", depends_on=())
    vs += real_vector("probe.position_cmd", 3, "output", "m", "commanded probe position xi_a (ideal mode), W")
    vs += real_vector("probe.velocity_cmd", 3, "output", "m/s", "commanded probe velocity xi_a_dot (ideal mode), W")
    vs += real_vector("robot.tau", 7, "output", "N.m", "joint torques (torque mode)")
    vs += real_vector("force.desired", 3, "output", "N", "desired force F_d, W")
    vs += [Variable("force.desired_normal", unit="N", description="desired normal force |F_d|", **out),
           Variable("force.measured_normal", unit="N", description="measured force along the F_d direction", **out),
           Variable("force.error_normal", unit="N", description="measured minus desired normal force", **out),
           Variable("force.contact", unit="1", description="1 when contact is detected", **out)]
    vs += real_vector("ds.xi_a", 3, "output", "m", "adaptive DS reference xi_a, W")
    vs += real_vector("ds.xi_a_dot", 3, "output", "m/s", "adaptive DS velocity xi_a_dot, W")
    vs += [Variable("ds.lambda_norm", unit="1", description="Frobenius norm of Lambda_P", **out)]
    vs += real_vector("blf.e1", 3, "output", "m", "tracking error e_1 = xi - xi_a, W")
    vs += [Variable("blf.margin", unit="m", description="min over axes of gamma_i - |e_1i|", **out)]
    vs += real_vector("blf.force", 3, "output", "N", "task-space control force F_c (torque mode), W")
    vs += [Variable("po.power", unit="W", description="P_tot of eq. 28 (non-passive if > 0)", **out),
           Variable("po.energy", unit="J", description="integral of P_tot", **out),
           Variable("po.ref_power", unit="W", description="P_ref of eq. 22", **out),
           Variable("po.ref_star_power", unit="W", description="P_ref* of eq. 23", **out),
           Variable("po.port_power", unit="W", description="physical port power -xi_dot . F_e", **out),
           Variable("po.port_energy", unit="J", description="integral of the port power", **out),
           Variable("tank.energy", unit="J", description="energy-tank level (tank.energy_init if disabled)", **out),
           Variable("tank.scale", unit="1", description="tank availability applied to the planner output", **out)]
    # -- safety retract (cosim.safety, action: retract); kept last so earlier value references hold
    vs += [Variable("safety.retract", "input", "Real", 0.0, "1",
                    "1 = retract: the planner commands xi_a_dot = safety.retract_speed * omega along the "
                    "last measured outward normal omega = F_e/|F_e| (force.normal if none yet), F_d = 0"),
           Variable("safety.retract_speed", "parameter", "Real", 0.05, "m/s",
                    "retract speed along the outward normal [m/s]")]
    vs += [Variable("limits.clip", unit="N.m", description="largest cut of the torque and torque-rate "
                    "limits on the last inner sample, max_j |tau_law,j - tau_j| (0 = within the limits)", **out),
           Variable("scan.sliding", unit="1", description="1 in the sliding segment: in contact, "
                    "scan.settle_time after F_d reached its first setpoint, before the lift-off", **out)]
    # the planner's outputs hold between its samples t_k = t0 + k T: discrete for FMI importers
    planned = {p.removesuffix("[*]") for p in _PLAN_OUT}
    return [dataclasses.replace(v, variability="discrete") if v.name.split("[")[0] in planned else v
            for v in vs]


def actuator_limits(tau, tau_prev, P, T):
    """The torques the robot accepts (backend generic): ``tau`` (N m) clipped to
    ``+-limits.torque_scale tau_max`` and its change from ``tau_prev`` to
    ``+-limits.rate_scale tau_rate_max T`` (``robots.panda.LIMITS``; a scale of 0 leaves that
    limit off). Returns ``(tau_limited, clip)``, ``clip = max_j |tau_j - tau_limited_j|`` (N m)."""
    o = ops(tau, tau_prev)
    tau, tau_prev = o.vec(tau), o.vec(tau_prev)
    out = tau
    rs, ts = P["limits.rate_scale"], P["limits.torque_scale"]
    if rs > 0:
        d = o.vec([rs * r * T for r in LIMITS["tau_rate_max"]])
        out = o.fmin(o.fmax(out, tau_prev - d), tau_prev + d)
    if ts > 0:
        m = o.vec([ts * x for x in LIMITS["tau_max"]])
        out = o.fmin(o.fmax(out, -m), m)
    dev = o.fabs(tau - out)
    clip = dev[0]
    for j in range(1, 7):
        clip = o.fmax(clip, dev[j])
    return out, clip


def torque_law(e1c, xi_dot, xa_dot, xa_ddot, z, W_D, W_C, W_G, F_e, q, qd, R_d, P, spec, T,
               tau_prev=None):
    """BLF + BFNN + Panda torque map of one sample (backend generic; P: parameter dict, T: s).

    With ``tau_prev`` (the torques of the previous sample, N m) the torques pass
    :func:`actuator_limits`, and the BFNN weight laws integrate only while no limit clips
    (conditional integration, docs/design.md "Actuator limits and anti-windup"): the factor
    ``k = clip(1 - clip / limits.windup_band, 0, 1)`` scales the weight rates.

    Returns ``(F_c, W_D_next, W_C_next, W_G_next, tau, clip)`` (``clip`` 0 without ``tau_prev``).
    """
    gamma, d1 = P["blf.gamma"], P["blf.delta1"]
    alpha1 = blf.virtual_control(xa_dot, e1c, gamma, d1)
    e2 = xi_dot - alpha1
    alpha1_dot = blf.virtual_control_rate(xa_ddot, e1c, xi_dot - xa_dot, gamma, d1)
    hf = bfnn.features(z, spec)
    D_hat, C_hat, G_hat = bfnn.estimates(W_D, W_C, W_G, hf)
    F_c = blf.blf_force(e1c, e2, alpha1, alpha1_dot, D_hat, C_hat, G_hat, F_e, gamma,
                        P["blf.delta_p"], P["blf.delta_r"], P["blf.boundary_layer"], P["blf.sign_mode"])
    dWD, dWC, dWG = bfnn.weight_rates(W_D, W_C, W_G, hf, e2, alpha1, alpha1_dot,
                                      (P["bfnn.nu_D"], P["bfnn.nu_C"], P["bfnn.nu_G"]),
                                      (P["bfnn.beta_D"], P["bfnn.beta_C"], P["bfnn.beta_G"]))
    tau = panda.task_torque(q, qd, F_c, R_d, P["robot.q_start"], P["robot.K_orient"], P["robot.D_orient"],
                            P["robot.K_null"], P["robot.D_null"], P["robot.tool_offset"],
                            bool(P["robot.gravity_comp"]))
    if tau_prev is None:
        return F_c, W_D + T * dWD, W_C + T * dWC, W_G + T * dWG, tau, 0.0
    tau, clip = actuator_limits(tau, tau_prev, P, T)
    o = ops(tau, clip)
    k = o.fmin(o.fmax(1.0 - clip / P["limits.windup_band"], 0.0), 1.0) * T
    return F_c, W_D + k * dWD, W_C + k * dWC, W_G + k * dWG, tau, clip


def inner_law(xi, xi_dot, F_e, q, qd, dt, xi_a_k, xa_dot, xa_ddot, xi0, R_d, W_D, W_C, W_G, tau_prev,
              P, spec, T):
    """One whole inner (torque-mode) sample, backend generic: reference, tracking error, barrier
    margin, clipped error, BFNN input and :func:`torque_law` (the compiled path is this function on
    CasADi symbols, the NumPy path this function on arrays).

    ``xi_ref = xi_a_k + dt xa_dot`` (dt = t - t_k); ``tau_prev`` the previous sample's torques (N m).
    Returns ``(e1, margin, F_c, tau, clip, W_D', W_C', W_G')``.
    """
    o = ops(xi, xi_dot, F_e, q, qd, dt, xi_a_k, W_D)
    gamma = P["blf.gamma"]
    xi, xi_dot = o.vec(xi), o.vec(xi_dot)
    e1 = xi - (o.vec(xi_a_k) + dt * o.vec(xa_dot))
    marg = blf.margin(e1, gamma)
    e1c = o.fmin(o.fmax(e1, -0.999 * gamma), 0.999 * gamma)
    zp = (xi - o.vec(xi0)) / P["bfnn.pos_scale"]
    zv = xi_dot / P["bfnn.vel_scale"]
    z = o.vertcat(*[zp[i] for i in range(3)], *[zv[i] for i in range(3)])
    F_c, W_D1, W_C1, W_G1, tau, clip = torque_law(e1c, xi_dot, xa_dot, xa_ddot, z, W_D, W_C, W_G, F_e,
                                                  q, qd, R_d, P, spec, T, tau_prev)
    return e1, marg, F_c, tau, clip, W_D1, W_C1, W_G1


#: inputs read from ``values`` by the compiled inner sample, in buffer order (23 values)
_FAST_IN = ("probe.position[*]", "probe.velocity[*]", "sensor.force[*]", "robot.q[*]", "robot.qd[*]")
#: DS fields defined in controller.ds (compiled planners of these may be indexed on disk)
_BUILTIN_FIELDS = frozenset({"ds1", "ds2", "limit_cycle", "line"})
#: planner-sample outputs, in the order the planner writes them
_PLAN_OUT = ("probe.position_cmd[*]", "probe.velocity_cmd[*]", "ds.xi_a[*]", "ds.xi_a_dot[*]",
             "force.desired[*]", "force.desired_normal", "force.measured_normal", "force.error_normal",
             "force.contact", "ds.lambda_norm", "po.power", "po.energy", "po.ref_power",
             "po.ref_star_power", "po.port_power", "po.port_energy", "tank.energy", "tank.scale")
#: compiled inner-sample outputs written to ``values`` (buffer order after e1 and margin)
_FAST_OUT = ("blf.e1[*]", "blf.margin", "blf.force[*]", "robot.tau[*]", "limits.clip")


def _runs(vrs) -> list[tuple[slice, int, int]]:
    """``vrs`` as runs of consecutive value references: ``(slice of values, start, stop)`` with
    start/stop the positions in ``vrs``."""
    out, a = [], 0
    for j in range(1, len(vrs) + 1):
        if j == len(vrs) or vrs[j] != vrs[j - 1] + 1:
            out.append((slice(vrs[a], vrs[j - 1] + 1), a, j))
            a = j
    return out


class _Plan(NamedTuple):
    """Results of one planner evaluation (:func:`controller.laws.planner_step` and the port power)."""

    xa_dot: list          # xi_a_dot (m/s, W), 3 floats
    lambda_norm: float    # Frobenius norm of Lambda_P
    corr: np.ndarray      # learned correction of Lambda_P (3 x 3)
    P_ref: float
    P_star: float
    P_tot: float
    E_next: float         # tank energy after the sample
    a: float              # tank availability
    port_power: float     # -xi_dot . F_e


#: compiled planner: input slices the planner sample fills, output positions it reads
#: v_max of the planner when no speed bound is set (m/s): the bound never acts
_NO_SPEED_LIMIT = 1e9
_PLAN_Y_XA_DOT = PLAN_OUT["xa_dot"]
_PLAN_Y_CORR = PLAN_OUT["corr"]
_plan_scalars = itemgetter(*(PLAN_OUT.index(k) for k in (
    "lambda_norm", "P_ref", "P_star", "P_tot", "E_next", "a", "port_power")))


class ControllerBlock(Block):
    """Planner + controller of the paper (see module docstring)."""

    model_name = "Controller"
    description = ("Passivity-based adaptive DS planner with tan-BLF/BFNN task-space controller "
                   "(robust passivity DS paper, eq. 3-9, 22-40)")
    #: s, the communication step FMI importers default to: one sample at the default controller.rate
    default_step_size = 0.01

    def __init__(self, **params: Any):
        super().__init__(_variables())
        self._st: ControllerState | None = None
        if params:
            self.configure(**params)

    # -- parameters -------------------------------------------------------------------------
    def configure(self, **params: Any) -> None:
        """Set parameters by name; vector parameters take the whole vector (``blf.gamma=[..]``).

        Raises BlockError naming the parameter for unknown names and wrong shapes.
        """
        for name, val in params.items():
            spec = PARAM_INDEX.get(name)
            if spec is None:
                raise BlockError(f"{self.model_name}: unknown parameter {name!r}")
            n = spec.n
            if n is None:
                if np.ndim(val) != 0:
                    raise BlockError(f"{name}: expected a scalar, got shape {np.shape(val)}")
                self.set_by_name(**{name: val})
            else:
                arr = np.asarray(val, dtype=float)
                if arr.shape != (n,):
                    raise BlockError(f"{name}: expected {n} values, got shape {arr.shape}")
                for i in range(n):
                    self.values[self.vr[f"{name}[{i + 1}]"]] = float(arr[i])

    def _p(self, name: str):
        n = PARAM_INDEX[name].n
        if n is None:
            return self.param(name)
        return np.array([self.param(f"{name}[{i + 1}]") for i in range(n)], dtype=float)

    def _read_params(self) -> dict[str, Any]:
        P: dict[str, Any] = {}
        for spec in PARAMETERS:
            name, n, chk = spec.name, spec.n, spec.check
            v = self._p(name)
            if spec.type == "Real":
                arr = np.atleast_1d(np.asarray(v, dtype=float))
                if not np.all(np.isfinite(arr)):
                    raise BlockError(f"{name}: must be finite, got {v!r}")
                bad = (arr <= 0) if chk == "pos" else (arr < 0) if chk == "nonneg" else np.zeros(arr.shape, bool)
                if np.any(bad):
                    i = int(np.argmax(bad))
                    nm = name if n is None else f"{name}[{i + 1}]"
                    rel = "> 0" if chk == "pos" else ">= 0"
                    raise BlockError(f"{nm}: must be {rel}, got {float(arr[i])!r}")
            P[name] = v
        if P["controller.mode"] not in ("ideal", "torque"):
            raise BlockError(f"controller.mode: unknown mode {P['controller.mode']!r} (ideal, torque)")
        if P["adapt.mode"] not in ("rebase", "accumulate"):
            raise BlockError(f"adapt.mode: unknown mode {P['adapt.mode']!r} (rebase, accumulate)")
        if P["blf.sign_mode"] not in ("tanh", "sign"):
            raise BlockError(f"blf.sign_mode: unknown mode {P['blf.sign_mode']!r} (tanh, sign)")
        if P["force.direction"] not in ("measured", "fixed"):
            raise BlockError(f"force.direction: unknown value {P['force.direction']!r} (measured, fixed)")
        nn = np.linalg.norm(P["force.normal"])
        if not nn > 0:
            raise BlockError("force.normal: must be a non-zero vector")
        P["force.normal"] = P["force.normal"] / nn
        self._normal0 = tuple(float(x) for x in P["force.normal"])
        P["_setpoints"] = parse_setpoints(P["force.setpoints"])
        if P["bfnn.n_mf"] < 2:
            raise BlockError(f"bfnn.n_mf: must be >= 2, got {P['bfnn.n_mf']!r}")
        if P["bfnn.n_enhance"] < 0:
            raise BlockError(f"bfnn.n_enhance: must be >= 0, got {P['bfnn.n_enhance']!r}")
        try:
            P["_field"] = ds.make_field(P["ds.kind"], dict(
                plane=P["ds.plane"], goal=P["ds.goal"], Q=P["ds.Q"], center=P["ds.center"],
                K_a=P["ds.K_a"], r0=P["ds.r0"], theta_dot=P["ds.theta_dot"]))
        except ValueError as exc:
            raise BlockError(str(exc)) from None
        return P

    # -- lifecycle --------------------------------------------------------------------------
    def initialize(self, t0: float) -> None:
        P = self._P = self._read_params()
        self._T = 1.0 / P["controller.rate"]
        self._t0 = float(t0)
        self._N = 1
        if P["controller.mode"] == "torque":
            ratio = P["controller.inner_rate"] / P["controller.rate"]
            if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-9 * ratio:
                raise BlockError(f"controller.inner_rate: must be an integer multiple of controller.rate "
                                 f"({P['controller.rate']!r} Hz), got {P['controller.inner_rate']!r} Hz")
            self._N = int(round(ratio))
        self._Tin = self._T / self._N
        self._spec = bfnn.make_spec(int(P["bfnn.n_mf"]), int(P["bfnn.n_enhance"]), int(P["bfnn.seed"]))
        nf = self._spec.n_features
        self._vr_fast_out = self.vrs(*_FAST_OUT)
        #: the same as runs of consecutive value references: (slice of values, start, stop in y's outputs)
        self._fast_out_runs = _runs(self._vr_fast_out)
        self._init_inner_layout(nf)
        self._build_laws(P, nf)
        self._vr_plan_out = self.vrs(*_PLAN_OUT)
        self._plan_out_runs = _runs(self._vr_plan_out)
        self._vr_retract, self._vr_retract_speed = self.vr["safety.retract"], self.vr["safety.retract_speed"]
        self._get_fast_in = itemgetter(*self.vrs(*_FAST_IN))
        self._get_force = itemgetter(*self.vrs("sensor.force[*]"))
        self._get_pos = itemgetter(*self.vrs("probe.position[*]"))
        self._get_vel = itemgetter(*self.vrs("probe.velocity[*]"))
        self._vr_margin = self.vr["blf.margin"]
        self._vr_sliding = self.vr["scan.sliding"]
        self._iv = {k: self.vrs(f"{k}[*]") for k in (
            "sensor.force", "probe.position", "probe.velocity", "robot.q", "robot.qd",
            "probe.position_cmd", "probe.velocity_cmd", "robot.tau", "force.desired", "ds.xi_a",
            "ds.xi_a_dot", "blf.e1", "blf.force")}
        self._st = ControllerState.start(t0, nf, P["tank.energy_init"])
        # initial outputs (nothing committed: the first sample happens in the first step)
        xi = self._in("probe.position")
        self._out("probe.position_cmd", xi)
        self._out("ds.xi_a", xi)
        self._out("probe.velocity_cmd", np.zeros(3))
        self._out("ds.xi_a_dot", np.zeros(3))
        tau = np.zeros(7)
        if P["controller.mode"] == "torque" and P["robot.gravity_comp"]:
            tau = panda.gravity_torque(self._in("robot.q"))
        self._out("robot.tau", tau)
        self._st.tau_prev = np.asarray(tau, dtype=float).reshape(7).copy()
        self._set("blf.margin", float(np.min(P["blf.gamma"])))
        self._set("tank.energy", self._st.tank)
        self._set("tank.scale", 1.0)
        self._set("ds.lambda_norm", math.sqrt(3.0))

    def _init_inner_layout(self, nf: int) -> None:
        """The compiled inner sample's buffer layout and the slices the samples use."""
        vin, vout = self._inner_in, self._inner_out = inner_layouts(nf)
        self._x_inputs = vin.span("xi", "qd")          # read from values in _FAST_IN order
        self._x_dt = vin.index("dt")
        self._x_held = vin.span("xi_a_k", "xa_ddot")   # planner outputs held over the inner samples
        self._x_weights = vin.span("W_D", "W_G")
        self._x_tau_prev = vin["tau_prev"]
        self._y_tau = vout["tau"]
        self._y_outputs = vout.span("e1", "clip")      # written to values in _FAST_OUT order
        self._y_weights = vout.span("W_D", "W_G")
        if (len(self.vrs(*_FAST_IN)) != self._x_inputs.stop - self._x_inputs.start
                or len(self.vrs(*_FAST_OUT)) != self._y_outputs.stop - self._y_outputs.start
                or self._x_inputs.start != 0 or self._x_dt != self._x_inputs.stop):
            raise AssertionError("controller: _FAST_IN/_FAST_OUT do not match the inner layout")

    def _build_laws(self, P, nf):
        T, Tin, spec = self._T, self._Tin, self._spec
        kw = dict(mask=tuple(P["adapt.mask"]), mode=P["adapt.mode"], correction_max=P["adapt.correction_max"],
                  f_on=P["force.contact_threshold"],
                  width=min(P["adapt.switch_width"], P["force.contact_threshold"]),
                  inv_rho_max=P["adapt.inv_rho_max"], tank_enabled=bool(P["tank.enabled"]),
                  E_low=P["tank.energy_low"], E_max=P["tank.energy_max"],
                  output_speed_max=P["ds.speed_max"] if P["ds.speed_max"] > 0 else None)
        K_r, K_u = P["adapt.K_r"], P["adapt.K_u"]

        def plan(f, F_e, F_d, corr, E, v_max):
            return laws.planner_step(f, F_e, F_d, corr, E, K_r, K_u, T, speed_max=v_max, **kw)

        def inner(*a):
            return inner_law(*a, P, spec, Tin)

        self._plan, self._inner = plan, inner
        self._fast = self._fast_plan = None
        self._fast_views = False     # the state's W_* are views of the compiled inner sample's input buffer
        if not P["controller.compiled"]:
            return
        import os

        compile_c = os.environ.get("COSIM_CASADI_CC", "") != "0"
        # exact key: repr of Python floats round-trips (NumPy's array repr does not)
        key = (repr(sorted((k, repr(v.tolist() if isinstance(v, np.ndarray) else v))
                           for k, v in P.items() if k != "_field")), nf, T, Tin)
        if P["controller.mode"] == "torque":
            shapes = self._inner_in.shapes
            self._fast = fast_function(("inner",) + key, lambda: flat_function("cosim_inner", inner, shapes),
                                       compile_c, sources=_SOURCES)
            # one call per inner sample: inputs and dt in, the outputs back, and the new BFNN weights
            # and torques copied into the input the next sample starts from
            # (and the outputs written straight into values, in _FAST_OUT order)
            xw, yw, yt = self._x_weights, self._y_weights, self._y_tau
            y0 = self._y_outputs.start
            self._inner_call = self._fast.into(
                [(yw.start, yw.stop, xw.start), (yt.start, yt.stop, self._x_tau_prev.start)],
                [(dst.start, y0 + a, y0 + b) for dst, a, b in self._fast_out_runs])
        # the planner (field + planner_step) compiled: only worth it as C code (the in-memory
        # Function's call costs more than NumPy); user plug-in fields that are not CasADi-clean stay NumPy
        field = P["_field"]

        def plan_flat(xi_a, F_e, F_d, corr, E, xi_dot, F_meas, v_max):
            xa_dot, Lam, corr1, _LR, _Xi, P_ref, P_star, P_tot, E_next, a = plan(field(xi_a), F_e, F_d, corr,
                                                                                E, v_max)
            o = ops(Lam)
            return (xa_dot, o.sqrt(o.sumsqr(Lam)), corr1, P_ref, P_star, P_tot, E_next, a,
                    laws.port_power(xi_dot, F_meas))

        if compile_c:
            try:
                fp = fast_function(("plan", P["ds.kind"]) + key, lambda: flat_function(
                    "cosim_plan", plan_flat, PLAN_IN.shapes), compile_c,
                    persist=P["ds.kind"] in _BUILTIN_FIELDS, sources=_SOURCES)
            except Exception:   # noqa: BLE001 - a plug-in field that cannot take CasADi symbols
                fp = None
            if fp is not None and fp.backend == "c":
                self._fast_plan = fp

    def _fast_sync(self) -> None:
        """Compiled inner sample: copy the planner-held state into the input buffer and make the
        BFNN weights views of it (after initialisation, a planner sample or a state restore)."""
        ff, st = self._fast, self._st
        if ff is None or st is None or st.xi0 is None:
            return
        x, L = ff.x, self._inner_in
        x[L["xi_a_k"]], x[L["xa_dot"]], x[L["xa_ddot"]], x[L["xi0"]] = st.xi_a_k, st.xa_dot, st.xa_ddot, st.xi0
        x[L["R_d"]] = np.asarray(st.R_d, dtype=float).reshape(9)
        if self._fast_views:
            return
        self._fast_views = True
        for k in ("W_D", "W_C", "W_G", "tau_prev"):
            W = getattr(st, k)
            if not (isinstance(W, np.ndarray) and W.base is x):
                view = x[L[k]].reshape(L.shape(k) if k != "tau_prev" else (7,))
                view[...] = W
                setattr(st, k, view)

    def _in(self, name):
        v = self.values
        return np.array([v[i] for i in self._iv[name]], dtype=float)

    def _out(self, name, arr):
        v = self.values
        for i, x in zip(self._iv[name], arr):
            v[i] = float(x)

    def _set(self, name, x):
        self.values[self.vr[name]] = float(x)

    def step(self, t: float, h: float) -> None:
        Tin, st, t0 = self._Tin, self._st, self._t0
        t_end = t + 1e-9 * Tin
        k = st.k
        tj = t0 + k * Tin
        while tj <= t_end:
            if k % self._N == 0:
                self._planner_sample(t0 + st.kp * self._T)
                st.kp += 1
            self._control_sample(tj)
            k = st.k = k + 1
            tj = t0 + k * Tin

    # -- one planner sample (module docstring, steps 1-4) ------------------------------------
    # 3-vectors as tuples/lists here (NumPy's per-operation cost on 3 elements dominates this
    # sample); the held state stays NumPy, as the inner sample and the NumPy law use it
    def _planner_sample(self, tk: float) -> None:
        st, v = self._st, self.values
        F_e = self._get_force(v)
        xi_dot = self._get_vel(v)
        if st.xi_a is None:
            self._first_sample()
        nF, n = self._detect_contact(F_e, tk)
        mag, F_d = self._desired_force(tk, n)
        xl = st.xi_a.tolist()
        F_plan = F_e if st.contact else (0.0, 0.0, 0.0)  # free space: below-threshold force = offset/noise
        v_max = self._P["ds.scan_speed" if st.contact else "ds.approach_speed"]
        v_max = v_max if v_max > 0 else _NO_SPEED_LIMIT
        if self._fast_plan is not None:
            plan = self._plan_compiled(xl, F_plan, F_d, xi_dot, F_e, v_max)
        else:
            plan = self._plan_numpy(st.xi_a, F_plan, F_d, xi_dot, F_e, v_max)
        xdl, mag, F_d, lifting = self._retract(F_e, nF, plan.xa_dot, mag, F_d, tk)
        self._commit(tk, F_e, n, xl, xdl, mag, F_d, plan)
        self.values[self._vr_sliding] = 1.0 if self._sliding(tk, lifting) else 0.0

    def _sliding(self, tk: float, lifting: bool) -> bool:
        """In the sliding segment at t_k: in contact, ``scan.settle_time`` after the F_d ramp, before
        the lift-off."""
        st, P = self._st, self._P
        if lifting or not st.contact or st.t_contact is None:
            return False
        return tk >= st.t_contact + P["force.ramp_time"] + P["scan.settle_time"] - 1e-9 * self._T

    def _first_sample(self) -> None:
        """Step 1: the reference and the BFNN input centre start at the measured pose; torque mode
        holds the orientation ``R(q)``."""
        st, P = self._st, self._P
        xi = np.array(self._get_pos(self.values), dtype=float)
        st.xi_a = xi.copy()
        st.xi0 = xi.copy()
        if P["controller.mode"] == "torque":
            st.R_d = panda.forward_kinematics(self._in("robot.q"), P["robot.tool_offset"])[1]

    def _detect_contact(self, F_e, tk: float):
        """Step 2, contact: updates the contact flag (and the first contact time); returns ``|F_e|``
        and the direction of F_d."""
        P, st = self._P, self._st
        F0, F1, F2 = F_e
        nF = math.sqrt(F0 * F0 + F1 * F1 + F2 * F2)
        thr = P["force.contact_threshold"]
        if nF > thr:
            if not st.contact:
                st.contact = True
                if st.t_contact is None:
                    st.t_contact = tk
        elif st.contact and not P["force.contact_latch"] and nF < 0.5 * thr:
            st.contact = False
        n = self._normal0
        if P["force.direction"] == "measured" and nF >= 0.5 * thr:
            n = (F0 / nF, F1 / nF, F2 / nF)
        return nF, n

    def _desired_force(self, tk: float, n):
        """Step 2, schedule: ``(|F_d|, F_d)`` at t_k along the direction n (0 before contact)."""
        P, st = self._P, self._st
        mag = 0.0
        if st.contact:
            origin = st.t_contact if P["force.schedule_from_contact"] else self._t0
            sp = P["_setpoints"]
            idx = min(int(math.floor((tk - origin) / P["force.setpoint_period"] + 1e-9)), len(sp) - 1)
            mag = float(sp[max(idx, 0)])
            ramp = P["force.ramp_time"]
            if ramp > 0.0 and idx <= 0:
                mag *= min(1.0, max(tk - st.t_contact, 0.0) / ramp)
        return mag, [mag * n[0], mag * n[1], mag * n[2]]

    def _plan_compiled(self, xl, F_plan, F_d, xi_dot, F_e, v_max) -> _Plan:
        """Step 3 as one C call: the compiled field + planner_step (+ the port power)."""
        st, fp = self._st, self._fast_plan
        # the input in its layout's order (PLAN_IN): xi_a, F_e, F_d, corr (row-major), E, xi_dot,
        # F_meas, v_max
        yl = fp.fill_call(0, fp.y.size, xl, F_plan, F_d, st.corr.reshape(9), float(st.tank),
                          xi_dot, F_e, float(v_max))
        lam_norm, P_ref, P_star, P_tot, E_next, a, pp = _plan_scalars(yl)
        return _Plan(yl[_PLAN_Y_XA_DOT], lam_norm, np.array(yl[_PLAN_Y_CORR]).reshape(3, 3),
                     P_ref, P_star, P_tot, E_next, a, pp)

    def _plan_numpy(self, xi_a, F_plan, F_d, xi_dot, F_e, v_max) -> _Plan:
        """Step 3 in NumPy (the field evaluated on the reference state)."""
        st = self._st
        f = np.asarray(self._P["_field"](xi_a), dtype=float).reshape(3)
        (xa_dot, Lam, corr, L_R, Xi, P_ref, P_star, P_tot, E_next, a) = self._plan(
            f, np.array(F_plan, dtype=float), np.array(F_d), st.corr, st.tank, v_max)
        xdl = np.asarray(xa_dot, dtype=float).reshape(3).tolist()
        lam_norm = float(np.linalg.norm(Lam))
        P_ref, P_star, P_tot, a = (float(np.asarray(x).reshape(())) for x in (P_ref, P_star, P_tot, a))
        corr = np.asarray(corr, dtype=float).reshape(3, 3)
        E_next = float(np.asarray(E_next).reshape(()))
        pp = float(laws.port_power(np.array(xi_dot), np.array(F_e)))
        return _Plan(xdl, lam_norm, corr, P_ref, P_star, P_tot, E_next, a, pp)

    def _retract(self, F_e, nF: float, xdl, mag: float, F_d, tk: float):
        """Safety retract and scan lift-off: remembers the last measured outward normal; while
        ``safety.retract`` is set (or from ``scan.lift_off_time`` on), overrides the planner
        velocity with the motion along it at ``safety.retract_speed`` (``scan.lift_off_speed``) and
        drops F_d. Returns ``(xi_a_dot, |F_d|, F_d, withdrawing)``."""
        st, v, P = self._st, self.values, self._P
        if nF >= 0.5 * P["force.contact_threshold"]:     # last measured outward normal
            F0, F1, F2 = F_e
            st.retract_omega = (F0 / nF, F1 / nF, F2 / nF)
        lift = P["scan.lift_off_time"]
        s_r = None
        if v[self._vr_retract] > 0.5:   # away from the tissue
            s_r = v[self._vr_retract_speed]
        elif lift > 0 and tk >= self._t0 + lift - 1e-9 * self._T:
            s_r = P["scan.lift_off_speed"]
        if s_r is not None:
            omega = st.retract_omega
            if omega is None:
                omega = self._normal0
            xdl = [s_r * omega[0], s_r * omega[1], s_r * omega[2]]
            mag, F_d = 0.0, [0.0, 0.0, 0.0]
        return xdl, mag, F_d, s_r is not None

    def _commit(self, tk: float, F_e, n, xl, xdl, mag: float, F_d, plan: _Plan) -> None:
        """Steps 3-4 after the plan: held state, outputs, then ``xi_a += T xi_a_dot``."""
        st, T, v = self._st, self._T, self.values
        st.corr = plan.corr
        st.tank = float(plan.E_next)
        st.po_energy += T * float(plan.P_tot)
        st.port_energy += T * plan.port_power
        if st.kp > 0:
            xp = st.xa_dot
            xdd = [(xdl[0] - xp[0]) / T, (xdl[1] - xp[1]) / T, (xdl[2] - xp[2]) / T]
        else:
            xdd = [0.0, 0.0, 0.0]
        st.xa_ddot = np.array(xdd)
        st.xa_dot, st.xi_a_k, st.t_k = np.array(xdl), st.xi_a.copy(), tk
        # outputs (held until the next sample), one pass over precomputed value references
        F0, F1, F2 = F_e
        meas = F0 * n[0] + F1 * n[1] + F2 * n[2]
        c = st.contact
        vals = (xl + xdl + xl + xdl + F_d
                + [mag, meas, meas - mag if c else 0.0, 1.0 if c else 0.0,
                   plan.lambda_norm, float(plan.P_tot), st.po_energy, float(plan.P_ref),
                   float(plan.P_star), plan.port_power, st.port_energy, st.tank, float(plan.a)])
        for dst, a, b in self._plan_out_runs:
            v[dst] = vals[a:b]
        # advance the reference
        st.xi_a = np.array([xl[0] + T * xdl[0], xl[1] + T * xdl[1], xl[2] + T * xdl[2]])
        if self._fast is not None and self._fast_views:
            self._fast.x[self._x_held] = (*xl, *xdl, *xdd)   # the rest of the buffer is held
        else:
            self._fast_sync()

    # -- one inner sample (module docstring, step 5) -----------------------------------------
    def _control_sample(self, tj: float) -> None:
        """Tracking error and (torque mode) BLF + torque map at the inner rate (:func:`inner_law`).

        The reference between planner samples is ``xi_a_k + (t - t_k) xi_a_dot_k`` (the same
        piecewise-linear path the planner integrates).
        """
        P, st = self._P, self._st
        ff = self._fast
        if ff is not None:                  # compiled: one call on a flat buffer, no allocation
            v = self.values
            # the inputs and dt lead the buffer; the new BFNN weights (the state's W_* are views of
            # x) and the torques the next sample's rate limit starts from are carried into x
            self._inner_call(v, 0, 0, self._get_fast_in(v), tj - st.t_k)
            marg = v[self._vr_margin]
            if marg < st.margin_min:
                st.margin_min = marg
            return
        xi = self._in("probe.position")
        xi_dot = self._in("probe.velocity")
        if P["controller.mode"] == "torque":
            e1, marg, F_c, tau, clip, W_D, W_C, W_G = self._inner(
                xi, xi_dot, self._in("sensor.force"), self._in("robot.q"), self._in("robot.qd"),
                tj - st.t_k, st.xi_a_k, st.xa_dot, st.xa_ddot, st.xi0, st.R_d,
                st.W_D, st.W_C, st.W_G, st.tau_prev)
            st.W_D, st.W_C, st.W_G = W_D, W_C, W_G
            st.tau_prev = np.asarray(tau, dtype=float).reshape(7)
            self._out("blf.force", F_c)
            self._out("robot.tau", st.tau_prev)
            self._set("limits.clip", float(np.asarray(clip).reshape(())))
        else:
            gamma = P["blf.gamma"]
            e1 = xi - (st.xi_a_k + (tj - st.t_k) * st.xa_dot)
            marg = blf.margin(e1, gamma)
        marg = float(marg)
        st.margin_min = min(st.margin_min, marg)
        self._out("blf.e1", e1)
        self._set("blf.margin", marg)

    # -- state ------------------------------------------------------------------------------
    def get_internal_state(self) -> Any:
        """The held state as a dict of copies (:meth:`controller.state.ControllerState.to_dict`)."""
        return {} if self._st is None else self._st.to_dict()

    def set_internal_state(self, state: Any) -> None:
        if not state:
            return
        self._st = ControllerState.from_dict(state)
        self._fast_views = False
        self._fast_sync()
