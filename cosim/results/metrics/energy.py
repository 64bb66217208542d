"""Energy: the controller's passivity observer, and physical passivity at the probe–tissue port
from the plant's true signals (docs/design.md,
Passivity observer and physical passivity).

Port and sign
-------------
The port is the probe tip: velocity xi_dot (m/s, W) and F_e, the force of the tissue on the probe
(N, W). The plant integrates the true port energy ``E_port(t) = int_t0^t xi_dot . F_e dt``
(``plant.contact.port_energy``, trapezoid over the plant's steps); the energy the robot has
delivered to the environment is ``E_out(t) = -E_port(t)``. Without that column the same trapezoid
is taken over the recorded ``plant.probe.velocity[i]`` and ``plant.contact.force[i]``.

Storage function and verdict
----------------------------
The controlled robot's storage is ``S = T_kin + E_tank``: its kinetic energy at the port plus the
controller's energy tank. It is passive at the port when it never delivers more than it stored at
the start::

    E_out(t) <= S(0) = initial_storage_J + E_tank(t0)     for every t

``initial_storage_J`` (the scenario's ``passivity:`` section, default 0: the robot starts at rest)
is the kinetic energy at t0; ``E_tank(t0)`` is the first value of ``controller.tank.energy`` (the
tank's budget ``tank.energy_init``, recorded whether or not the tank acts) or ``tank_J``. The margin
``S(0) - E_out(t)`` over time is in the report; ``passivity_margin_min_J`` is its minimum and
``passivity_verdict`` is ``passive`` when it is ``>= 0``, else ``not passive``.

The environment's side: ``E_out(t) = E_stored(t) - E_stored(t0) + E_diss(t)``, with
``E_stored`` the tissue's elastic energy (``plant.contact.stored_energy``), so
``environment_dissipated_J`` is the energy the tissue has dissipated (for a non-conservative field
such as case 2's object, dissipation plus the field's own work).

The controller's passivity observer (eq. 27–28: commanded velocities, filtered force, planner rate)
is the observer's view and is reported as such (``po_energy_J``); it is not this verdict.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from cosim.results.columns import vector_columns
from cosim.results.metrics.signals import RunSignals

__all__ = ["PassivitySpec", "margin_series", "compute"]


@dataclass
class PassivitySpec:
    """The scenario's ``passivity:`` section (all optional; columns are ``component.variable``)."""
    port_energy: str = "plant.contact.port_energy"      #: J, int xi_dot . F_e dt (tissue -> probe)
    stored_energy: str = "plant.contact.stored_energy"  #: J, the tissue's elastic energy
    velocity_prefix: str = "plant.probe.velocity"       #: m/s, W: ``<prefix>[1..3]``
    force_prefix: str = "plant.contact.force"           #: N, W: ``<prefix>[1..3]``
    tank: str = "controller.tank.energy"                #: J, the controller's energy tank
    tank_J: float | None = None                         #: J, the tank budget when not recorded
    initial_storage_J: float = 0.0                      #: J, kinetic energy at t0
    tolerance_J: float = 1e-9                           #: J, round-off allowed on the margin

    def validate(self, file, key):
        from cosim.errors import InputError
        for n in ("tank_J", "initial_storage_J", "tolerance_J"):
            v = getattr(self, n)
            if v is not None and not (math.isfinite(v) and v >= 0):
                raise InputError(f"{file}: {key}.{n}: must be a number >= 0, got {v!r}")


def _spec(section: Any) -> PassivitySpec:
    if isinstance(section, PassivitySpec):
        return section
    if not section:
        return PassivitySpec()
    from cosim.typed import load_typed
    return load_typed(PassivitySpec, dict(section), "scenario", "passivity")


def _vector(cols, prefix):
    names = vector_columns(cols, prefix)
    return np.column_stack([np.nan_to_num(cols[c]) for c in names]) if names else None


