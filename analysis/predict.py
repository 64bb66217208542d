"""The prediction ``cosim run`` makes before the master starts (entry-point group
``cosim.predictors``; docs/design.md, Predicted before the run).

:func:`predict` takes the resolved scenario as plain data, reads the reduced loop from it
(:func:`analysis.reduction.from_scenario`: step size, master, gains, F/T filter, tissue at F_d,
contact geometry), linearises it once and returns plain JSON data:

``spectral_radius``
    of the sampled closed loop for the run's master at the controller's period (1 = boundary).
``stable``
    ``spectral_radius < 1``.
``gain_margin``
    :func:`analysis.margins.gain_margin`: the factor on the controller's sampled-force input at
    which the spectral radius reaches 1 (> 1 stable, < 1 unstable; null: above ``gain_margin_max``).
``critical_K_r_m_per_Ns``, ``K_r_margin``
    the K_r (m/(N s)) from which the loop is predicted to ring, and its ratio to the run's K_r
    (null: no loss of stability up to ``K_r_search_max_m_per_Ns``): the smaller of the two below.
``small_signal_critical_K_r_m_per_Ns``
    :func:`analysis.maps.critical_value` on K_r: where the linearised loop loses stability.
``first_contact_rings``, ``first_contact_critical_K_r_m_per_Ns``
    torque loop with a torque-rate limit only (else null): whether the reduced loop simulated from
    first contact through the rate limit still rings at the end (:mod:`analysis.transient`), and
    the smallest K_r at which it does. ``stable`` is then ``spectral_radius < 1`` and not ringing.
``critical_K_r_widened_by``, ``note``
    for an F_d ramp longer than ``LONG_RAMP_S``: the critical K_r is that fraction below the
    first-contact boundary, and the note says why.

A scenario whose components are not the project's plant and controller blocks gets
``{"applicable": false, "reason": ...}``. Results are cached per reduced configuration, so the runs
of a sweep that share it linearise once per worker process, and the K_r boundary is searched once
for the runs of a K_r sweep that lie below it (it comes out the same from any of them).
"""
from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path
from typing import Any

from cosim.errors import InputError
from cosim.master.schemes import DEFAULT_SCHEME, check_scheme

__all__ = ["predict", "predict_config", "GAIN_MARGIN_MAX", "K_R_SEARCH_FACTOR", "LONG_RAMP_S",
           "LONG_RAMP_WIDENING"]

#: s: an F_d ramp longer than this excites the loop at first contact less than the start of the
#: slide does, which the first-contact transient does not simulate (liver-scan with a 2 s ramp:
#: the first of its noise seeds rings from 0.95 times the transient's boundary, with the
#: scenario's 0.5 s ramp from 1.0-1.02 times it; tests/analysis/test_stability_liver_runs.py)
LONG_RAMP_S = 1.0
#: the fraction the critical K_r is lowered by for such a ramp
LONG_RAMP_WIDENING = 0.12

#: largest force-gain factor searched; a margin beyond it is recorded as null
GAIN_MARGIN_MAX = 1e3
#: critical K_r is searched up to this multiple of the run's K_r
K_R_SEARCH_FACTOR = 1e3

_PLANT_BLOCKS = ("plant.block:ProbePlant", "plant.block:PandaPlant")
_PLANT_FMUS = ("PlantProbe", "PlantPanda")
_CONTROLLER_BLOCKS = ("controller.block:ControllerBlock",)
_CONTROLLER_FMUS = ("Controller",)


def _is(comp: Any, blocks: tuple, fmus: tuple) -> bool:
    if not isinstance(comp, dict):
        return False
    if comp.get("block") in blocks:
        return True
    fmu = comp.get("fmu")
    return isinstance(fmu, str) and Path(fmu).stem in fmus


def not_modelled(data: dict) -> str | None:
    """Why the reduced loop does not describe this scenario, or None if it does."""
    comps = ((data.get("system") or {}).get("components") or {}) if isinstance(data, dict) else {}
    if not isinstance(comps, dict):
        return "no system.components"
    if _is(comps.get("plant"), _PLANT_BLOCKS, _PLANT_FMUS) and \
            _is(comps.get("controller"), _CONTROLLER_BLOCKS, _CONTROLLER_FMUS):
        return _sensor_not_modelled(comps["plant"])
    names = ", ".join(sorted(map(str, comps))) or "none"
    return ("the stability analysis models the project's probe/Panda plant as component 'plant' and "
            f"its controller as 'controller'; this system has {names}")


