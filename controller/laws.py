"""The paper's planner laws (eq. 8-9, 22-33) and the energy tank, written once (backend generic).

Conventions
-----------
* ``F_e`` (N, frame W) is the reaction of the tissue on the probe; it points out of the body.
  ``F_d`` (N, W) lies along the same outward normal. ``Lambda_R = K_r (F_e - F_d)`` therefore moves
  the probe inward (against the normal) when the force is too small. ``K_r`` in m/(N s).
* ``xi_d_dot = f(xi)`` is the nominal DS velocity (m/s); ``Lambda_P`` (1) the potential factor.
* Axis mask ``mask`` (1 = modulated axis, 0 = not): the modulation acts only on the masked axes:
  ``Lambda_R -> M Lambda_R`` and ``Lambda_P -> M Lambda_P M + (I - M)``, ``M = diag(mask)``.

Resolutions implemented
-----------------------
* rho along the normal: ``rho = (F_d . omega) / |F_e|`` so ``lambda_1 = 1 - 1/|rho| = 0`` at
  ``F_e = F_d``; positive below the setpoint, negative above; tangential ``1 + 1/|rho| > 1``.
  ``1/|rho| = |F_e| / |F_d . omega|`` is computed with a floored denominator and clipped at
  ``inv_rho_max`` (so Xi_P stays bounded when F_d -> 0).
* Basis: orthonormal with omega first (Householder, :func:`orthonormal_basis`), so
  ``Q^-1 = Q^T``. Because all tangential eigenvalues are equal, ``Q H Q^T`` equals the projector
  form ``lambda_1 w w^T + lambda_t (I - w w^T)`` for *any* such basis; :func:`potential_factor`
  evaluates that form (smooth, no branch), :func:`potential_factor_basis` the explicit one.
* Free-space guard: ``Xi_P = I + s (Q H Q^T - I)`` with ``s`` a C1 smoothstep of ``|F_e|``
  rising from 0 at ``f_on - width`` to 1 at ``f_on`` (N), times a smoothstep of ``|F_d|`` over
  [0, width] (F_d = 0 means free space in the task). Below that Xi_P = I exactly.
* Learning: ``Delta Lambda = (F_e - F_d) xi_d_dot^T`` = minus the gradient of ``P_tot`` w.r.t.
  ``Lambda_P``, so ``P_tot(Lambda + K dL) = P_tot(Lambda) - K |F_e - F_d|^2 |xi_d_dot|^2``
  (descent, exact since P_tot is linear in Lambda_P). Modes: ``rebase`` (default, eq. 29 as written:
  ``Lambda_P = Xi_P + K_u dL`` each sample) and ``accumulate`` (iterative learning: correction
  ``L += K_u h dL``, ``Lambda_P = Xi_P + L``). The correction is norm-clipped (Frobenius) at
  ``correction_max``; with ``|lambda| <= 1 + inv_rho_max`` Lambda_P is bounded.
  Units: K_u is 1/W in ``rebase`` (dL is in W), 1/J per second in ``accumulate``.
"""
from __future__ import annotations

from cosim.ops import ops

__all__ = [
    "robust_term", "mask_potential", "adaptive_ds", "passivity_observer", "port_power",
    "smoothstep", "potential_eigenvalues", "orthonormal_basis", "potential_factor",
    "potential_factor_basis", "learning_step", "clip_norm", "update_potential",
    "planner_step", "tank_scale", "tank_update", "speed_limit",
]

_TINY = 1e-12


def robust_term(F_e, F_d, K_r, mask=(1.0, 1.0, 1.0)):
    """Eq. 9: ``Lambda_R = K_r * M (F_e - F_d)`` (m/s). K_r scalar, m/(N s)."""
    o = ops(F_e, F_d, K_r)
    return K_r * o.vec(mask) * (o.vec(F_e) - o.vec(F_d))


def mask_potential(Lambda, mask=(1.0, 1.0, 1.0)):
    """``M Lambda M + (I - M)``: unmasked axes keep the nominal DS (identity)."""
    o = ops(Lambda)
    Lambda = o.mat(Lambda)
    m = o.vec(mask)
    M = o.diag(m)
    n = Lambda.shape[0]
    return o.mm(o.mm(M, Lambda), M) + o.eye(n) - M


