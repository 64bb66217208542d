"""tan-barrier-Lyapunov state-constrained controller (paper eq. 3-4), backend generic.

Per axis i (task space, frame W): ``e_1 = xi - xi_a`` (m), ``|e_1i| < gamma_i`` must hold.

Virtual control (eq. 4, resolved): ``alpha_1 = xi_a_dot - Delta_1 Y`` (m/s) with
``y_i = (gamma_i^2 / (2 pi e_1i)) sin(pi e_1i^2 / gamma_i^2) = e_1i sinc(u_i) / 2``,
``u_i = pi e_1i^2 / gamma_i^2``. The removable singularity at e = 0 is handled by evaluating
``sinc`` through its Taylor series for ``u < 1e-3`` (error < 1e-22), identically on NumPy and CasADi.

Control force (eq. 3, sign-checked)::

    F_c = -[e_1i / cos^2(pi e_1i^2 / (2 gamma_i^2))] + D_hat alpha_1_dot + C_hat alpha_1 + G_hat
          - delta_p e_2 - delta_r sgn(e_2) - F_e

Lyapunov check, plant ``D xi_dd + C xi_d + G = F_c + F_e`` (F_e: tissue force on the probe,
acting on the robot; D - 2C skew), ``e_2 = xi_dot - alpha_1``:

* ``V_1 = sum (gamma_i^2/pi) tan(pi e_1i^2/(2 gamma_i^2))``; ``V_1dot = sum k_i (e_2i - delta_1i y_i)``
  with ``k_i = e_1i / cos^2(.)``, and ``k_i y_i = e_1i^2 sinc(u_i) / (2 cos^2) >= 0`` for
  ``|e_1i| < gamma_i`` (u < pi).
* ``V_2 = e_2^T D e_2 / 2``; ``V_2dot = e_2^T (F_c + F_e - C alpha_1 - G - D alpha_1dot)``
  (skew term cancelled). The barrier term ``-k`` in F_c cancels the cross term ``sum k_i e_2i``
  of V_1dot: the paper's sign is right. The paper's ``+F_e`` would give ``2 F_e`` in V_2dot;
  with F_e on the right-hand side of the robot dynamics (paper eq. 1; F_e the outward tissue force of controller.laws)
  the compensation must be ``-F_e``: **fixed to -F_e**.
* With BFNN weight laws (``controller.bfnn``) the estimation errors cancel in ``V_W``; the remaining
  approximation error is dominated by ``delta_r`` (sgn) or made ultimately bounded (boundary layer).

``sgn`` (``mode='sign'``) or boundary layer ``tanh(e_2/eps)`` (``mode='tanh'``, **the default**:
delta_r = 50..75 N with a pure sgn chatters at a 100 Hz sample rate).
"""
from __future__ import annotations

import math

from cosim.ops import ops

__all__ = ["sinc", "barrier_Y", "barrier_Y_prime", "barrier_gain", "barrier_V",
           "virtual_control", "virtual_control_rate", "robust_sign", "blf_force", "margin"]

_U_SERIES = 1e-3


def sinc(u):
    """``sin(u)/u`` with the removable singularity at 0 (series below ``u = 1e-3``)."""
    o = ops(u)
    u2 = u * u
    series = 1.0 - u2 / 6.0 + u2 * u2 / 120.0
    return o.if_else(o.fabs(u) < _U_SERIES, series, o.sin(u) / o.if_else(o.fabs(u) < _U_SERIES, 1.0, u))


def _u(o, e1, gamma):
    e1, g = o.vec(e1), o.vec(gamma)
    return e1, g, math.pi * e1 * e1 / (g * g)


def barrier_Y(e1, gamma):
    """``Y`` of eq. 4 (m): ``y_i = e_1i sinc(pi e_1i^2/gamma_i^2) / 2``."""
    o = ops(e1, gamma)
    e1, g, u = _u(o, e1, gamma)
    return 0.5 * e1 * sinc(u)


def barrier_Y_prime(e1, gamma):
    """``dy_i/de_1i = cos(u) - sinc(u)/2`` (1), ``u = pi e^2/gamma^2`` (limit 1/2 at e = 0)."""
    o = ops(e1, gamma)
    e1, g, u = _u(o, e1, gamma)
    return o.cos(u) - 0.5 * sinc(u)


def barrier_gain(e1, gamma):
    """Barrier term of eq. 3: ``e_1i / cos^2(pi e_1i^2 / (2 gamma_i^2))`` (m; N with unit gain)."""
    o = ops(e1, gamma)
    e1, g, u = _u(o, e1, gamma)
    c = o.cos(0.5 * u)
    return e1 / (c * c)


def barrier_V(e1, gamma):
    """tan-BLF ``V_1 = sum (gamma_i^2/pi) tan(pi e_1i^2 / (2 gamma_i^2))`` (m^2)."""
    o = ops(e1, gamma)
    e1, g, u = _u(o, e1, gamma)
    return o.sum(g * g / math.pi * o.tan(0.5 * u))


def margin(e1, gamma):
    """``min_i (gamma_i - |e_1i|)`` (m); positive inside the constraint."""
    o = ops(e1, gamma)
    d = o.vec(gamma) - o.fabs(o.vec(e1))
    return o.fmin(o.fmin(d[0], d[1]), d[2])


def virtual_control(xi_a_dot, e1, gamma, delta1):
    """Eq. 4 (resolved): ``alpha_1 = xi_a_dot - diag(delta1) Y(e_1)`` (m/s)."""
    o = ops(xi_a_dot, e1, gamma, delta1)
    return o.vec(xi_a_dot) - o.vec(delta1) * barrier_Y(e1, gamma)


def virtual_control_rate(xi_a_ddot, e1, e1_dot, gamma, delta1):
    """``alpha_1_dot = xi_a_ddot - diag(delta1) Y'(e_1) e_1_dot`` (m/s^2)."""
    o = ops(xi_a_ddot, e1, e1_dot, gamma, delta1)
    return o.vec(xi_a_ddot) - o.vec(delta1) * barrier_Y_prime(e1, gamma) * o.vec(e1_dot)


def robust_sign(e2, eps=0.1, mode="tanh"):
    """``sgn(e_2)`` (``mode='sign'``) or boundary layer ``tanh(e_2/eps)`` (``'tanh'``, eps in m/s)."""
    o = ops(e2)
    e2 = o.vec(e2)
    if mode == "sign":
        return o.sign(e2)
    if mode == "tanh":
        return o.tanh(e2 / eps)
    raise ValueError(f"blf.sign_mode: unknown mode {mode!r} (tanh, sign)")


def blf_force(e1, e2, alpha1, alpha1_dot, D_hat, C_hat, G_hat, F_e, gamma, delta_p, delta_r,
              eps=0.1, mode="tanh"):
    """Eq. 3 (sign-checked, see module doc): task-space control force ``F_c`` (N, W).

    ``D_hat``, ``C_hat`` are the diagonals (3-vectors, kg and kg/s) of the BFNN inertia and
    Coriolis/damping estimates, ``G_hat`` the gravity-like force estimate (N), ``F_e`` the measured
    tissue force on the probe (N), ``delta_p`` (N s/m) and ``delta_r`` (N) per-axis gains.
    """
    o = ops(e1, e2, alpha1, alpha1_dot, D_hat, C_hat, G_hat, F_e)
    v = o.vec
    return (-barrier_gain(e1, gamma) + v(D_hat) * v(alpha1_dot) + v(C_hat) * v(alpha1) + v(G_hat)
            - v(delta_p) * v(e2) - v(delta_r) * robust_sign(e2, eps, mode) - v(F_e))