def _sensor_not_modelled(plant: dict) -> str | None:
    """Why the reduced loop does not describe the plant's F/T sensor: it has no delay line."""
    from plant.sensor import resolve

    params = plant.get("parameters") if isinstance(plant, dict) else None
    try:
        delay = resolve(params if isinstance(params, dict) else {})[0].delay
    except ValueError:
        return None       # the reduction names the bad value as an input error
    if delay:
        return (f"the reduced loop has no sensor delay (sensor.delay = {delay} plant steps): its "
                "samples arrive later than the prediction assumes")
    return None


def _num(v):
    return None if v is None or not math.isfinite(v) else float(v)


def _summary(p: dict) -> str:
    def g(v, unit=""):
        return "n/a" if v is None else f"{v:.4g}{unit}"

    gm = g(p["gain_margin"]) if p["gain_margin"] is not None else f"> {GAIN_MARGIN_MAX:g}"
    kc = (g(p["critical_K_r_m_per_Ns"], " m/(N s)") if p["critical_K_r_m_per_Ns"] is not None
          else f"> {p['K_r_search_max_m_per_Ns']:.4g} m/(N s)")
    km = f", K_r margin {g(p['K_r_margin'])}" if p["K_r_margin"] is not None else ""
    small = p["spectral_radius"] < 1.0
    out = (f"{p['master']}, H = {p['step_size_s']:g} s: spectral radius {p['spectral_radius']:.6f} "
           f"({'stable' if small else 'UNSTABLE'}), gain margin {gm}")
    if p.get("first_contact_rings") is not None:
        out += (f"; first contact through the torque-rate limit: "
                f"{'RINGS' if p['first_contact_rings'] else 'settles'}")
    widened = (f", {p['critical_K_r_widened_by']:.0%} below the first-contact boundary for a long F_d ramp"
               if p.get("critical_K_r_widened_by") else "")
    return out + f", critical K_r {kc}{widened} (K_r = {p['K_r_m_per_Ns']:g} m/(N s){km})"


#: per configuration without K_r and master: ``(K_r, boundary)`` of the searches made, each valid
#: for every stable K_r in ``[K_r, boundary)`` (:func:`analysis.maps.critical_search`)
_K_R_BOUNDARIES: dict = {}


def _small_signal_critical_K_r(cfg, stable: bool, k_hi: float):
    """:func:`analysis.maps.critical_value` on K_r up to ``k_hi``, remembered across the runs of a
    process where the answer does not depend on the configured K_r (a K_r sweep searches once; the
    value is the one a fresh process computes, to the last digit)."""
    from analysis.maps import CELLS_PER_DECADE, critical_search

    key = (cfg.with_(K_r=0.0, working_point=()), cfg.master)   # the description quotes K_r
    top = 10.0 ** (1.0 / CELLS_PER_DECADE)          # a boundary's grid cell ends below b * top
    if stable:
        for k0, b in _K_R_BOUNDARIES.get(key, ()):
            if k0 <= cfg.K_r < b and b * top < k_hi:
                return b
    kc, cell = critical_search(cfg, "K_r", cfg.master, hi=k_hi)
    if stable and cell and kc is not None and len(_K_R_BOUNDARIES) < 256:
        _K_R_BOUNDARIES.setdefault(key, []).append((float(cfg.K_r), kc))
    return kc


@lru_cache(maxsize=64)
def _first_contact_critical_K_r(cfg, hi: float):
    """:func:`analysis.transient.critical_K_r` below ``hi`` (``cfg`` without K_r: it does not enter)."""
    from analysis import transient

    return transient.critical_K_r(cfg, hi=hi)


