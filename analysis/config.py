"""Parameters of the reduced closed loop and how they are read from a scenario.

Until the scenario files (``cosim/scenarios/<name>.yaml``) carry every number, a scenario may be a
YAML path or a name; only the keys listed in :data:`_KEYS` are read (nested keys are searched by
their dotted name or their last component), everything else keeps its default. The built-in names
``case1``, ``case2`` and ``liver-scan`` give the paper's numbers when no file exists.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from cosim.errors import InputError
from cosim.master.schemes import DEFAULT_SCHEME, GAUSS_SEIDEL, JACOBI, check_scheme

from cosim.scenario.schema import SCENARIO_DIR  # noqa: E402

#: the coupling schemes a study compares, the default first
SCHEMES_COMPARED = (GAUSS_SEIDEL, JACOBI)

#: the paper's case-1 gain sets (K_r, K_u), Fig. 4 (a)-(c)
CASE1_GAINS = ((0.15, 0.08), (0.5, 0.5), (0.6, 1.1))


@dataclass(frozen=True)
class StabilityConfig:
    """Reduced normal/tangential model of the probe on a flat tissue patch (2-D: x, z; z = outward normal).

    Units: stiffness k in N/m^n, damping c in s/m (Hunt-Crossley F = k d^n (1 + c d_dot), plant/tissue.py),
    F_d in N, K_r in m/(N s), K_u in m s/N (multiplies (F_e-F_d) f^T, applied to f), Q in 1/s,
    target_depth in m (DS attractor below the undeformed surface), mass in kg, servo stiffness N/m,
    servo damping N s/m, step_size in s, cutoff in Hz (F/T sensor first-order low-pass of the
    contact force, plant/sensor.py ``sensor.cutoff``; 0 = off), sensor_step in s (the plant's
    communication step, at which plant/sensor.py applies its discrete update
    ``F_f += (1 - exp(-2 pi f_c h)) (F - F_f)``; 0 = the continuous filter).
    """
    name: str = "custom"
    plant: str = "servo"              # "servo" (probe mass + PD servo) or "kinematic" (ideal tracking)
    mass: float = 0.5                 # plant/block.py defaults
    servo_stiffness: float = 1.0e4
    servo_damping: float = 150.0
    stiffness: float = 6000.0         # plant/tissue.py TissueParams defaults
    exponent: float = 1.5
    damping: float = 5.0
    F_d: float = 5.0
    K_r: float = 0.1
    K_u: float = 0.5
    Q: float = 3.0
    target_depth: float = 0.05
    step_size: float = 0.01
    cutoff: float = 0.0               # Hz, F/T low-pass (sensor.cutoff), 0 = unfiltered
    sensor_step: float = 0.0          # s, plant step at which plant/sensor.py updates the filter; 0 = continuous
    master: str = DEFAULT_SCHEME
    ds_input: str = "reference"       # f evaluated at xi_a (controller/block.py) or "measured" position
    gain_sets: tuple = field(default=CASE1_GAINS)
    base_step: float = 0.0            # s, the master's base step; > 0: the loop as scheduled (analysis/sampled.py)
    mass_matrix: tuple = ()           # kg, (m_tt, m_tn, m_nn) task inertia of the torque plant; () = mass
    blf: tuple = ()                   # (gamma_t, gamma_n, delta1_t, delta1_n, delta_p_t, delta_p_n, delta_r_t, delta_r_n, eps); () = Table I
    working_point: tuple = ()         # how the scenario's geometry was reduced (text lines)
    tilt: float = 0.0                 # rad, outward normal (sin tilt, cos tilt) in the (x, z) plane; 0 = z
    joint_frame: tuple = ()           # torque plant: the tip's W x, z Jacobian rows (2x7, m/rad) and M(q) (7x7, kg m^2) at the working pose
    torque_rate: tuple = ()           # N m/s, the controller's joint torque-rate bound (7); () = no rate limit
    force_ramp: float = 0.0           # s, F_d ramped in from 0 over this time after first contact (force.ramp_time)
    speed_max: float = 0.0            # m/s, bound of the planner's output speed (ds.speed_max); 0 = none

    def __post_init__(self):
        check_scheme(self.master, "stability configuration: master")

    def with_(self, **kw) -> "StabilityConfig":
        return replace(self, **kw)

    def scheme(self, master: str | None = None) -> str:
        """The coupling scheme ``master`` (None: the configured one); an unknown one is an
        :class:`InputError` naming it."""
        return self.master if master is None else check_scheme(master)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["gain_sets"] = [list(g) for g in self.gain_sets]
        return d


BUILTIN = {
    # Fig. 4: ideal tracking, radial field F = K_e (R_0 - r)^2 -> Hunt-Crossley k = K_e, n = 2, c = 0;
    # DS1 f = -xi (Q = 1) with the attractor R_0 = 2 below the field boundary; F_d = 8 N.
    "case1": StabilityConfig(name="case1", plant="kinematic", stiffness=8.0, exponent=2.0, damping=0.0,
                             F_d=8.0, K_r=0.5, K_u=0.5, Q=1.0, target_depth=2.0, step_size=0.01),
    # Fig. 5: linear contact (850 N/m), K_a = 4, r_0 = 0.25, K_r = 0.2, K_u = 0.02,
    # worst setpoint 17 N, ideal tracking at 1 kHz.
    "case2": StabilityConfig(name="case2", plant="kinematic", stiffness=850.0, exponent=1.0, damping=0.0,
                             F_d=17.0, K_r=0.2, K_u=0.02, Q=4.0, target_depth=0.25, step_size=0.001),
    # Sec. V: Table I K_f = 0.1, K_u = 0.5, Q = 3, F_d = 5 N, 100 Hz; the plant's default tissue
    # (6000 N/m^1.5, n = 1.5, c = 5 s/m: 0.85 kN/m and 25 N s/m at 5 N) and probe servo.
    "liver-scan": StabilityConfig(name="liver-scan", plant="servo", F_d=5.0, K_r=0.1, K_u=0.5, Q=3.0,
                                  target_depth=0.05, step_size=0.01),
}


def _get(d: dict, key: str, default=None):
    """Parameter ``key`` of a component, or ``default``."""
    if key in d:
        return d[key]
    return default


def _is_panda(comp: dict) -> bool:
    return any("Panda" in str(comp.get(k, "")) for k in ("block", "fmu"))


#: points of the contact path compared by their critical K_r for the torque plant
TORQUE_POINTS = 9


def _torque_frame(C: dict, P: dict, wp) -> dict:
    """Reduced plane W's x-z, the patch tilted to the normal (the BLF acts per W axis), and the
    Panda's task inertia there."""
    from analysis import workpoint

    mass, frame = workpoint.panda_frame_2d(C, P, wp)
    return {"tilt": workpoint.tilt_in(workpoint.PLANE_XZ, wp.normal), "mass_matrix": mass, "joint_frame": frame}