def adaptive_ds(Lambda_P, xi_d_dot, Lambda_R):
    """Eq. 8: ``xi_a_dot = Lambda_P xi_d_dot + Lambda_R`` (m/s), with ``xi_d_dot = f(xi)``."""
    o = ops(Lambda_P, xi_d_dot, Lambda_R)
    return o.mv(o.mat(Lambda_P), o.vec(xi_d_dot)) + o.vec(Lambda_R)


def passivity_observer(Lambda_P, xi_d_dot, Lambda_R, F_e, F_d):
    """Eq. 22, 23, 28: ``(P_ref, P_ref_star, P_tot)`` in W.

    ``P_ref = -(Lambda_P xi_d_dot)^T F_e - Lambda_R^T F_d``, ``P_ref* = -(Lambda_P xi_d_dot)^T F_d``,
    ``P_tot = P_ref - P_ref*`` (eq. 27: non-passive if ``P_tot > 0``).
    """
    o = ops(Lambda_P, xi_d_dot, Lambda_R, F_e, F_d)
    v = o.mv(o.mat(Lambda_P), o.vec(xi_d_dot))
    F_e, F_d, Lambda_R = o.vec(F_e), o.vec(F_d), o.vec(Lambda_R)
    P_ref = -o.dot(v, F_e) - o.dot(Lambda_R, F_d)
    P_star = -o.dot(v, F_d)
    return P_ref, P_star, P_ref - P_star


def port_power(xi_dot, F_e):
    """Physical port power ``-xi_dot^T F_e`` (W): power the probe delivers into the tissue."""
    o = ops(xi_dot, F_e)
    return -o.dot(o.vec(xi_dot), o.vec(F_e))