@lru_cache(maxsize=256)
def predict_config(cfg) -> dict:
    """The prediction at the reduced configuration ``cfg`` (:class:`analysis.config.StabilityConfig`)."""
    from analysis import transient
    from analysis.margins import gain_margin
    from analysis.discretisation import discrete_loop, spectral_radius
    from analysis.model import linearise

    try:
        lin = linearise(cfg)
    except RuntimeError as exc:
        return {"applicable": False, "reason": f"no contact equilibrium of the reduced loop: {exc}"}
    rho = spectral_radius(discrete_loop(lin, master=cfg.master))
    gm = gain_margin(lin, master=cfg.master, hi=GAIN_MARGIN_MAX)
    k_hi = K_R_SEARCH_FACTOR * cfg.K_r if cfg.K_r > 0 else K_R_SEARCH_FACTOR
    k_small = _small_signal_critical_K_r(cfg, bool(rho < 1.0), k_hi)
    p = {"applicable": True, "model": cfg.plant, "master": cfg.master,
         "step_size_s": float(cfg.step_size), "spectral_radius": _num(rho), "stable": bool(rho < 1.0),
         "gain_margin": None if gm is None else float(gm),
         "K_r_m_per_Ns": float(cfg.K_r),
         "small_signal_critical_K_r_m_per_Ns": None if k_small is None else float(k_small),
         "first_contact_rings": None, "first_contact_critical_K_r_m_per_Ns": None,
         "K_r_search_max_m_per_Ns": float(k_hi),
         "F_d_N": float(cfg.F_d), "penetration_m": float(lin.d_eq), "k_eff_N_per_m": float(lin.k_eff),
         "F_T_cutoff_Hz": float(cfg.cutoff)}
    if p["spectral_radius"] is None:
        p.update(spectral_radius=None, stable=False, critical_K_r_m_per_Ns=p["small_signal_critical_K_r_m_per_Ns"],
                 K_r_margin=None)
        p["summary"] = f"{cfg.master}, H = {cfg.step_size:g} s: spectral radius not finite (UNSTABLE)"
        return p
    kc = k_small
    if transient.applies(cfg):
        # docs/design.md, "Stability analysis of a scenario": the torque-rate limit the Panda meets
        # at first contact sets the boundary of its runs below the small-signal one
        p["first_contact_rings"] = bool(transient.rings(cfg))
        k_fc = _first_contact_critical_K_r(cfg.with_(K_r=0.0, working_point=()), k_small if k_small is not None else k_hi)
        p["first_contact_critical_K_r_m_per_Ns"] = None if k_fc is None else float(k_fc)
        p["stable"] = p["stable"] and not p["first_contact_rings"]
        if k_fc is not None:
            kc = k_fc
            if cfg.force_ramp > LONG_RAMP_S:
                # a gentle contact leaves the start of the slide, which the transient does not
                # simulate, the larger excitation: the boundary is not promised, the band widens
                kc = k_fc * (1.0 - LONG_RAMP_WIDENING)
                p["critical_K_r_widened_by"] = LONG_RAMP_WIDENING
                p["note"] = (f"F_d ramp {cfg.force_ramp:g} s > {LONG_RAMP_S:g} s: the slide's start may "
                             f"excite the loop more than first contact; critical K_r "
                             f"{LONG_RAMP_WIDENING:.0%} below the first-contact boundary")
    p["critical_K_r_m_per_Ns"] = None if kc is None else float(kc)
    p["K_r_margin"] = None if kc is None or cfg.K_r <= 0 else float(kc) / float(cfg.K_r)
    p["summary"] = _summary(p)
    return p


def _predict_cached(cfg) -> dict:
    """:func:`predict_config`, remembered on disk per reduced configuration and analysis code
    (:func:`analysis.disk_cache.disk_cached`): a fresh process would compute the same answer, and the
    torque loop's first-contact search is the dearest part of a run's start."""
    import json

    from analysis.disk_cache import disk_cached
    from plant.contact_laws import LAWS

    try:
        # a plug-in contact law's code is not part of the key: its prediction is not remembered
        text = json.dumps(cfg.to_dict(), sort_keys=True) if cfg.law in LAWS else None
    except (TypeError, ValueError):
        text = None
    return disk_cached("prediction", text, lambda: predict_config(cfg))


def predict(data: dict, file: str) -> dict:
    """The ``cosim.predictors`` entry point: the resolved scenario ``data`` read from ``file``."""
    reason = not_modelled(data)
    if reason is not None:
        return {"applicable": False, "reason": reason}
    from analysis.reduction import from_scenario

    # a scheme the analysis does not know is an input error, not a scenario it does not model
    check_scheme((data.get("experiment") or {}).get("master", DEFAULT_SCHEME), f"{file}: experiment.master")
    try:
        cfg = from_scenario(data, file)
    except InputError as exc:
        return {"applicable": False, "reason": str(exc)}
    p = dict(_predict_cached(cfg))
    if p.get("applicable") and ((data.get("experiment") or {}).get("adaptive") or {}).get("enabled"):
        p["note"] = "; ".join(x for x in (p.get("note"), "adaptive communication step: predicted at the "
                                           "nominal step") if x)
    return p
