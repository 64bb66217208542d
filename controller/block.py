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

Discrete-time limits (measured, see the issue-3 report): the planner integrates the force error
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
   ideal mode: the BLF is bypassed (``robot.tau = 0``); ``probe.position_cmd = xi_a``,
   ``probe.velocity_cmd = xi_a_dot``.
"""
from __future__ import annotations

from pathlib import Path

import math
from typing import Any

import numpy as np

from cosim.block import Block, BlockError, Variable, real_vector

from operator import itemgetter

from controller import bfnn, blf, ds, laws, panda
from cosim.codegen import fast_function, flat_function
from cosim.ops import ops

#: what the compiled laws are written in (their on-disk cache is keyed by these sources)
_SOURCES = (Path(__file__).resolve().parent, Path(__file__).resolve().parents[1] / "robots")

__all__ = ["ControllerBlock", "PARAMETERS"]

# name, n (None = scalar), type, unit, default, check ('pos' > 0, 'nonneg' >= 0, None), description
PARAMETERS: list[tuple] = [
    ("controller.mode", None, "String", "", "ideal", None, "ideal (probe commands) | torque (Panda joint torques)"),
    ("controller.rate", None, "Real", "Hz", 100.0, "pos", "controller sample rate"),
    ("controller.inner_rate", None, "Real", "Hz", 1000.0, "pos", "torque mode: rate of the BLF/torque loop (integer multiple of controller.rate)"),
    ("controller.compiled", None, "Boolean", "", True, None, "torque mode: evaluate the BLF/BFNN/torque law as a compiled CasADi Function (same code, ~2x faster); false = NumPy"),
    ("ds.kind", None, "String", "", "line", None, "nominal DS: ds1 | ds2 | limit_cycle | line | module:function"),
    ("ds.plane", None, "String", "", "xy", None, "plane of the planar fields (xy | xz | yz)"),
    ("ds.goal", 3, "Real", "m", [0.75, 0.16, 0.05], None, "target of the straight-line DS (eq. 40), W"),
    ("ds.Q", 3, "Real", "1/s", [3.0, 3.0, 3.0], "nonneg", "gain diagonal of the straight-line DS (eq. 40)"),
    ("ds.center", 3, "Real", "m", [0.0, 0.0, 0.0], None, "centre of the limit cycle (eq. 37-38), W"),
    ("ds.K_a", None, "Real", "1/s", 4.0, "nonneg", "radial gain of the limit cycle"),
    ("ds.r0", None, "Real", "m", 0.25, "nonneg", "radius of the limit cycle"),
    ("ds.theta_dot", None, "Real", "rad/s", 0.5, None, "angular rate of the limit cycle"),
    ("adapt.K_r", None, "Real", "m/(N.s)", 0.1, "nonneg", "force-error scaling K_r (Table I K_f), eq. 9"),
    ("adapt.K_u", None, "Real", "1/W", 0.5, "nonneg", "passivity learning rate K_u, eq. 29"),
    ("adapt.mode", None, "String", "", "rebase", None, "rebase (eq. 29 each sample) | accumulate (iterative learning)"),
    ("adapt.mask", 3, "Real", "1", [1.0, 1.0, 1.0], "nonneg", "axes the modulation acts on (1 = modulated)"),
    ("adapt.correction_max", None, "Real", "1", 2.0, "nonneg", "Frobenius-norm bound of the learned correction of Lambda_P"),
    ("adapt.inv_rho_max", None, "Real", "1", 10.0, "pos", "upper clip of 1/|rho| (bounds Xi_P)"),
    ("adapt.switch_width", None, "Real", "N", 0.5, "pos", "width of the free-space -> contact blend of Xi_P"),
    ("force.setpoints", None, "String", "", "5", None, "desired normal force magnitudes in N, comma separated, stepped every period"),
    ("force.setpoint_period", None, "Real", "s", 10.0, "pos", "time between setpoint steps"),
    ("force.schedule_from_contact", None, "Boolean", "", True, None, "schedule clock starts at first contact (else at t0)"),
    ("force.contact_threshold", None, "Real", "N", 1.0, "pos", "measured |F_e| above which contact is detected"),
    ("force.contact_latch", None, "Boolean", "", True, None, "contact stays detected after the first contact"),
    ("force.ramp_time", None, "Real", "s", 0.0, "nonneg", "first setpoint ramped linearly from 0 over this time after the first contact (0 = step)"),
    ("force.direction", None, "String", "", "measured", None, "direction of F_d: measured (F_e/|F_e|) | fixed (force.normal)"),
    ("force.normal", 3, "Real", "1", [0.0, 0.0, 1.0], None, "nominal outward normal (W), used for fixed direction and as fallback"),
    ("tank.enabled", None, "Boolean", "", False, None, "energy-tank passivity controller on"),
    ("tank.energy_init", None, "Real", "J", 1.0, "nonneg", "initial tank energy (budget)"),
    ("tank.energy_max", None, "Real", "J", 2.0, "nonneg", "tank capacity"),
    ("tank.energy_low", None, "Real", "J", 0.2, "pos", "energy below which the planner output is scaled down"),
    ("blf.gamma", 3, "Real", "m", [0.05, 0.05, 0.05], "pos", "state constraint |e_1i| < gamma_i (Table I)"),
    ("blf.delta1", 3, "Real", "1/s", [23.0, 23.0, 25.0], "nonneg", "virtual control gain Delta_1 (Table I)"),
    ("blf.delta_p", 3, "Real", "N.s/m", [3.0, 3.0, 3.0], "nonneg", "linear gain delta_p (Table I)"),
    ("blf.delta_r", 3, "Real", "N", [50.0, 50.0, 75.0], "nonneg", "robust gain delta_r (Table I)"),
    ("blf.sign_mode", None, "String", "", "tanh", None, "tanh (boundary layer, default) | sign"),
    ("blf.boundary_layer", None, "Real", "m/s", 0.1, "pos", "boundary layer eps of tanh(e_2/eps)"),
    ("bfnn.beta_D", None, "Real", "1/s", 5.0, "nonneg", "sigma-modification of W_D (Table I)"),
    ("bfnn.beta_C", None, "Real", "1/s", 5.0, "nonneg", "sigma-modification of W_C (Table I)"),
    ("bfnn.beta_G", None, "Real", "1/s", 5.0, "nonneg", "sigma-modification of W_G (Table I)"),
    ("bfnn.nu_D", None, "Real", "1", 0.3, "nonneg", "update gain of W_D (Table I)"),
    ("bfnn.nu_C", None, "Real", "1", 0.3, "nonneg", "update gain of W_C (Table I)"),
    ("bfnn.nu_G", None, "Real", "1", 0.3, "nonneg", "update gain of W_G (Table I)"),
    ("bfnn.pos_scale", None, "Real", "m", 0.2, "pos", "position normalisation of the BFNN input"),
    ("bfnn.vel_scale", None, "Real", "m/s", 0.5, "pos", "velocity normalisation of the BFNN input"),
    ("bfnn.n_mf", None, "Integer", "", 3, None, "Gaussian membership functions per input"),
    ("bfnn.n_enhance", None, "Integer", "", 8, None, "enhancement nodes"),
    ("bfnn.seed", None, "Integer", "", 0, None, "seed of the fixed enhancement weights"),
    ("robot.q_start", 7, "Real", "rad", list(panda.Q_START), None, "null-space posture target"),
    ("robot.K_orient", None, "Real", "N.m/rad", 20.0, "nonneg", "orientation-hold stiffness"),
    ("robot.D_orient", None, "Real", "N.m.s/rad", 1.0, "nonneg", "orientation-hold damping"),
    ("robot.K_null", None, "Real", "N.m/rad", 3.0, "nonneg", "null-space posture stiffness"),
    ("robot.D_null", None, "Real", "N.m.s/rad", 0.3, "nonneg", "null-space posture damping"),
    ("robot.gravity_comp", None, "Boolean", "", True, None, "add the model's joint gravity torque"),
    ("robot.tool_offset", 3, "Real", "m", [0.0, 0.0, 0.20], None, "probe tip in the last link (flange) frame; plant default probe.length 0.20 (Exudyn's model tool HT is 0.11)"),
]

_PARAM_INDEX = {p[0]: p for p in PARAMETERS}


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
    return vs


def parse_setpoints(s: str) -> list[float]:
    try:
        vals = [float(x) for x in str(s).replace(";", ",").split(",") if x.strip()]
    except ValueError:
        raise BlockError(f"force.setpoints: not a comma-separated list of numbers: {s!r}") from None
    if not vals:
        raise BlockError(f"force.setpoints: empty schedule {s!r}")
    if any(v < 0 or not math.isfinite(v) for v in vals):
        raise BlockError(f"force.setpoints: magnitudes must be finite and >= 0, got {s!r}")
    return vals


def torque_law(e1c, xi_dot, xa_dot, xa_ddot, z, W_D, W_C, W_G, F_e, q, qd, R_d, P, spec, T):
    """BLF + BFNN + Panda torque map of one sample (backend generic; P: parameter dict, T: s).

    Returns ``(F_c, W_D_next, W_C_next, W_G_next, tau)``.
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
    return F_c, W_D + T * dWD, W_C + T * dWC, W_G + T * dWG, tau


