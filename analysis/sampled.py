"""The sampled loop as the master schedules it: one planner period of base steps, linearised.

With ``cfg.base_step = h > 0`` (scenario files: the experiment's step size) the planner period
``H = cfg.step_size`` is ``N = round(H / h)`` base steps, and the map ``z_k -> z_{k+1}`` over one
period is composed from the very events of a run (:mod:`cosim.master.fixed_step`, controller/block.py,
plant/block.py, plant/sensor.py):

* at ``t_k`` the planner samples ``y = (F_meas, p, p_dot)`` and computes ``phi_k``
  (:func:`analysis.model.controller_rate`, i.e. ``controller.laws``); ``xi_a`` advances by ``H phi_k``;
* each base step ``j`` the controller's output is the command of the planner sample (``ideal``:
  ``(p_cmd, v_cmd) = (xi_a_k, phi_k)``) or, in torque mode, the tan-BLF force of the inner sample at
  ``t_k + j h`` (reference ``xi_a_k + j h phi_k``, ``alpha_1``/``alpha_1_dot`` as the block computes
  them, the measured force compensated, BFNN estimates at their equilibrium 0;
  :func:`controller.blf.blf_force`);
* Gauss-Seidel: the plant steps ``[t_j, t_j + h]`` on the output computed at ``t_j``; Jacobi: on the
  output computed at ``t_{j-1}`` -- one base step of delay, whatever the planner's period;
* the plant over ``h``: the PD servo on the probe mass or the probe driven by the force on the
  Panda's task inertia (RK4, ``SUBSTEPS`` per base step), or exact tracking (the tip moves along
  the held command from the time it arrived, plant/block.py);
* the F/T low-pass once per plant step with the end-of-step force.

The map is built on CasADi symbols once per structure and differentiated exactly; the equilibrium
is the one :func:`analysis.model.linearise` finds (checked to be a fixed point of the map).
"""
from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from analysis import laws
from analysis.model import PARAM_NAMES, BLF, contact_force, controller_rate, param_vector

#: RK4 sub-steps per base step (the mechanics' fastest mode, the 20 kN/m servo on 0.5 kg, has
#: omega h = 0.2 at h = 1 ms; with 4 sub-steps the RK4 map's error is below 1e-6 there)
SUBSTEPS = 4


def blf_gains(cfg) -> tuple:
    """``(gamma, delta1, delta_p, delta_r)`` as 3-vectors (tangent, unused, normal) and ``eps``."""
    if cfg.blf:
        g_t, g_n, d1_t, d1_n, dp_t, dp_n, dr_t, dr_n, eps = cfg.blf
    else:
        (g_t, _, g_n), (d1_t, _, d1_n) = BLF["gamma"], BLF["delta1"]
        (dp_t, _, dp_n), (dr_t, _, dr_n), eps = BLF["delta_p"], BLF["delta_r"], BLF["eps"]
    return (g_t, g_t, g_n), (d1_t, d1_t, d1_n), (dp_t, dp_t, dp_n), (dr_t, dr_t, dr_n), eps


def mass_matrix(cfg) -> np.ndarray:
    """2x2 task inertia (kg) of the torque plant in (tangent, normal)."""
    if cfg.mass_matrix:
        m_tt, m_tn, m_nn = cfg.mass_matrix
        return np.array([[m_tt, m_tn], [m_tn, m_nn]])
    return cfg.mass * np.eye(2)


def layout(cfg, master: str) -> dict[str, slice]:
    """Slices of the map's state ``z``: p, v (m, m/s), F_f (N, with the low-pass), xi_a (m),
    phi_prev (m/s, torque mode) and the command the plant holds (Jacobi)."""
    names = [("p", 2), ("v", 2)]
    if cfg.cutoff > 0:
        names.append(("F_f", 2))
    names.append(("xi", 2))
    torque = cfg.plant == "torque"
    if torque:
        names.append(("phi_prev", 2))
    if master == "jacobi":
        names.append(("u_held", 2 if torque else 4))
    out, i = {}, 0
    for n, k in names:
        out[n] = slice(i, i + k)
        i += k
    out["n"] = i
    return out


def _rk4(f, x, h, n):
    dt = h / n
    for _ in range(n):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def _blf_force(p, v, xi_ref, phi, xa_ddot, F_meas, gains):
    from controller import blf

    g, d1, dp, dr, eps = gains
    t3 = laws.to3
    e1 = t3(p - xi_ref)
    alpha1 = blf.virtual_control(t3(phi), e1, g, d1)
    e2 = t3(v) - alpha1
    a1dot = blf.virtual_control_rate(t3(xa_ddot), e1, t3(v - phi), g, d1)
    z3 = ca.DM.zeros(3, 1)
    return laws.to2(blf.blf_force(e1, e2, alpha1, a1dot, z3, z3, z3, t3(F_meas), g, dp, dr, eps,
                                  BLF["mode"]))


