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
    f = [float(x) for x in F_e]
    nf = math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
    if nf < P["force.contact_threshold"]:
        return False
    # the sliding direction: the velocity across the last estimate (the skin's own motion
    # with a breath, along the normal, is no sliding); the force's direction before one
    ref = st.normal_estimate or tuple(x / nf for x in f)
    vn = xi_dot[0] * ref[0] + xi_dot[1] * ref[1] + xi_dot[2] * ref[2]
    vt = [xi_dot[i] - vn * ref[i] for i in range(3)]
    speed = math.sqrt(vt[0] * vt[0] + vt[1] * vt[1] + vt[2] * vt[2])
    if speed > FOLLOW_MIN_SPEED:   # friction mu F_n against the sliding added back
        mu = P["orient.friction"]
        g = mu * nf / math.sqrt(1.0 + mu * mu) / speed
        f = [f[i] + g * vt[i] for i in range(3)]
    nf = math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
    n = [x / nf for x in f]
    if st.normal_estimate is not None:
        a = 1.0 - math.exp(-T / P["orient.filter_time"])
        m = [st.normal_estimate[i] + a * (n[i] - st.normal_estimate[i]) for i in range(3)]
        mn = math.sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2])
        n = [x / mn for x in m]
    st.normal_estimate = tuple(n)
    # the rotation on floats (R_d is 3 rows of 3 floats): NumPy's per-call cost on 3-vectors is
    # most of this sample's
    r = st.R_d
    axis, target = (r[0][2], r[1][2], r[2][2]), (-n[0], -n[1], -n[2])
    k = (axis[1] * target[2] - axis[2] * target[1], axis[2] * target[0] - axis[0] * target[2],
         axis[0] * target[1] - axis[1] * target[0])
    s = math.sqrt(k[0] * k[0] + k[1] * k[1] + k[2] * k[2])
    c = axis[0] * target[0] + axis[1] * target[1] + axis[2] * target[2]
    angle = math.atan2(s, c)
    if angle < 1e-9:
        return False
    step = min(angle, P["orient.rate_max"] * T)
    kx, ky, kz = k[0] / s, k[1] / s, k[2] / s
    # Rodrigues: I + sin K + (1 - cos) K K, with K K = k k^T - I for the unit axis k
    sn, cs = math.sin(step), 1.0 - math.cos(step)
    M = ((1.0 + cs * (kx * kx - 1.0), cs * kx * ky - sn * kz, cs * kx * kz + sn * ky),
         (cs * kx * ky + sn * kz, 1.0 + cs * (ky * ky - 1.0), cs * ky * kz - sn * kx),
         (cs * kx * kz - sn * ky, cs * ky * kz + sn * kx, 1.0 + cs * (kz * kz - 1.0)))
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = r
    st.R_d = tuple((m0 * r00 + m1 * r10 + m2 * r20, m0 * r01 + m1 * r11 + m2 * r21, m0 * r02 + m1 * r12 + m2 * r22)
                   for m0, m1, m2 in M)
    return True