def inner_law(xi, xi_dot, F_e, q, qd, dt, xi_a_k, xa_dot, xa_ddot, xi0, R_d, W_D, W_C, W_G, P, spec, T):
    """One whole inner (torque-mode) sample, backend generic: reference, tracking error, barrier
    margin, clipped error, BFNN input and :func:`torque_law` (the compiled path is this function on
    CasADi symbols, the NumPy path this function on arrays).

    ``xi_ref = xi_a_k + dt xa_dot`` (dt = t - t_k). Returns ``(e1, margin, F_c, tau, W_D', W_C', W_G')``.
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
    F_c, W_D1, W_C1, W_G1, tau = torque_law(e1c, xi_dot, xa_dot, xa_ddot, z, W_D, W_C, W_G, F_e, q, qd,
                                            R_d, P, spec, T)
    return e1, marg, F_c, tau, W_D1, W_C1, W_G1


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
_FAST_OUT = ("blf.e1[*]", "blf.margin", "blf.force[*]", "robot.tau[*]")


class ControllerBlock(Block):
    """Planner + controller of the paper (see module docstring)."""

    model_name = "Controller"
    description = ("Passivity-based adaptive DS planner with tan-BLF/BFNN task-space controller "
                   "(robust passivity DS paper, eq. 3-9, 22-40)")

    def __init__(self, **params: Any):
        super().__init__(_variables())
        self._st: dict[str, Any] = {}
        if params:
            self.configure(**params)

    # -- parameters -------------------------------------------------------------------------
    def configure(self, **params: Any) -> None:
        """Set parameters by name; vector parameters take the whole vector (``blf.gamma=[..]``).

        Raises BlockError naming the parameter for unknown names and wrong shapes.
        """
        for name, val in params.items():
            spec = _PARAM_INDEX.get(name)
            if spec is None:
                raise BlockError(f"{self.model_name}: unknown parameter {name!r}")
            n = spec[1]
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
        spec = _PARAM_INDEX[name]
        if spec[1] is None:
            return self.param(name)
        return np.array([self.param(f"{name}[{i + 1}]") for i in range(spec[1])], dtype=float)

    def _read_params(self) -> dict[str, Any]:
        P: dict[str, Any] = {}
        for name, n, typ, unit, default, chk, desc in PARAMETERS:
            v = self._p(name)
            if typ == "Real":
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
        self._build_laws(P, nf)
        self._vr_plan_out = self.vrs(*_PLAN_OUT)
        self._vr_retract, self._vr_retract_speed = self.vr["safety.retract"], self.vr["safety.retract_speed"]
        self._get_fast_in = itemgetter(*self.vrs(*_FAST_IN))
        self._get_force = itemgetter(*self.vrs("sensor.force[*]"))
        self._get_pos = itemgetter(*self.vrs("probe.position[*]"))
        self._get_vel = itemgetter(*self.vrs("probe.velocity[*]"))
        self._vr_fast_out = self.vrs(*_FAST_OUT)
        self._vr_margin = self.vr["blf.margin"]
        self._iv = {k: self.vrs(f"{k}[*]") for k in (
            "sensor.force", "probe.position", "probe.velocity", "robot.q", "robot.qd",
            "probe.position_cmd", "probe.velocity_cmd", "robot.tau", "force.desired", "ds.xi_a",
            "ds.xi_a_dot", "blf.e1", "blf.force")}
        self._st = dict(
            k=0, kp=0, xi_a=None, xi_a_k=None, t_k=float(t0), xa_dot=np.zeros(3), xa_ddot=np.zeros(3),
            corr=np.zeros((3, 3)), W_D=np.zeros((nf, 3)), W_C=np.zeros((nf, 3)), W_G=np.zeros((nf, 3)),
            po_energy=0.0, port_energy=0.0, tank=float(P["tank.energy_init"]), contact=False,
            t_contact=None, xi0=None, R_d=None, margin_min=math.inf)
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
        self._set("blf.margin", float(np.min(P["blf.gamma"])))
        self._set("tank.energy", self._st["tank"])
        self._set("tank.scale", 1.0)
        self._set("ds.lambda_norm", math.sqrt(3.0))

    def _build_laws(self, P, nf):
        T, Tin, spec = self._T, self._Tin, self._spec
        kw = dict(mask=tuple(P["adapt.mask"]), mode=P["adapt.mode"], correction_max=P["adapt.correction_max"],
                  f_on=P["force.contact_threshold"],
                  width=min(P["adapt.switch_width"], P["force.contact_threshold"]),
                  inv_rho_max=P["adapt.inv_rho_max"], tank_enabled=bool(P["tank.enabled"]),
                  E_low=P["tank.energy_low"], E_max=P["tank.energy_max"])
        K_r, K_u = P["adapt.K_r"], P["adapt.K_u"]

        def plan(f, F_e, F_d, corr, E):
            return laws.planner_step(f, F_e, F_d, corr, E, K_r, K_u, T, **kw)

        def inner(*a):
            return inner_law(*a, P, spec, Tin)

        self._plan, self._inner = plan, inner
        self._fast = self._fast_plan = None
        self._fast_views = False     # st["W_*"] are views of the compiled inner sample's input buffer
        if not P["controller.compiled"]:
            return
        import os

        compile_c = os.environ.get("COSIM_CASADI_CC", "") != "0"
        # exact key: repr of Python floats round-trips (NumPy's array repr does not)
        key = (repr(sorted((k, repr(v.tolist() if isinstance(v, np.ndarray) else v))
                           for k, v in P.items() if k != "_field")), nf, T, Tin)
        if P["controller.mode"] == "torque":
            shapes = [(3, 1)] * 3 + [(7, 1)] * 2 + [(1, 1)] + [(3, 1)] * 4 + [(3, 3)] + [(nf, 3)] * 3
            self._fast = fast_function(("inner",) + key, lambda: flat_function("cosim_inner", inner, shapes),
                                       compile_c, sources=_SOURCES)
        # the planner (field + planner_step) compiled: only worth it as C code (the in-memory
        # Function's call costs more than NumPy); user plug-in fields that are not CasADi-clean stay NumPy
        field = P["_field"]

        def plan_flat(xi_a, F_e, F_d, corr, E, xi_dot, F_meas):
            xa_dot, Lam, corr1, _LR, _Xi, P_ref, P_star, P_tot, E_next, a = plan(field(xi_a), F_e, F_d, corr, E)
            o = ops(Lam)
            return (xa_dot, o.sqrt(o.sumsqr(Lam)), corr1, P_ref, P_star, P_tot, E_next, a,
                    laws.port_power(xi_dot, F_meas))

        if compile_c:
            try:
                fp = fast_function(("plan", P["ds.kind"]) + key, lambda: flat_function(
                    "cosim_plan", plan_flat, [(3, 1)] * 3 + [(3, 3), (1, 1), (3, 1), (3, 1)]), compile_c,
                    persist=P["ds.kind"] in _BUILTIN_FIELDS, sources=_SOURCES)
            except Exception:   # noqa: BLE001 - a plug-in field that cannot take CasADi symbols
                fp = None
            if fp is not None and fp.backend == "c":
                self._fast_plan = fp

    def _fast_sync(self) -> None:
        """Compiled inner sample: copy the planner-held state into the input buffer and make the
        BFNN weights views of it (after initialisation, a planner sample or a state restore)."""
        ff, st = self._fast, self._st
        if ff is None or st.get("xi0") is None:
            return
        x, nf = ff.x, self._spec.n_features
        x[24:27], x[27:30], x[30:33], x[33:36] = st["xi_a_k"], st["xa_dot"], st["xa_ddot"], st["xi0"]
        x[36:45] = np.asarray(st["R_d"], dtype=float).reshape(9)
        if self._fast_views:
            return
        self._fast_views = True
        for j, k in enumerate(("W_D", "W_C", "W_G")):
            a = 45 + 3 * nf * j
            W = st[k]
            if not (isinstance(W, np.ndarray) and W.base is x):
                view = x[a:a + 3 * nf].reshape(nf, 3)
                view[...] = W
                st[k] = view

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
        Tin, st = self._Tin, self._st
        tol = 1e-9 * Tin
        while self._t0 + st["k"] * Tin <= t + tol:
            tj = self._t0 + st["k"] * Tin
            if st["k"] % self._N == 0:
                self._planner_sample(self._t0 + st["kp"] * self._T)
                st["kp"] += 1
            self._control_sample(tj)
            st["k"] += 1

    # -- one controller sample --------------------------------------------------------------
    def _planner_sample(self, tk: float) -> None:
        # 3-vectors as tuples/lists here (NumPy's per-operation cost on 3 elements dominated this
        # sample); the held state in st stays NumPy, as the inner sample and the NumPy law use it
        P, st, T = self._P, self._st, self._T
        v = self.values
        F_e = self._get_force(v)
        xi_dot = self._get_vel(v)
        torque = P["controller.mode"] == "torque"
        if st["xi_a"] is None:
            xi = np.array(self._get_pos(v), dtype=float)
            st["xi_a"] = xi.copy()
            st["xi0"] = xi.copy()
            if torque:
                st["R_d"] = panda.forward_kinematics(self._in("robot.q"), P["robot.tool_offset"])[1]
        # contact detection and desired force
        F0, F1, F2 = F_e
        nF = math.sqrt(F0 * F0 + F1 * F1 + F2 * F2)
        thr = P["force.contact_threshold"]
        if nF > thr:
            if not st["contact"]:
                st["contact"] = True
                if st["t_contact"] is None:
                    st["t_contact"] = tk
        elif st["contact"] and not P["force.contact_latch"] and nF < 0.5 * thr:
            st["contact"] = False
        n = self._normal0
        if P["force.direction"] == "measured" and nF >= 0.5 * thr:
            n = (F0 / nF, F1 / nF, F2 / nF)
        mag = 0.0
        if st["contact"]:
            origin = st["t_contact"] if P["force.schedule_from_contact"] else self._t0
            sp = P["_setpoints"]
            idx = min(int(math.floor((tk - origin) / P["force.setpoint_period"] + 1e-9)), len(sp) - 1)
            mag = float(sp[max(idx, 0)])
            ramp = P["force.ramp_time"]
            if ramp > 0.0 and idx <= 0:
                mag *= min(1.0, max(tk - st["t_contact"], 0.0) / ramp)
        F_d = [mag * n[0], mag * n[1], mag * n[2]]
        # planner
        xi_a = st["xi_a"]
        xl = xi_a.tolist()
        F_plan = F_e if st["contact"] else (0.0, 0.0, 0.0)  # free space: below-threshold force = offset/noise
        fp = self._fast_plan
        if fp is not None:                  # compiled field + planner_step (one C call)
            x = fp.x
            x[0:9] = (*xl, *F_plan, *F_d)
            x[9:18] = st["corr"].reshape(9)
            x[18:25] = (st["tank"], *xi_dot, *F_e)
            y = fp()
            yl = y.tolist()
            xdl = yl[0:3]
            corr = y[4:13].reshape(3, 3).copy()
            lam_norm, P_ref, P_star, P_tot, E_next, a, pp = (yl[3], yl[13], yl[14], yl[15], yl[16],
                                                             yl[17], yl[18])
        else:
            f = np.asarray(P["_field"](xi_a), dtype=float).reshape(3)
            (xa_dot, Lam, corr, L_R, Xi, P_ref, P_star, P_tot, E_next, a) = self._plan(
                f, np.array(F_plan, dtype=float), np.array(F_d), st["corr"], st["tank"])
            xdl = np.asarray(xa_dot, dtype=float).reshape(3).tolist()
            lam_norm = float(np.linalg.norm(Lam))
            P_ref, P_star, P_tot, a = (float(np.asarray(x).reshape(())) for x in (P_ref, P_star, P_tot, a))
            corr = np.asarray(corr, dtype=float).reshape(3, 3)
            E_next = float(np.asarray(E_next).reshape(()))
            pp = float(laws.port_power(np.array(xi_dot), np.array(F_e)))
        if nF >= 0.5 * thr:                                 # last measured outward normal
            st["retract_omega"] = (F0 / nF, F1 / nF, F2 / nF)
        if v[self._vr_retract] > 0.5:   # safety retract: away from the tissue
            omega = st.get("retract_omega")
            if omega is None:
                omega = self._normal0
            s_r = v[self._vr_retract_speed]
            xdl = [s_r * omega[0], s_r * omega[1], s_r * omega[2]]
            mag, F_d = 0.0, [0.0, 0.0, 0.0]
        st["corr"] = corr
        st["tank"] = float(E_next)
        st["po_energy"] += T * float(P_tot)
        st["port_energy"] += T * pp
        if st["kp"] > 0:
            xp = st["xa_dot"]
            xdd = [(xdl[0] - xp[0]) / T, (xdl[1] - xp[1]) / T, (xdl[2] - xp[2]) / T]
        else:
            xdd = [0.0, 0.0, 0.0]
        st["xa_ddot"] = np.array(xdd)
        st["xa_dot"], st["xi_a_k"], st["t_k"] = np.array(xdl), xi_a.copy(), tk
        # outputs (held until the next sample), one pass over precomputed value references
        meas = F0 * n[0] + F1 * n[1] + F2 * n[2]
        c = st["contact"]
        vals = (xl + xdl + xl + xdl + F_d
                + [mag, meas, meas - mag if c else 0.0, 1.0 if c else 0.0,
                   lam_norm, float(P_tot), st["po_energy"], float(P_ref), float(P_star), pp,
                   st["port_energy"], st["tank"], float(a)])
        for i, x in zip(self._vr_plan_out, vals):
            v[i] = x
        # advance the reference
        st["xi_a"] = np.array([xl[0] + T * xdl[0], xl[1] + T * xdl[1], xl[2] + T * xdl[2]])
        if self._fast is not None and self._fast_views:
            self._fast.x[24:33] = (*xl, *xdl, *xdd)   # xi_a_k, xa_dot, xa_ddot; the rest is held
        else:
            self._fast_sync()

    def _control_sample(self, tj: float) -> None:
        """Tracking error and (torque mode) BLF + torque map at the inner rate (:func:`inner_law`).

        The reference between planner samples is ``xi_a_k + (t - t_k) xi_a_dot_k`` (the same
        piecewise-linear path the planner integrates).
        """
        P, st = self._P, self._st
        ff = self._fast
        if ff is not None:                  # compiled: one call on a flat buffer, no allocation
            v, x = self.values, ff.x
            x[0:23] = self._get_fast_in(v)
            x[23] = tj - st["t_k"]
            y = ff()
            x[45:] = y[14:]                 # BFNN weights (st["W_*"] are views of x)
            for i, yv in zip(self._vr_fast_out, y[0:14].tolist()):
                v[i] = yv
            marg = v[self._vr_margin]
            if marg < st["margin_min"]:
                st["margin_min"] = marg
            return
        xi = self._in("probe.position")
        xi_dot = self._in("probe.velocity")
        if P["controller.mode"] == "torque":
            e1, marg, F_c, tau, W_D, W_C, W_G = self._inner(
                xi, xi_dot, self._in("sensor.force"), self._in("robot.q"), self._in("robot.qd"),
                tj - st["t_k"], st["xi_a_k"], st["xa_dot"], st["xa_ddot"], st["xi0"], st["R_d"],
                st["W_D"], st["W_C"], st["W_G"])
            st["W_D"], st["W_C"], st["W_G"] = W_D, W_C, W_G
            self._out("blf.force", F_c)
            self._out("robot.tau", tau)
        else:
            gamma = P["blf.gamma"]
            e1 = xi - (st["xi_a_k"] + (tj - st["t_k"]) * st["xa_dot"])
            marg = blf.margin(e1, gamma)
        marg = float(marg)
        st["margin_min"] = min(st["margin_min"], marg)
        self._out("blf.e1", e1)
        self._set("blf.margin", marg)

    # -- state ------------------------------------------------------------------------------
    def get_internal_state(self) -> Any:
        return {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in self._st.items()}

    def set_internal_state(self, state: Any) -> None:
        if state is None:
            return
        self._st = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in state.items()}
        self._fast_views = False
        self._fast_sync()