@lru_cache(maxsize=64)
def _period_function(plant: str, master: str, N: int, h: float, alpha: float, filt: bool,
                     mass: tuple, gains: tuple, ds_input: str, path: str) -> ca.Function:
    """``z_next = F(z, P)`` over one planner period (P per ``PARAM_NAMES``)."""
    class _C:   # the structure fields layout() reads
        pass
    c = _C()
    c.cutoff, c.plant = (1.0 if filt else 0.0), plant
    L = layout(c, master)
    z = ca.SX.sym("z", L["n"])
    P = ca.SX.sym("P", len(PARAM_NAMES))
    kf = ca.SX.sym("kf", 3)      # force gain kappa and the equilibrium force F* (N): the loop broken there
    k, n, cd, Ks, Ds = P[2], P[3], P[4], P[9], P[10]
    H = N * h
    p, v, xi = z[L["p"]], z[L["v"]], z[L["xi"]]
    Ff = z[L["F_f"]] if filt else None
    torque = plant == "torque"
    M = ca.DM(np.array(mass).reshape(2, 2)) if torque else None
    Minv = ca.inv(M) if torque else None

    def F_e(p_, v_):
        return contact_force(p_, v_, k, n, cd)

    def meas(p_, v_, Ff_):
        F = Ff_ if filt else F_e(p_, v_)
        return kf[1:3] + kf[0] * (F - kf[1:3])

    y = ca.vertcat(meas(p, v, Ff), p, v)
    phi = controller_rate(xi, y, P, ds_input, path)
    xa_ddot = (phi - z[L["phi_prev"]]) / H if torque else None
    u_held = z[L["u_held"]] if master == "jacobi" else None
    new_at = (1 if N >= 2 else 0) if master == "jacobi" else 0
    for j in range(N):
        if torque:
            cmd_new = _blf_force(p, v, xi + j * h * phi, phi, xa_ddot, meas(p, v, Ff), gains)
        else:
            cmd_new = ca.vertcat(xi, phi)
        if master == "jacobi":
            cmd, u_held = u_held, cmd_new
        else:
            cmd = cmd_new
        if plant == "kinematic":
            pc, vc = cmd[0:2], cmd[2:4]
            p = (pc if j == new_at else p) + h * vc
            v = vc
        else:
            if torque:
                def rhs(x, cmd=cmd):
                    return ca.vertcat(x[2:4], ca.mtimes(Minv, cmd + F_e(x[0:2], x[2:4])))
            else:
                def rhs(x, cmd=cmd):
                    acc = (Ks * (cmd[0:2] - x[0:2]) + Ds * (cmd[2:4] - x[2:4]) + F_e(x[0:2], x[2:4])) / P[8]
                    return ca.vertcat(x[2:4], acc)
            x = _rk4(rhs, ca.vertcat(p, v), h, SUBSTEPS)
            p, v = x[0:2], x[2:4]
        if filt:
            Ff = Ff + alpha * (F_e(p, v) - Ff)
    parts = [p, v] + ([Ff] if filt else []) + [xi + H * phi] + ([phi] if torque else []) \
        + ([u_held] if master == "jacobi" else [])
    zn = ca.vertcat(*parts)
    return ca.Function("period", [z, P, kf], [zn, ca.jacobian(zn, z)])


def _function(cfg, master: str, H: float) -> ca.Function:
    h = float(cfg.base_step)
    N = max(1, int(round(H / h)))
    a = 2.0 * np.pi * cfg.cutoff if cfg.cutoff > 0 else 0.0
    alpha = float(1.0 - np.exp(-a * h)) if a else 0.0
    mass = tuple(mass_matrix(cfg).ravel().tolist()) if cfg.plant == "torque" else ()
    return _period_function(cfg.plant, master, N, H / N, alpha, cfg.cutoff > 0, mass,
                            blf_gains(cfg) if cfg.plant == "torque" else (), cfg.ds_input, "composed")


def equilibrium_state(lin, master: str) -> np.ndarray:
    """The map's state at the equilibrium of :func:`analysis.model.linearise`."""
    cfg = lin.cfg
    L = layout(cfg, master)
    z = np.zeros(L["n"])
    z[L["p"]] = lin.x_eq[0:2]
    z[L["v"]] = lin.x_eq[2:4]
    if "F_f" in L:
        z[L["F_f"]] = lin.y_eq[0:2]
    z[L["xi"]] = lin.xi_eq
    if master == "jacobi":
        if cfg.plant == "torque":
            z[L["u_held"]] = -lin.y_eq[0:2]        # F_c* balances the contact force
        else:
            z[L["u_held"]] = np.concatenate([lin.xi_eq, np.zeros(2)])
    return z


def loop_matrix(lin, H: float, master: str, force_gain: float = 1.0) -> np.ndarray:
    """Jacobian of the period map at the equilibrium (its spectral radius decides stability).

    ``force_gain`` scales the deviation of every force the controller samples (planner and inner
    loop) from its equilibrium value: the loop broken at the force measurement (analysis/margins.py)."""
    cfg = lin.cfg
    F = _function(cfg, master, H)
    z = equilibrium_state(lin, master)
    P = param_vector(cfg)
    zn, J = F(z, P, np.concatenate([[float(force_gain)], lin.y_eq[0:2]]))
    res = float(np.max(np.abs(np.array(zn).ravel() - z)))
    scale = 1.0 + float(np.max(np.abs(z)))
    if not np.isfinite(res) or res > 1e-7 * scale:
        raise RuntimeError(f"the equilibrium is not a fixed point of the sampled loop (residual {res:.3g})")
    return np.array(J)
