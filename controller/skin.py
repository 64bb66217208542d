"""The probe follows the skin (``orient.follow``; docs/design.md, The probe follows the skin): the
held orientation turned towards the inward normal estimated from the measured force.
"""
from __future__ import annotations

import math

__all__ = ["FOLLOW_MIN_SPEED", "turn_to_skin"]

#: m/s: below this tip speed the friction's direction is unknown, and the force is taken whole
FOLLOW_MIN_SPEED = 2e-3


def turn_to_skin(st, P, T: float, F_e, xi_dot) -> bool:
    """Turn the held orientation ``R_d`` (of the held state ``st``; ``P`` the parameters, ``T`` the
    planner sample, s) towards the probe's axis along the inward normal
    estimated from the measured force (docs/design.md, The probe follows the skin); whether it
    turned. The measured force is the normal force plus friction ``-mu F_n`` along the sliding
    direction (the tip's velocity ``xi_dot``, m/s, W, across the last estimate); with the
    friction coefficient the controller assumes (``orient.friction``) added back, its
    direction is the normal's, low-passed over ``orient.filter_time``; ``R_d`` turns about
    ``a x a_d`` (``a`` its probe axis, ``a_d`` the target) by at most ``orient.rate_max T``."""
    # on scalars, each operation in the order of the vector forms in the docstring's terms (NumPy's
    # per-call cost on 3-vectors, and Python's on comprehensions, are most of this sample's)
    f0, f1, f2 = float(F_e[0]), float(F_e[1]), float(F_e[2])
    nf = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
    if nf < P["force.contact_threshold"]:
        return False
    # the sliding direction: the velocity across the last estimate (the skin's own motion
    # with a breath, along the normal, is no sliding); the force's direction before one
    est = st.normal_estimate
    r0, r1, r2 = est if est else (f0 / nf, f1 / nf, f2 / nf)
    vn = xi_dot[0] * r0 + xi_dot[1] * r1 + xi_dot[2] * r2
    v0, v1, v2 = xi_dot[0] - vn * r0, xi_dot[1] - vn * r1, xi_dot[2] - vn * r2
    speed = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    if speed > FOLLOW_MIN_SPEED:   # friction mu F_n against the sliding added back
        mu = P["orient.friction"]
        g = mu * nf / math.sqrt(1.0 + mu * mu) / speed
        f0, f1, f2 = f0 + g * v0, f1 + g * v1, f2 + g * v2
    nf = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
    n0, n1, n2 = f0 / nf, f1 / nf, f2 / nf
    if est is not None:
        a = 1.0 - math.exp(-T / P["orient.filter_time"])
        e0, e1, e2 = est
        m0, m1, m2 = e0 + a * (n0 - e0), e1 + a * (n1 - e1), e2 + a * (n2 - e2)
        mn = math.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
        n0, n1, n2 = m0 / mn, m1 / mn, m2 / mn
    st.normal_estimate = (n0, n1, n2)
    # the rotation on floats (R_d is 3 rows of 3 floats): the probe axis a (R_d's third column)
    # turned towards the target -n
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = st.R_d
    t0, t1, t2 = -n0, -n1, -n2
    k0, k1, k2 = r12 * t2 - r22 * t1, r22 * t0 - r02 * t2, r02 * t1 - r12 * t0
    s = math.sqrt(k0 * k0 + k1 * k1 + k2 * k2)
    c = r02 * t0 + r12 * t1 + r22 * t2
    angle = math.atan2(s, c)
    if angle < 1e-9:
        return False
    step = min(angle, P["orient.rate_max"] * T)
    kx, ky, kz = k0 / s, k1 / s, k2 / s
    # Rodrigues: I + sin K + (1 - cos) K K, with K K = k k^T - I for the unit axis k
    sn, cs = math.sin(step), 1.0 - math.cos(step)
    m00, m01, m02 = 1.0 + cs * (kx * kx - 1.0), cs * kx * ky - sn * kz, cs * kx * kz + sn * ky
    m10, m11, m12 = cs * kx * ky + sn * kz, 1.0 + cs * (ky * ky - 1.0), cs * ky * kz - sn * kx
    m20, m21, m22 = cs * kx * kz - sn * ky, cs * ky * kz + sn * kx, 1.0 + cs * (kz * kz - 1.0)
    st.R_d = ((m00 * r00 + m01 * r10 + m02 * r20, m00 * r01 + m01 * r11 + m02 * r21, m00 * r02 + m01 * r12 + m02 * r22),
              (m10 * r00 + m11 * r10 + m12 * r20, m10 * r01 + m11 * r11 + m12 * r21, m10 * r02 + m11 * r12 + m12 * r22),
              (m20 * r00 + m21 * r10 + m22 * r20, m20 * r01 + m21 * r11 + m22 * r21, m20 * r02 + m21 * r12 + m22 * r22))
    return True
