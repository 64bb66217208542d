"""Parameters of the reduced closed loop and how they are read from a scenario.

Until the scenario files (``cosim/scenarios/<name>.yaml``) carry every number, a scenario may be a
YAML path or a name; only the keys listed in :data:`_KEYS` are read (nested keys are searched by
their dotted name or their last component), everything else keeps its default. The built-in names
``case1``, ``case2`` and ``liver-scan`` give the paper's numbers when no file exists.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from cosim.errors import InputError

from cosim.scenario.schema import SCENARIO_DIR  # noqa: E402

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
    master: str = "gauss-seidel"
    ds_input: str = "reference"       # f evaluated at xi_a (controller/block.py) or "measured" position
    gain_sets: tuple = field(default=CASE1_GAINS)

    def with_(self, **kw) -> "StabilityConfig":
        return replace(self, **kw)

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
    """Parameter ``key`` of a component, also as its 1-based array element ``key[1]`` list."""
    if key in d:
        return d[key]
    return default


def _vec(d: dict, key: str, default):
    if key in d and isinstance(d[key], (list, tuple)):
        return [float(v) for v in d[key]]
    out = list(default)
    for i in range(len(out)):
        if f"{key}[{i + 1}]" in d:
            out[i] = float(d[f"{key}[{i + 1}]"])
    return out


def from_scenario(data: dict, file: str) -> StabilityConfig:
    """Read only what the reduced model needs from a scenario file (cosim/scenarios/*.yaml layout:
    ``system.components.{plant,controller}.parameters`` and ``experiment``).

    Tissue: ``force_field`` -> Hunt-Crossley k = K_e, n = 2, c = 0, attractor depth R_0 (the field
    centre); otherwise ``tissue.stiffness/exponent/damping``, depth = surface height - goal z.
    F_d: the first entry of ``force.setpoints``. H: 1/``controller.rate`` (else the experiment step
    times the controller's ``step_multiple``). F/T low-pass: ``sensor.cutoff`` (Hz, 0 = off), updated
    per plant step ``experiment.step_size`` x plant ``step_multiple`` (``sensor_step``). The probe servo is modelled
    unless the plant tracks exactly (``probe.tracking: exact``: the kinematic plant);
    ``controller.mode: torque`` is analysed in the same servo form.
    """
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
        env = str(_get(P, "tissue.environment", "flat"))
        if env == "force_field":
            kw.update(stiffness=float(_get(P, "tissue.field_gain", 8.0)), exponent=2.0, damping=0.0,
                      target_depth=float(_get(P, "tissue.field_radius", 2.0)))
        else:
            kw.update(stiffness=float(_get(P, "tissue.stiffness", base.stiffness)),
                      exponent=float(_get(P, "tissue.exponent", base.exponent)),
                      damping=float(_get(P, "tissue.damping", base.damping)))
        kw.update(mass=float(_get(P, "probe.mass", base.mass)),
                  servo_stiffness=float(_get(P, "servo.stiffness", base.servo_stiffness)),
                  servo_damping=float(_get(P, "servo.damping", base.servo_damping)),
                  K_r=float(_get(C, "adapt.K_r", base.K_r)), K_u=float(_get(C, "adapt.K_u", base.K_u)),
                  cutoff=float(_get(P, "sensor.cutoff", base.cutoff)))
        if kw["cutoff"] < 0:
            raise InputError(f"{file}: sensor.cutoff {kw['cutoff']} must be >= 0 (0 = off)")
        sp = str(_get(C, "force.setpoints", base.F_d)).split(",")[0]
        kw["F_d"] = float(sp)
        kind = str(_get(C, "ds.kind", "line"))
        if kind in ("ds1", "ds2"):
            kw["Q"] = 1.0
        elif kind == "limit_cycle":
            kw["Q"] = float(_get(C, "ds.K_a", 4.0))
            kw["target_depth"] = float(_get(C, "ds.r0", 0.25))
        else:
            kw["Q"] = _vec(C, "ds.Q", [3.0, 3.0, 3.0])[2]
            if env != "force_field":
                goal = _vec(C, "ds.goal", [0.75, 0.16, 0.05])
                depth = float(_get(P, "tissue.surface_height", 0.0)) - goal[2]
                if depth > 0:
                    kw["target_depth"] = depth
        rate = _get(C, "controller.rate")
        if rate:
            kw["step_size"] = 1.0 / float(rate)
        elif "step_size" in exp:
            kw["step_size"] = float(exp["step_size"]) * float(comps["controller"].get("step_multiple", 1))
        if kw["cutoff"] > 0 and "step_size" in exp:
            # the plant's sensor filters once per plant communication step (plant/sensor.py)
            kw["sensor_step"] = float(exp["step_size"]) * float(comps["plant"].get("step_multiple", 1))
        m = str(exp.get("master", base.master))
        if m in ("jacobi", "gauss-seidel"):
            kw["master"] = m
    except (TypeError, ValueError) as exc:
        raise InputError(f"{file}: a parameter the stability analysis needs is not numeric ({exc})")
    # exact tracking (probe.tracking: exact) is the kinematic plant; everything else the servo
    plant = "kinematic" if str(P.get("probe.tracking", "servo")) == "exact" else "servo"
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