def margin_series(cols: Mapping[str, np.ndarray], section: Any = None) -> dict[str, Any] | None:
    """Time series of the verdict: ``time``, ``delivered`` (E_out, J), ``budget`` (S(0), J),
    ``margin`` (S(0) - E_out, J), ``stored`` (J or None); ``None`` without port signals."""
    spec = _spec(section)
    time = cols.get("time")
    if time is None or time.size == 0:
        return None
    if spec.port_energy in cols:
        e_port = np.asarray(cols[spec.port_energy], dtype=float)
        e_port = e_port - e_port[0]
    else:
        v, f = _vector(cols, spec.velocity_prefix), _vector(cols, spec.force_prefix)
        if v is None or f is None or v.shape != f.shape:
            return None
        p = np.sum(v * f, axis=1)
        e_port = np.concatenate([[0.0], np.cumsum(0.5 * (p[1:] + p[:-1]) * np.diff(time))])
    delivered = -e_port
    if spec.tank_J is not None:
        tank0 = spec.tank_J
    elif spec.tank in cols and np.isfinite(cols[spec.tank]).any():
        t = cols[spec.tank]
        tank0 = float(t[np.flatnonzero(np.isfinite(t))[0]])
    else:
        tank0 = 0.0
    budget = spec.initial_storage_J + tank0
    stored = np.asarray(cols[spec.stored_energy], dtype=float) if spec.stored_energy in cols else None
    return {"time": time, "delivered": delivered, "budget": budget, "margin": budget - delivered,
            "stored": stored, "tolerance": spec.tolerance_J}


def compute(run: RunSignals) -> dict[str, Any]:
    """The passivity observer's energy (``po_energy_J``: the last value of the ``po_energy`` column,
    else the trapezoidal integral of ``po_power``), the port's passivity keys (``None`` where the
    signals are absent) and ``force_below_desired_fraction``: the fraction of contact-phase samples
    (from first contact to the end) with ``F_e < F_d`` along the normal. Near equilibrium the
    observer's ``P_tot`` is about ``-K_r F_d e_f``, so this is also where the observer reads
    "non-passive"."""
    m: dict[str, Any] = _port(run)
    cols, cfg, time = run.cols, run.cfg, run.time
    if cfg.po_energy in cols:
        en = cols[cfg.po_energy][np.isfinite(cols[cfg.po_energy])]
        m["po_energy_J"] = float(en[-1]) if en.size else None
    elif cfg.po_power in cols and time.size > 1:
        p = np.nan_to_num(cols[cfg.po_power])
        m["po_energy_J"] = float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(time)))
    return m


def _port(run: RunSignals) -> dict[str, Any]:
    m: dict[str, Any] = {}
    cols, time = run.cols, run.time
    if run.force_error is not None:
        e = run.force_error
        phase = np.isfinite(e)
        if run.t_contact is not None:
            phase &= time >= run.t_contact
        if phase.any():
            m["force_below_desired_fraction"] = float(np.mean(e[phase] < 0.0))
    s = margin_series(cols, run.scenario.get("passivity"))
    if s is None:
        return m
    d = s["delivered"]
    ok = np.isfinite(d)
    if not ok.any():
        return m
    m["port_energy_delivered_J"] = float(d[ok][-1])
    m["port_energy_delivered_max_J"] = float(np.max(d[ok]))
    m["passivity_budget_J"] = float(s["budget"])
    m["passivity_margin_min_J"] = float(np.min(s["margin"][ok]))
    m["passivity_verdict"] = ("passive" if m["passivity_margin_min_J"] >= -s["tolerance"]
                              else "not passive")
    if s["stored"] is not None and np.isfinite(s["stored"]).any():
        st = s["stored"][np.isfinite(s["stored"])]
        m["environment_stored_energy_J"] = float(st[-1])
        m["environment_dissipated_J"] = float(d[ok][-1] - (st[-1] - st[0]))
    return m
