"""The controller block's parameter table, the parsing of its string-valued entries and the checked
reading of all of them at initialisation."""
from __future__ import annotations

import math
from typing import Any, Callable, NamedTuple

import numpy as np

from cosim.block import BlockError

from controller import ds, panda

__all__ = ["Parameter", "PARAMETERS", "PARAM_INDEX", "parse_setpoints", "read_parameters"]


class Parameter(NamedTuple):
    """One parameter of the controller block."""

    name: str
    #: vector length; None for a scalar
    n: int | None
    #: FMI type: Real | Integer | Boolean | String
    type: str
    unit: str
    default: Any
    #: range check of Real values: "pos" (> 0), "nonneg" (>= 0) or None
    check: str | None
    description: str


PARAMETERS: list[Parameter] = [
    Parameter("controller.mode", None, "String", "", "ideal", None, "ideal (probe commands) | torque (Panda joint torques)"),
    Parameter("controller.rate", None, "Real", "Hz", 100.0, "pos", "controller sample rate"),
    Parameter("controller.inner_rate", None, "Real", "Hz", 1000.0, "pos", "torque mode: rate of the BLF/torque loop (integer multiple of controller.rate)"),
    Parameter("controller.compiled", None, "Boolean", "", True, None, "torque mode: evaluate the BLF/BFNN/torque law as a compiled CasADi Function (same code, faster); false = NumPy"),
    Parameter("ds.kind", None, "String", "", "line", None, "nominal DS: ds1 | ds2 | limit_cycle | line | module:function"),
    Parameter("ds.plane", None, "String", "", "xy", None, "plane of the planar fields (xy | xz | yz)"),
    Parameter("ds.goal", 3, "Real", "m", [0.75, 0.16, 0.05], None, "target of the straight-line DS (eq. 40), W"),
    Parameter("ds.approach_shift", 3, "Real", "m", [0.0, 0.0, 0.0], None, "until the first contact the nominal DS is its field moved by this vector (a line DS approaches ds.goal + ds.approach_shift: an approach along the registered skin normal), from it the field itself; W"),
    Parameter("ds.Q", 3, "Real", "1/s", [3.0, 3.0, 3.0], "nonneg", "gain diagonal of the straight-line DS (eq. 40)"),
    Parameter("ds.center", 3, "Real", "m", [0.0, 0.0, 0.0], None, "centre of the limit cycle (eq. 37-38), W"),
    Parameter("ds.K_a", None, "Real", "1/s", 4.0, "nonneg", "radial gain of the limit cycle"),
    Parameter("ds.r0", None, "Real", "m", 0.25, "nonneg", "radius of the limit cycle"),
    Parameter("ds.theta_dot", None, "Real", "rad/s", 0.5, None, "angular rate of the limit cycle"),
    Parameter("adapt.K_r", None, "Real", "m/(N.s)", 0.1, "nonneg", "force-error scaling K_r (Table I K_f), eq. 9"),
    Parameter("adapt.K_u", None, "Real", "1/W", 0.5, "nonneg", "passivity learning rate K_u, eq. 29"),
    Parameter("adapt.mode", None, "String", "", "rebase", None, "rebase (eq. 29 each sample) | accumulate (iterative learning)"),
    Parameter("adapt.mask", 3, "Real", "1", [1.0, 1.0, 1.0], "nonneg", "axes the modulation acts on (1 = modulated)"),
    Parameter("adapt.correction_max", None, "Real", "1", 2.0, "nonneg", "Frobenius-norm bound of the learned correction of Lambda_P"),
    Parameter("adapt.inv_rho_max", None, "Real", "1", 10.0, "pos", "upper clip of 1/|rho| (bounds Xi_P)"),
    Parameter("adapt.switch_width", None, "Real", "N", 0.5, "pos", "width of the free-space -> contact blend of Xi_P"),
    Parameter("force.setpoints", None, "String", "", "5", None, "desired normal force magnitudes in N, comma separated, stepped every period"),
    Parameter("force.setpoint_period", None, "Real", "s", 10.0, "pos", "time between setpoint steps"),
    Parameter("force.schedule_from_contact", None, "Boolean", "", True, None, "schedule clock starts at first contact (else at t0)"),
    Parameter("force.contact_threshold", None, "Real", "N", 1.0, "pos", "measured |F_e| above which contact is detected"),
    Parameter("force.contact_latch", None, "Boolean", "", True, None, "contact stays detected after the first contact"),
    Parameter("force.ramp_time", None, "Real", "s", 0.0, "nonneg", "first setpoint ramped linearly from 0 over this time after the first contact (0 = step)"),
    Parameter("force.direction", None, "String", "", "measured", None, "direction of F_d: measured (F_e/|F_e|) | fixed (force.normal)"),
    Parameter("force.normal", 3, "Real", "1", [0.0, 0.0, 1.0], None, "nominal outward normal (W), used for fixed direction and as fallback"),
    Parameter("tank.enabled", None, "Boolean", "", False, None, "energy-tank passivity controller on"),
    Parameter("tank.energy_init", None, "Real", "J", 1.0, "nonneg", "initial tank energy (budget)"),
    Parameter("tank.energy_max", None, "Real", "J", 2.0, "nonneg", "tank capacity"),
    Parameter("tank.energy_low", None, "Real", "J", 0.2, "pos", "energy below which the planner output is scaled down"),
    Parameter("blf.gamma", 3, "Real", "m", [0.05, 0.05, 0.05], "pos", "state constraint |e_1i| < gamma_i (Table I)"),
    Parameter("blf.delta1", 3, "Real", "1/s", [23.0, 23.0, 25.0], "nonneg", "virtual control gain Delta_1 (Table I)"),
    Parameter("blf.delta_p", 3, "Real", "N.s/m", [3.0, 3.0, 3.0], "nonneg", "linear gain delta_p (Table I)"),
    Parameter("blf.delta_r", 3, "Real", "N", [50.0, 50.0, 75.0], "nonneg", "robust gain delta_r (Table I)"),
    Parameter("blf.sign_mode", None, "String", "", "tanh", None, "tanh (boundary layer, default) | sign"),
    Parameter("blf.boundary_layer", None, "Real", "m/s", 0.1, "pos", "boundary layer eps of tanh(e_2/eps)"),
    Parameter("bfnn.beta_D", None, "Real", "1/s", 5.0, "nonneg", "sigma-modification of W_D (Table I)"),
    Parameter("bfnn.beta_C", None, "Real", "1/s", 5.0, "nonneg", "sigma-modification of W_C (Table I)"),
    Parameter("bfnn.beta_G", None, "Real", "1/s", 5.0, "nonneg", "sigma-modification of W_G (Table I)"),
    Parameter("bfnn.nu_D", None, "Real", "1", 0.3, "nonneg", "update gain of W_D (Table I)"),
    Parameter("bfnn.nu_C", None, "Real", "1", 0.3, "nonneg", "update gain of W_C (Table I)"),
    Parameter("bfnn.nu_G", None, "Real", "1", 0.3, "nonneg", "update gain of W_G (Table I)"),
    Parameter("bfnn.pos_scale", None, "Real", "m", 0.2, "pos", "position normalisation of the BFNN input"),
    Parameter("bfnn.vel_scale", None, "Real", "m/s", 0.5, "pos", "velocity normalisation of the BFNN input"),
    Parameter("bfnn.n_mf", None, "Integer", "", 3, None, "Gaussian membership functions per input"),
    Parameter("bfnn.n_enhance", None, "Integer", "", 8, None, "enhancement nodes"),
    Parameter("bfnn.seed", None, "Integer", "", 0, None, "seed of the fixed enhancement weights"),
    Parameter("robot.q_start", 7, "Real", "rad", list(panda.Q_START), None, "null-space posture target"),
    Parameter("robot.K_orient", None, "Real", "N.m/rad", 20.0, "nonneg", "orientation-hold stiffness"),
    Parameter("robot.D_orient", None, "Real", "N.m.s/rad", 1.0, "nonneg", "orientation-hold damping"),
    Parameter("robot.K_null", None, "Real", "N.m/rad", 3.0, "nonneg", "null-space posture stiffness"),
    Parameter("robot.D_null", None, "Real", "N.m.s/rad", 0.3, "nonneg", "null-space posture damping"),
    Parameter("robot.gravity_comp", None, "Boolean", "", True, None, "add the model's joint gravity torque"),
    Parameter("robot.load_mass", None, "Real", "kg", 0.4, "nonneg", "the load on the flange the controller is told about (the probe and holder), in its gravity torque; its error against the plant's probe.mass is a calibration error"),
    Parameter("robot.load_com", None, "Real", "m", 0.1, None, "the load's centre of mass along the flange z axis"),
    Parameter("sensor.load_mass", None, "Real", "kg", 0.0, "nonneg", "the mass between the F/T sensor and the tool whose weight the controller takes off the measured force (gravity along -z W), a calibration a user states; 0 = the reading as it is (a sensor at the tip)"),
    Parameter("sensor.tare_time", None, "Real", "s", 0.0, "nonneg", "a tare: over this time from the start the controller holds the probe still and averages the reading (less the load's weight) at its planner samples into a zero offset it takes off every later reading; 0 = none"),
    Parameter("orient.follow", None, "Boolean", "", False, None, "torque mode: in contact, turn the held orientation so that the probe's axis points along the inward skin normal estimated from the measured force with the assumed friction removed (orient.friction); the compliant orientation law (robot.K_orient, robot.D_orient) follows it"),
    Parameter("orient.rate_max", None, "Real", "rad/s", 0.25, "pos", "the held orientation turns towards the estimated normal at most at this rate"),
    Parameter("orient.friction", None, "Real", "1", 0.0, "nonneg", "the skin's friction coefficient the normal estimate assumes (its error against the tissue's is a calibration error): the friction it adds back to the measured force before taking its direction"),
    Parameter("orient.filter_time", None, "Real", "s", 0.2, "pos", "time constant of the normal estimate's first-order low-pass"),
    Parameter("limits.torque_scale", None, "Real", "1", 0.95, "nonneg", "commanded joint torques clipped to this fraction of the Panda's tau_max (robots.panda.LIMITS); 0 = no clip"),
    Parameter("limits.rate_scale", None, "Real", "1", 0.95, "nonneg", "commanded torque rate limited to this fraction of the Panda's tau_rate_max; 0 = no limit"),
    Parameter("limits.windup_band", None, "Real", "N.m", 0.05, "pos", "anti-windup: the BFNN weight laws stop integrating once a limit clips by this much"),
    Parameter("ds.approach_speed", None, "Real", "m/s", 0.0, "nonneg", "norm bound of the nominal DS velocity before contact (free-space approach); 0 = none"),
    Parameter("ds.scan_speed", None, "Real", "m/s", 0.0, "nonneg", "norm bound of the nominal DS velocity in contact (scanning); 0 = none"),
    Parameter("ds.speed_max", None, "Real", "m/s", 0.0, "nonneg", "norm bound of the adapted velocity xi_a_dot; 0 = none"),
    Parameter("ds.accel_max", None, "Real", "m/s2", 0.0, "nonneg", "the reference's acceleration where the planner switches: the nominal DS's speed bound ramps at it (from rest at the start, from the approach to the scan speed at contact), and the planner's output moves at most at it over the contact transition (first contact to the end of force.ramp_time) and in the lift-off; 0 = steps"),
    Parameter("ds.normal_accel_max", None, "Real", "m/s2", 0.0, "nonneg", "at first contact, the planner output's acceleration along the contact normal while the approach's velocity turns into the force loop's, until it has caught up (a bumpless entry; then the force loop acts unbounded); 0 = a step"),
    Parameter("scan.lift_off_time", None, "Real", "s", 0.0, "nonneg", "from this time (from t0) the planner lifts the probe off along the outward normal with F_d = 0; 0 = never"),
    Parameter("scan.length", None, "Real", "m", 0.0, "nonneg", "the scan lifts off once the measured tip is this far in a straight line from where the sliding segment began (the path covered), or at scan.lift_off_time if that comes first; 0 = at the time only"),
    Parameter("scan.lift_off_speed", None, "Real", "m/s", 0.02, "pos", "lift-off speed along the outward normal"),
    Parameter("scan.lift_off_distance", None, "Real", "m", 0.0, "nonneg", "the lift-off stops once the measured tip is this far in a straight line from where it began (the probe then held clear of the skin); 0 = it goes on to the run's end"),
    Parameter("scan.settle_time", None, "Real", "s", 0.5, "nonneg", "the sliding segment (scan.sliding) starts this long after F_d reaches its first setpoint"),
    Parameter("robot.tool_offset", 3, "Real", "m", [0.0, 0.0, 0.20], None, "probe tip in the last link (flange) frame; plant default probe.length 0.20 (Exudyn's model tool HT is 0.11)"),
]

