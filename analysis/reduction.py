"""A scenario file reduced to the loop the stability analysis linearises (:class:`StabilityConfig`).

A scenario may be a YAML path or a name (``cosim/scenarios/<name>.yaml``, else a built-in of
:data:`analysis.config.BUILTIN`); what :func:`reduce_scenario` reads of it is described there,
everything else keeps the configuration's default. The reduction is remembered on disk
(:func:`analysis.disk_cache.disk_cached`).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

from analysis import workpoint
from analysis.config import BUILTIN, StabilityConfig
from analysis.disk_cache import disk_cached
from analysis.maps import critical_value
from cosim.errors import InputError
from cosim.master.schemes import check_scheme
from cosim.paths import SCENARIO_DIR
from plant.contact_laws import DEFAULT_LAW, LAWS

__all__ = ["load", "from_scenario", "reduce_scenario", "TORQUE_POINTS"]


def _get(d: dict, key: str, default=None):
    """Parameter ``key`` of a component, or ``default``."""
    if key in d:
        return d[key]
    return default


def _sensor(P: dict, file: str):
    """The plant's F/T sensor as it runs: its class's values where the scenario sets none
    (:func:`plant.sensor.resolve`)."""
    from plant.sensor import resolve

    try:
        return resolve(P)[0]
    except ValueError as exc:
        raise InputError(f"{file}: {exc}") from None


def _is_panda(comp: dict) -> bool:
    return any("Panda" in str(comp.get(k, "")) for k in ("block", "fmu"))


#: points of the contact path compared by their critical K_r for the torque plant
TORQUE_POINTS = 9


def _torque_frame(C: dict, P: dict, wp) -> dict:
    """Reduced plane W's x-z, the patch tilted to the normal (the BLF acts per W axis), and the
    Panda's task inertia there."""
    mass, frame = workpoint.panda_frame_2d(C, P, wp)
    return {"tilt": workpoint.tilt_in(workpoint.PLANE_XZ, wp.normal), "mass_matrix": mass, "joint_frame": frame}


def _torque_point(cfg: StabilityConfig, data: dict, file: str, wp, lines: list):
    """The point of the contact path (every ``len / TORQUE_POINTS``-th, at the chosen F_d) with the
    smallest critical K_r of the torque loop, and the description lines for it."""
    comps = data["system"]["components"]
    C = comps["controller"].get("parameters", {}) or {}
    P = comps["plant"].get("parameters", {}) or {}
    pts = workpoint.working_points(data, file, wp.F_d)
    pick = pts[::max(1, -(-len(pts) // TORQUE_POINTS))]
    best, best_k = None, None
    for w in pick:
        c = cfg.with_(stiffness=w.stiffness, law=w.law, law_parameters=w.law_parameters, Q=w.Q,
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


def _cache_text(data: dict) -> str | None:
    """What :func:`from_scenario` reads of a scenario, as JSON text; None if not JSON or if the
    tissue's contact law is a plug-in (its code is not part of the cache key)."""
    comps = data.get("system", {}).get("components", {})
    law = ((comps.get("plant", {}) or {}).get("parameters", {}) or {}).get("tissue.law", DEFAULT_LAW)
    if str(law) not in LAWS:
        return None
    keep = {n: {k: comps.get(n, {}).get(k) for k in ("block", "fmu", "parameters", "step_multiple")}
            for n in ("plant", "controller")}
    exp = data.get("experiment", {}) or {}
    try:
        return json.dumps([keep, {k: exp.get(k) for k in ("step_size", "master")}, data.get("name")],
                          sort_keys=True, default=str)
    except (TypeError, ValueError):
        return None


def from_scenario(data: dict, file: str) -> StabilityConfig:
    """:func:`reduce_scenario`, remembered on disk (:func:`disk_cached`): the torque plant's search
    for its working point linearises many configurations, and a run asks for it before every start."""
    return disk_cached("reduction", _cache_text(data), lambda: reduce_scenario(data, file),
                       dump=StabilityConfig.to_dict, load=StabilityConfig.from_dict)


def reduce_scenario(data: dict, file: str) -> StabilityConfig:
    """The reduced loop of a scenario file (cosim/scenarios/*.yaml layout:
    ``system.components.{plant,controller}`` and ``experiment``), as the run schedules it.

    * Working point (:mod:`analysis.workpoint`): the scenario's own tissue and DS at the contact
      point the DS presses into, for each force setpoint; the most demanding one is analysed
      (``working_point`` records it). Contact law there: ``tissue.law`` with its ``tissue.*``
      parameters and the local stiffness (``force_field``: Hunt-Crossley ``k = K_e``, ``n = 2``,
      ``c = 0``).
    * Timing: H = 1/``controller.rate`` (else the experiment step times the controller's
      ``step_multiple``); the base step ``h`` = the experiment step times the plant's
      ``step_multiple``; the master (Jacobi delays the controller's output one base step).
    * Plant: exact tracking (``probe.tracking: exact``) is the kinematic plant; ``controller.mode:
      torque`` on the Panda is the torque plant (tan-BLF at the inner rate on the Panda's task
      inertia at the working point, ``controller.blf.*`` gains); otherwise the probe's PD servo.
    * F/T low-pass ``sensor.cutoff`` (Hz, 0 = off; ``sensor.model``'s where the scenario sets
      none), updated once per plant step. A bias or quantisation is not modelled (a bias moves the
      working point by its own size, the loop's gains hardly), a delay is refused by the
      prediction (:func:`analysis.predict.not_modelled`).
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
        kw.update(mass=float(_get(P, "probe.mass", base.mass)),
                  servo_stiffness=float(_get(P, "servo.stiffness", base.servo_stiffness)),
                  servo_damping=float(_get(P, "servo.damping", base.servo_damping)),
                  K_r=float(_get(C, "adapt.K_r", base.K_r)), K_u=float(_get(C, "adapt.K_u", base.K_u)),
                  cutoff=_sensor(P, file).cutoff,
                  force_ramp=float(_get(C, "force.ramp_time", base.force_ramp)),
                  speed_max=float(_get(C, "ds.speed_max", base.speed_max)),
                  approach_speed=float(_get(C, "ds.approach_speed", base.approach_speed)))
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
        kw.update(stiffness=wp.stiffness, law=wp.law, law_parameters=wp.law_parameters, F_d=wp.F_d,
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
                kw.update(stiffness=wp.stiffness, law=wp.law, law_parameters=wp.law_parameters,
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