def _torque_point(cfg: StabilityConfig, data: dict, file: str, wp, lines: list):
    """The point of the contact path (every ``len / TORQUE_POINTS``-th, at the chosen F_d) with the
    smallest critical K_r of the torque loop, and the description lines for it."""
    from analysis import workpoint
    from analysis.maps import critical_value

    comps = data["system"]["components"]
    C = comps["controller"].get("parameters", {}) or {}
    P = comps["plant"].get("parameters", {}) or {}
    pts = workpoint.working_points(data, file, wp.F_d)
    pick = pts[::max(1, -(-len(pts) // TORQUE_POINTS))]
    best, best_k = None, None
    for w in pick:
        c = cfg.with_(stiffness=w.stiffness, exponent=w.exponent, damping=w.damping, Q=w.Q,
                      target_depth=w.target_depth, **_torque_frame(C, P, w))
        try:
            k = critical_value(c, "K_r", cfg.master, hi=100.0 * max(cfg.K_r, 1e-3), rtol=1e-2)
        except RuntimeError:
            continue
        k = float("inf") if k is None else k
        if best_k is None or k < best_k:
            best, best_k = w, k
    if best is None:
        return wp, lines
    best.describe.append(f"the lowest critical K_r of {len(pick)} points of the contact path "
                         f"(about {best_k:.3g} m/(N s)); f_n = {best.f_normal:.4g} m/s, "
                         f"d* = {best.penetration:.4g} m")
    return best, lines[:1] + best.describe


#: folders whose code the reduction and the prediction depend on (part of :func:`disk_cached` keys)
_SOURCES = tuple(str(Path(__file__).resolve().parents[1] / d) for d in ("analysis", "controller", "plant", "robots"))


def disk_cached(name: str, text: str | None, compute, dump=lambda v: v, load=lambda d: d):
    """``compute()``, remembered on disk as ``cosim.codegen.cache_dir("stability")/<name>-<key>.json``
    with ``key`` the digest of ``text`` and of the code the analysis runs (``_SOURCES``);
    ``dump``/``load`` convert the value to and from JSON data. ``text`` None: not cached. An
    unreadable entry is computed again and rewritten; a read-only cache costs time, not results."""
    import hashlib
    import json

    from cosim.codegen import cache_dir, sources_digest
    from cosim.results.atomic import write_atomic

    if text is None:
        return compute()
    key = hashlib.sha256((text + sources_digest(_SOURCES)).encode()).hexdigest()[:32]
    path = cache_dir("stability") / f"{name}-{key}.json"
    if path.is_file():
        try:
            return load(json.loads(path.read_text()))
        except (OSError, ValueError, TypeError, KeyError):
            pass
    value = compute()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(path, json.dumps(dump(value)))
    except OSError:
        pass
    return value


def _cache_text(data: dict) -> str | None:
    """What :func:`from_scenario` reads of a scenario, as JSON text; None if not JSON."""
    import json

    comps = data.get("system", {}).get("components", {})
    keep = {n: {k: comps.get(n, {}).get(k) for k in ("block", "fmu", "parameters", "step_multiple")}
            for n in ("plant", "controller")}
    exp = data.get("experiment", {}) or {}
    try:
        return json.dumps([keep, {k: exp.get(k) for k in ("step_size", "master")}, data.get("name")],
                          sort_keys=True, default=str)
    except (TypeError, ValueError):
        return None


def _from_dict(d: dict) -> StabilityConfig:
    d = dict(d)
    d["gain_sets"] = tuple(tuple(g) for g in d["gain_sets"])
    for k in ("mass_matrix", "blf", "working_point", "joint_frame", "torque_rate"):
        d[k] = tuple(d[k])
    return StabilityConfig(**d)


def from_scenario(data: dict, file: str) -> StabilityConfig:
    """:func:`reduce_scenario`, remembered on disk (:func:`disk_cached`): the torque plant's search
    for its working point costs a second and a run asks for it before every start."""
    return disk_cached("reduction", _cache_text(data), lambda: reduce_scenario(data, file),
                       dump=StabilityConfig.to_dict, load=_from_dict)


def reduce_scenario(data: dict, file: str) -> StabilityConfig:
    """The reduced loop of a scenario file (cosim/scenarios/*.yaml layout:
    ``system.components.{plant,controller}`` and ``experiment``), as the run schedules it.

    * Working point (:mod:`analysis.workpoint`): the scenario's own tissue and DS at the contact
      point the DS presses into, for each force setpoint; the most demanding one is analysed
      (``working_point`` records it). Contact law there: Hunt-Crossley ``tissue.*`` with the local
      stiffness (``force_field``: ``k = K_e``, ``n = 2``, ``c = 0``).
    * Timing: H = 1/``controller.rate`` (else the experiment step times the controller's
      ``step_multiple``); the base step ``h`` = the experiment step times the plant's
      ``step_multiple``; the master (Jacobi delays the controller's output one base step).
    * Plant: exact tracking (``probe.tracking: exact``) is the kinematic plant; ``controller.mode:
      torque`` on the Panda is the torque plant (tan-BLF at the inner rate on the Panda's task
      inertia at the working point, ``controller.blf.*`` gains); otherwise the probe's PD servo.
    * F/T low-pass ``sensor.cutoff`` (Hz, 0 = off), updated once per plant step.
    """
    from analysis import workpoint

    try:
        comps = data["system"]["components"]
        P = comps["plant"].get("parameters", {}) or {}
        C = comps["controller"].get("parameters", {}) or {}
    except (KeyError, TypeError, AttributeError):
        raise InputError(f"{file}: no system.components.plant/controller parameters")
    exp = data.get("experiment", {}) or {}
    base = StabilityConfig(name=str(data.get("name", Path(file).stem)))
    kw = {}
    try:
        kw.update(mass=float(_get(P, "probe.mass", base.mass)),
                  servo_stiffness=float(_get(P, "servo.stiffness", base.servo_stiffness)),
                  servo_damping=float(_get(P, "servo.damping", base.servo_damping)),
                  K_r=float(_get(C, "adapt.K_r", base.K_r)), K_u=float(_get(C, "adapt.K_u", base.K_u)),
                  cutoff=float(_get(P, "sensor.cutoff", base.cutoff)),
                  force_ramp=float(_get(C, "force.ramp_time", base.force_ramp)),
                  speed_max=float(_get(C, "ds.speed_max", base.speed_max)))
        if kw["cutoff"] < 0:
            raise InputError(f"{file}: sensor.cutoff {kw['cutoff']} must be >= 0 (0 = off)")
        setpoints = [float(x) for x in str(_get(C, "force.setpoints", base.F_d)).split(",") if x.strip()]
        if not setpoints or min(setpoints) <= 0:
            raise InputError(f"{file}: force.setpoints {_get(C, 'force.setpoints', '')!r}: the analysis needs F_d > 0")
        try:
            wps = [workpoint.working_point(data, file, F, kw["K_r"]) for F in setpoints]
        except ValueError as exc:
            raise InputError(str(exc)) from None
        wp = max(wps, key=lambda w: w.loop_gain(kw["K_r"]))
        kw.update(stiffness=wp.stiffness, exponent=wp.exponent, damping=wp.damping, F_d=wp.F_d,
                  Q=wp.Q, target_depth=wp.target_depth)
        lines = [f"F_d = {wp.F_d:g} N (the most demanding of the setpoints {', '.join(f'{F:g}' for F in setpoints)} N)"]
        lines += wp.describe
        rate = _get(C, "controller.rate", None)
        step = float(exp["step_size"]) if "step_size" in exp else None
        if rate:
            kw["step_size"] = 1.0 / float(rate)
        elif step is not None:
            kw["step_size"] = step * float(comps["controller"].get("step_multiple", 1))
        if step is not None:
            h_plant = step * float(comps["plant"].get("step_multiple", 1))
            kw["base_step"] = h_plant
            if kw["cutoff"] > 0:
                kw["sensor_step"] = h_plant      # plant/sensor.py filters once per plant step
        kw["master"] = check_scheme(exp.get("master", base.master), f"{file}: experiment.master")
        plant = "kinematic" if str(P.get("probe.tracking", "servo")) == "exact" else "servo"
        if str(_get(C, "controller.mode", "ideal")) == "torque" and _is_panda(comps["plant"]):
            plant = "torque"
            kw["blf"] = workpoint.blf_2d(C)
            if "base_step" in kw:
                # the arm's inertia and the tilt of the normal against the BLF's axes shape the loop
                # as much as the contact's gain: the most demanding point is found by the analysis
                wp, lines = _torque_point(base.with_(plant=plant, **kw), data, file, wp, lines)
                kw.update(stiffness=wp.stiffness, exponent=wp.exponent, damping=wp.damping,
                          F_d=wp.F_d, Q=wp.Q, target_depth=wp.target_depth)
            kw.update(_torque_frame(C, P, wp))
            rs = float(_get(C, "limits.rate_scale", workpoint.controller_default("limits.rate_scale")))
            if rs > 0:
                from robots.panda import LIMITS
                kw["torque_rate"] = tuple(rs * float(r) for r in LIMITS["tau_rate_max"])
            inner = float(_get(C, "controller.inner_rate", 1000.0))
            if "base_step" in kw and abs(inner * kw["base_step"] - 1.0) > 1e-9:
                raise InputError(f"{file}: controller.inner_rate {inner:g} Hz: the analysis models the torque "
                                 f"loop at the base step ({1.0 / kw['base_step']:g} Hz)")
            lines.append("Panda task inertia in W's x-z plane at the working point (xx, xz, zz): "
                         f"{kw['mass_matrix'][0]:.3g}, {kw['mass_matrix'][1]:.3g}, {kw['mass_matrix'][2]:.3g} kg; "
                         f"normal tilted {math.degrees(kw['tilt']):.1f} deg from z toward x")
        kw["working_point"] = tuple(lines)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{file}: a parameter the stability analysis needs is not numeric ({exc})")
    return base.with_(plant=plant, **kw)


def load(scenario: str) -> StabilityConfig:
    """Resolve SCENARIO: a YAML path, a file name in cosim/scenarios/, or a built-in name.

    The scenario file wins over the built-in of the same name (the built-ins keep the paper's
    numbers with ideal kinematic tracking: ``BUILTIN[name]``).
    """
    p = Path(scenario)
    if p.suffix not in (".yaml", ".yml"):
        cand = SCENARIO_DIR / f"{scenario}.yaml"
        if cand.exists():
            p = cand
        elif scenario in BUILTIN:
            return BUILTIN[scenario]
        else:
            raise InputError(f"unknown scenario {scenario!r}; give a YAML path or one of "
                             f"{', '.join(sorted(set(BUILTIN) | {q.stem for q in SCENARIO_DIR.glob('*.yaml')}))}")
    if not p.exists():
        raise InputError(f"scenario file {str(p)!r} not found")
    import yaml
    try:
        data = yaml.safe_load(p.read_text()) or {}
    except yaml.YAMLError as exc:
        raise InputError(f"scenario file {str(p)!r} is not valid YAML: {str(exc).splitlines()[0]}")
    if not isinstance(data, dict):
        raise InputError(f"scenario file {str(p)!r}: expected a mapping")
    return from_scenario(data, str(p))