def smoothstep(x, x0, x1):
    """C1 step: 0 for ``x <= x0``, 1 for ``x >= x1``, ``3s^2 - 2s^3`` between."""
    o = ops(x)
    s = o.fmin(o.fmax((x - x0) / max(x1 - x0, _TINY), 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


def _normal(o, F_e):
    F_e = o.vec(F_e)
    nF = o.sqrt(o.dot(F_e, F_e) + _TINY * _TINY)  # smooth at F_e = 0 (finite CasADi Jacobian)
    return F_e, nF, F_e / nF


def potential_eigenvalues(F_e, F_d, inv_rho_max=10.0, eps=1e-6):
    """Eq. 33 with rho along the normal: ``(lambda_1, lambda_t, rho)``.

    ``rho = (F_d . omega)/|F_e|``, ``1/|rho| = min(|F_e| / max(|F_d . omega|, eps), inv_rho_max)``.
    """
    o = ops(F_e, F_d)
    F_e, nF, w = _normal(o, F_e)
    Fdn = o.dot(o.vec(F_d), w)
    inv = o.fmin(nF / o.fmax(o.fabs(Fdn), eps), inv_rho_max)
    rho = Fdn / o.fmax(nF, _TINY)
    return 1.0 - inv, 1.0 + inv, rho


def orthonormal_basis(omega):
    """Orthonormal ``Q`` (columns) with first column ``+-omega`` (Householder); ``Q^-1 = Q^T``.

    ``v = e1 - s omega`` with ``s = -sign(omega_1)`` chosen so ``|v|^2 = 2(1 + |omega_1|) >= 2``;
    ``Q = I - 2 v v^T / |v|^2`` maps e1 to ``s omega``. The sign of a column does not change
    ``Q H Q^T``.
    """
    o = ops(omega)
    w = o.vec(omega)
    w = w / o.fmax(o.sqrt(o.dot(w, w)), _TINY)
    s = o.if_else(w[0] > 0, -1.0, 1.0)
    e1 = o.vec([1.0, 0.0, 0.0])
    v = e1 - s * w
    return o.eye(3) - 2.0 * o.outer(v, v) / o.fmax(o.dot(v, v), _TINY)


def _contact_weight(o, nF, F_d, f_on, width):
    F_d = o.vec(F_d)
    nFd = o.sqrt(o.dot(F_d, F_d) + _TINY * _TINY)
    return smoothstep(nF, f_on - width, f_on) * smoothstep(nFd, 0.0, width)


def potential_factor(F_e, F_d, f_on=1.0, width=0.5, inv_rho_max=10.0, eps=1e-6):
    """Eq. 31-33 (resolved): ``Xi_P = I + s(|F_e|) (Q H Q^T - I)`` (dimensionless, 3x3).

    ``Q H Q^T = lambda_1 w w^T + lambda_t (I - w w^T)``, ``w = F_e/|F_e|``; ``s`` is
    :func:`smoothstep` of ``|F_e|`` from ``f_on - width`` to ``f_on`` times :func:`smoothstep` of
    ``|F_d|`` from 0 to ``width`` (free space, or no desired force yet -> identity; without the
    second factor a contact with ``F_d = 0`` would make ``lambda_1 = 1 - inv_rho_max`` and push the
    probe off before contact can be detected).
    """
    o = ops(F_e, F_d)
    F_e_, nF, w = _normal(o, F_e)
    l1, lt, _ = potential_eigenvalues(F_e, F_d, inv_rho_max, eps)
    P = o.outer(w, w)
    I = o.eye(3)
    QHQ = l1 * P + lt * (I - P)
    s = _contact_weight(o, nF, F_d, f_on, width)
    return I + s * (QHQ - I)


def potential_factor_basis(F_e, F_d, f_on=1.0, width=0.5, inv_rho_max=10.0, eps=1e-6):
    """Same as :func:`potential_factor`, through the explicit ``Q(omega) H(rho) Q(omega)^T``."""
    o = ops(F_e, F_d)
    F_e_, nF, w = _normal(o, F_e)
    l1, lt, _ = potential_eigenvalues(F_e, F_d, inv_rho_max, eps)
    Q = orthonormal_basis(w)
    H = o.diag(o.vertcat(l1, lt, lt))
    s = _contact_weight(o, nF, F_d, f_on, width)
    I = o.eye(3)
    return I + s * (o.mm(o.mm(Q, H), o.T(Q)) - I)


def learning_step(F_e, F_d, xi_d_dot):
    """Eq. 30 (resolved): ``Delta Lambda = (F_e - F_d) xi_d_dot^T`` (W), = ``-dP_tot/dLambda_P``."""
    o = ops(F_e, F_d, xi_d_dot)
    return o.outer(o.vec(F_e) - o.vec(F_d), o.vec(xi_d_dot))


def clip_norm(A, max_norm):
    """``A`` scaled down so its Frobenius norm is at most ``max_norm`` (unchanged if inside)."""
    o = ops(A)
    n = o.sqrt(o.sumsqr(A) + _TINY * _TINY)  # smooth at A = 0 (finite CasADi Jacobian)
    return A * o.fmin(1.0, max_norm / n)


def update_potential(Xi_P, correction_prev, dLambda, K_u, h, mode="rebase", correction_max=2.0):
    """Eq. 29: returns ``(Lambda_P, correction)``.

    ``rebase``: ``correction = clip(K_u dLambda)``; ``accumulate``:
    ``correction = clip(correction_prev + K_u h dLambda)``. ``Lambda_P = Xi_P + correction``.
    ``mode`` is a Python string (a structural choice, not a signal).
    """
    o = ops(Xi_P, correction_prev, dLambda, K_u)
    if mode == "rebase":
        corr = clip_norm(K_u * o.mat(dLambda), correction_max)
    elif mode == "accumulate":
        corr = clip_norm(o.mat(correction_prev) + K_u * h * o.mat(dLambda), correction_max)
    else:
        raise ValueError(f"adapt.mode: unknown mode {mode!r} (rebase, accumulate)")
    return o.mat(Xi_P) + corr, corr


def tank_scale(E, E_low):
    """Energy-tank availability in [0, 1]: smoothstep of the tank energy ``E`` (J) over [0, E_low]."""
    return smoothstep(E, 0.0, E_low)


def tank_update(E, P, h, E_max):
    """Tank energy after a sample: ``min(max(E - h P, 0), E_max)`` (J); P the observed power (W).

    Non-passive power (P > 0) drains the tank, passive power refills it up to ``E_max`` (the
    overflow is dissipated). Hence the observed energy ``int P dt <= E(0)`` for all time.
    """
    o = ops(E, P)
    return o.fmin(o.fmax(E - h * P, 0.0), E_max)


def speed_limit(v, v_max):
    """``v`` scaled down to the norm ``v_max`` (m/s) if it is faster, else unchanged (direction
    kept, smooth in ``v`` away from the bound)."""
    o = ops(v, v_max)
    v = o.vec(v)
    n = o.sqrt(o.dot(v, v))
    return v * o.fmin(1.0, v_max / o.fmax(n, _TINY))


def planner_step(xi_d_dot, F_e, F_d, correction_prev, E_tank, K_r, K_u, h,
                 mask=(1.0, 1.0, 1.0), mode="rebase", correction_max=2.0, f_on=1.0, width=0.5,
                 inv_rho_max=10.0, tank_enabled=False, E_low=0.2, E_max=2.0, speed_max=None,
                 output_speed_max=None):
    """One planner sample (eq. 8, 9, 22-33, optional tank). Returns a tuple

    ``(xi_a_dot, Lambda_P, correction, Lambda_R, Xi_P, P_ref, P_ref_star, P_tot, E_tank_next, scale)``.

    Order: ``Lambda_R``, ``Xi_P``, ``Delta Lambda``, ``Lambda_P`` (masked), then the PO with the
    new ``Lambda_P``. With the tank enabled (Hannaford-Ryu / Kronander-Billard style), the planner
    output is scaled by the tank availability ``a`` whenever the observed power is non-passive
    (``P_tot > 0``): ``Lambda_P -> a Lambda_P``, ``Lambda_R -> a Lambda_R``. P_tot is homogeneous of
    degree one in ``(Lambda_P, Lambda_R)``, so the scaled power is exactly ``a P_tot``; it drains the
    tank, passive power refills it up to ``E_max``. As ``a -> 0`` when the tank empties, the observed
    energy ``int P_tot dt`` stays below the initial budget ``E(0)``.

    Speed limits (m/s, None = none): ``speed_max`` bounds the norm of the nominal DS velocity
    before anything else (the limited field is the nominal DS the observer and the learning see);
    ``output_speed_max`` bounds the norm of the adapted velocity ``xi_a_dot`` the robot is asked
    to follow (the modulation can amplify the tangential speed up to ``1 + inv_rho_max`` times).
    """
    o = ops(xi_d_dot, F_e, F_d, correction_prev, E_tank, K_r, K_u)
    xi_d_dot, F_e, F_d = o.vec(xi_d_dot), o.vec(F_e), o.vec(F_d)
    if speed_max is not None:
        xi_d_dot = speed_limit(xi_d_dot, speed_max)
    Lambda_R = robust_term(F_e, F_d, K_r, mask)
    Xi = potential_factor(F_e, F_d, f_on, width, inv_rho_max)
    dL = learning_step(F_e, F_d, xi_d_dot)
    Lam, corr = update_potential(Xi, correction_prev, dL, K_u, h, mode, correction_max)
    Lam = mask_potential(Lam, mask)
    if tank_enabled:
        _, _, P0 = passivity_observer(Lam, xi_d_dot, Lambda_R, F_e, F_d)
        avail = tank_scale(E_tank, E_low)
        a = o.if_else(P0 > 0, avail, 1.0)
        Lam = a * Lam
        Lambda_R = a * Lambda_R
    else:
        a = 1.0
    P_ref, P_star, P_tot = passivity_observer(Lam, xi_d_dot, Lambda_R, F_e, F_d)
    E_next = tank_update(E_tank, P_tot, h, E_max) if tank_enabled else E_tank
    xi_a_dot = adaptive_ds(Lam, xi_d_dot, Lambda_R)
    if output_speed_max is not None:
        xi_a_dot = speed_limit(xi_a_dot, output_speed_max)
    return xi_a_dot, Lam, corr, Lambda_R, Xi, P_ref, P_star, P_tot, E_next, a