#: the table by name
PARAM_INDEX: dict[str, Parameter] = {p.name: p for p in PARAMETERS}


def parse_setpoints(s: str) -> list[float]:
    """The ``force.setpoints`` schedule (N): comma- or semicolon-separated magnitudes, finite, >= 0."""
    try:
        vals = [float(x) for x in str(s).replace(";", ",").split(",") if x.strip()]
    except ValueError:
        raise BlockError(f"force.setpoints: not a comma-separated list of numbers: {s!r}") from None
    if not vals:
        raise BlockError(f"force.setpoints: empty schedule {s!r}")
    if any(v < 0 or not math.isfinite(v) for v in vals):
        raise BlockError(f"force.setpoints: magnitudes must be finite and >= 0, got {s!r}")
    return vals


def read_parameters(param: Callable[[str], Any]) -> dict[str, Any]:
    """Every parameter by name, checked, as the samples use it; ``param(name)`` reads one scalar
    variable of the block (a vector's elements as ``name[i]``).

    Vectors become float arrays, ``force.normal`` is normalised; ``_setpoints`` holds the parsed
    ``force.setpoints`` (N) and ``_field`` the nominal DS field. Raises BlockError naming the
    parameter and the value.
    """
    P: dict[str, Any] = {}
    for spec in PARAMETERS:
        name, n, chk = spec.name, spec.n, spec.check
        v = param(name) if n is None else np.array([param(f"{name}[{i + 1}]") for i in range(n)], dtype=float)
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
