"""tan-BLF (eq. 3-4) and BFNN (eq. 5-6): hand values, the removable singularity, and the barrier
property on a disturbed double integrator (Hypothesis)."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from controller import bfnn, blf

G = np.array([0.05, 0.05, 0.05])
D1 = np.array([23.0, 23.0, 25.0])
DP = np.array([3.0, 3.0, 3.0])
DR = np.array([50.0, 50.0, 75.0])


def test_Y_hand_values_and_singularity():
    e = 0.03
    u = math.pi * e * e / 0.05 ** 2
    y = 0.05 ** 2 / (2 * math.pi * e) * math.sin(u)  # the paper's form
    assert blf.barrier_Y([e, 0, -e], G) == pytest.approx([y, 0.0, -y], rel=1e-14)
    # near zero: y ~ e/2, dy/de -> 1/2, continuous across the series threshold
    assert blf.barrier_Y([1e-9, 0, 0], G)[0] == pytest.approx(0.5e-9, rel=1e-12)
    assert blf.barrier_Y_prime([0.0, 0, 0], G) == pytest.approx([0.5] * 3)
    uc = 1e-3
    ec = math.sqrt(uc) * 0.05 / math.sqrt(math.pi)
    lo, hi = blf.barrier_Y([ec * (1 - 1e-9), ec * (1 + 1e-9), 0], G)[:2]
    assert hi - lo == pytest.approx(2e-9 * ec * 0.5, rel=1e-3)
    # Y' against a central difference
    for e in (0.0, 0.004, 0.02, 0.045):
        d = (blf.barrier_Y([e + 1e-7, 0, 0], G)[0] - blf.barrier_Y([e - 1e-7, 0, 0], G)[0]) / 2e-7
        assert blf.barrier_Y_prime([e, 0, 0], G)[0] == pytest.approx(d, rel=1e-6, abs=1e-9)


def test_barrier_gain_and_V():
    e = 0.04
    k = e / math.cos(math.pi * e * e / (2 * 0.05 ** 2)) ** 2
    assert blf.barrier_gain([e, 0, 0], G)[0] == pytest.approx(k, rel=1e-14)
    V = 0.05 ** 2 / math.pi * math.tan(math.pi * e * e / (2 * 0.05 ** 2))
    assert blf.barrier_V([e, 0, 0], G) == pytest.approx(V, rel=1e-14)
    # dV/de equals the barrier gain (the term that cancels the cross term in V_dot)
    d = (blf.barrier_V([e + 1e-8, 0, 0], G) - blf.barrier_V([e - 1e-8, 0, 0], G)) / 2e-8
    assert d == pytest.approx(k, rel=1e-6)
    assert blf.barrier_V([0.0499999, 0, 0], G) > 1.0  # grows without bound at the constraint
    assert blf.margin([0.01, -0.03, 0.0], G) == pytest.approx(0.02)


def test_blf_force_hand_value_and_sign_modes():
    e1 = np.zeros(3)
    e2 = np.array([0.2, 0.0, -0.2])
    F_e = np.array([0.0, 0.0, 4.0])
    Fc = blf.blf_force(e1, e2, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3),
                       F_e, G, DP, DR, 0.1, "sign")
    # -delta_p e2 - delta_r sgn(e2) - F_e
    assert Fc == pytest.approx([-0.6 - 50, 0.0, 0.6 + 75 - 4.0])
    Fc = blf.blf_force(e1, e2, [1, 1, 1], [2, 2, 2], [1, 2, 3], [3, 3, 3], [0.5, 0, 0], F_e, G, DP, DR,
                       0.1, "tanh")
    t = np.tanh(e2 / 0.1)
    assert Fc == pytest.approx(np.array([3, 3, 3]) + np.array([2, 4, 6]) + [0.5, 0, 0] - DP * e2 - DR * t - F_e)
    with pytest.raises(ValueError, match="blf.sign_mode"):
        blf.robust_sign(e2, 0.1, "bad")


def test_virtual_control_eq4_resolved():
    a = blf.virtual_control([0.1, 0, 0], [0.02, 0, 0], G, D1)
    assert a[0] == pytest.approx(0.1 - 23 * blf.barrier_Y([0.02, 0, 0], G)[0])


def test_lyapunov_derivative_negative_without_disturbance():
    """V = V_1 + m/2 |e_2|^2 decreases along the exact closed loop (m xi_dd = F_c + F_e, F_e known)."""
    rng = np.random.default_rng(3)
    m = 2.0
    for _ in range(200):
        e1 = rng.uniform(-0.048, 0.048, 3)
        e2 = rng.normal(0, 0.3, 3)
        xa_dot, xa_ddot = rng.normal(0, 0.2, 3), rng.normal(0, 1.0, 3)
        F_e = rng.normal(0, 5, 3)
        alpha1 = blf.virtual_control(xa_dot, e1, G, D1)
        xi_dot = e2 + alpha1
        e1_dot = xi_dot - xa_dot
        a1d = blf.virtual_control_rate(xa_ddot, e1, e1_dot, G, D1)
        # exact model knowledge: D_hat = m, C_hat = 0, G_hat = 0
        Fc = blf.blf_force(e1, e2, alpha1, a1d, [m] * 3, [0] * 3, [0] * 3, F_e, G, DP, DR, 0.1, "tanh")
        xi_dd = (Fc + F_e) / m
        e2_dot = xi_dd - a1d
        Vdot = blf.barrier_gain(e1, G) @ e1_dot + m * e2 @ e2_dot
        assert Vdot <= 1e-12
        # with the paper's +F_e the same step is not guaranteed to decrease V
    e1, e2 = np.zeros(3), np.array([0.0, 0.0, 1e-3])
    Fc_paper = blf.blf_force(e1, e2, e1, e1, [m] * 3, [0] * 3, [0] * 3, -np.array([0, 0, 20.0]), G, DP, DR, 0.1, "tanh")
    assert m * e2 @ ((Fc_paper + np.array([0, 0, 20.0])) / m) > 0  # +F_e: V grows


def _simulate(e1_0, v0, dist_seed, T=1.0, m=2.0, rate=1000.0, sub=5, d_max=10.0):
    """Double integrator m xi_dd = F_c + d, reference on a circle; returns (min margin, max |W|)."""
    rng = np.random.default_rng(dist_seed)
    h = 1.0 / rate
    spec = bfnn.make_spec(3, 8, 0)
    n = spec.n_features
    W = [np.zeros((n, 3)) for _ in range(3)]
    w = 1.5
    ref = lambda t: (np.array([0.1 * np.cos(w * t), 0.1 * np.sin(w * t), 0.05 * np.sin(2 * w * t)]),
                     np.array([-0.1 * w * np.sin(w * t), 0.1 * w * np.cos(w * t), 0.1 * w * np.cos(2 * w * t)]),
                     np.array([-0.1 * w * w * np.cos(w * t), -0.1 * w * w * np.sin(w * t),
                               -0.2 * w * w * np.sin(2 * w * t)]))
    xa, _, _ = ref(0.0)
    xi, v = xa + e1_0, np.array(v0, float)
    xi0 = xi.copy()
    margin, wmax = np.inf, 0.0
    d = rng.uniform(-d_max, d_max, 3)
    for k in range(int(T * rate)):
        t = k * h
        if k % 50 == 0:
            d = rng.uniform(-d_max, d_max, 3)  # piecewise-constant bounded disturbance
        xa, xa_dot, xa_ddot = ref(t)
        e1 = xi - xa
        margin = min(margin, blf.margin(e1, G))
        assert margin > 0, f"constraint violated at t={t}"
        a1 = blf.virtual_control(xa_dot, e1, G, D1)
        e2 = v - a1
        a1d = blf.virtual_control_rate(xa_ddot, e1, v - xa_dot, G, D1)
        hf = bfnn.features(np.concatenate([(xi - xi0) / 0.2, v / 0.5]), spec)
        Dh, Ch, Gh = bfnn.estimates(*W, hf)
        Fc = blf.blf_force(e1, e2, a1, a1d, Dh, Ch, Gh, np.zeros(3), G, DP, DR, 0.1, "tanh")
        rates = bfnn.weight_rates(*W, hf, e2, a1, a1d)
        W = [Wi + h * r for Wi, r in zip(W, rates)]
        wmax = max(wmax, max(np.abs(Wi).max() for Wi in W))
        for _ in range(sub):  # plant: semi-implicit Euler on a finer grid, input held
            v = v + (h / sub) * (Fc + d) / m
            xi = xi + (h / sub) * v
    return margin, wmax


@settings(max_examples=10, deadline=None)
@given(st.lists(st.floats(-0.8, 0.8), min_size=3, max_size=3),
       st.lists(st.floats(-0.1, 0.1), min_size=3, max_size=3),
       st.integers(0, 10_000))
def test_barrier_holds_on_disturbed_double_integrator(e_frac, v0, seed):
    margin, wmax = _simulate(np.array(e_frac) * G, v0, seed)
    assert margin > 0
    # sigma-modification keeps the BFNN weights bounded (nu/beta |h| |e2| |a| scale)
    assert wmax < 1.0


def test_bfnn_features_partition_and_weight_leak():
    spec = bfnn.make_spec(3, 8, 0)
    h = bfnn.features(np.array([0.3, -2.0, 0.0, 5.0, 0.1, -0.7]), spec)
    assert h.shape == (spec.n_features,) == (1 + 18 + 8,)
    assert h[0] == 1.0
    assert np.allclose(h[1:19].reshape(6, 3).sum(axis=1), 1.0)  # normalised memberships
    W = np.ones((spec.n_features, 3))
    dW = bfnn.weight_rates(W, W, W, h, np.zeros(3), np.zeros(3), np.zeros(3))
    assert all(np.allclose(d, -5.0 * W) for d in dW)  # zero error: pure leak -beta W
    with pytest.raises(ValueError, match="bfnn.n_mf"):
        bfnn.make_spec(1)
