"""Planner laws (eq. 8-9, 22-40) against hand-computed values, and their properties."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from controller import ds, laws

vec3 = st.lists(st.floats(-20, 20, allow_nan=False), min_size=3, max_size=3).map(np.array)
vel3 = st.lists(st.floats(-2, 2, allow_nan=False), min_size=3, max_size=3).map(np.array)


def plugin_field(xi, p):
    """A plug-in field for the registry test: ``-2 (xi - goal)``."""
    return ds.straight_line(xi, p["goal"], [2.0, 2.0, 2.0])


# -- DS library (eq. 34, 35, 37-38, 40) --------------------------------------------------------
def test_ds1_ds2_hand_values():
    assert np.allclose(ds.ds1([0.5, -1.0, 7.0]), [-0.5, 1.0, 0.0])
    x = 0.5
    assert np.allclose(ds.ds2([x, -1.0, 7.0]), [-x, -x * np.cos(x) + 1.0, 0.0])
    assert np.allclose(ds.ds1([0.5, 9.0, -1.0], axes=(0, 2)), [-0.5, 0.0, 1.0])


def test_limit_cycle_is_polar_field():
    c = np.array([1.0, 2.0, 0.0])
    # on the cycle (r = r0): purely tangential, |v| = r0 * theta_dot, counter-clockwise
    v = ds.limit_cycle(c + [0.25, 0.0, 0.3], c, K_a=4.0, r0=0.25, theta_dot=0.5)
    assert np.allclose(v, [0.0, 0.125, 0.0])
    # outside at r = 0.5 on the y axis: r_dot = -4 (0.5 - 0.25) = -1 inward, tangential -theta_dot*r in x
    v = ds.limit_cycle(c + [0.0, 0.5, 0.0], c, K_a=4.0, r0=0.25, theta_dot=0.5)
    assert np.allclose(v, [-0.25, -1.0, 0.0])
    assert np.all(np.isfinite(ds.limit_cycle(c, c)))


def test_straight_line_eq40():
    v = ds.straight_line([1.0, 0.0, 0.5], [0.75, 0.16, 0.05], [3.0, 3.0, 3.0])
    assert np.allclose(v, [-0.75, 0.48, -1.35])


def test_registry_and_plugin():
    p = dict(goal=np.array([1.0, 0.0, 0.0]), Q=[3, 3, 3], center=[0, 0, 0], K_a=4, r0=0.25,
             theta_dot=0.5, plane="xy")
    assert np.allclose(ds.make_field("line", p)([0, 0, 0]), [3, 0, 0])
    f = ds.make_field(f"{__name__}:plugin_field", p)
    assert np.allclose(f([0, 0, 0]), [2, 0, 0])
    with pytest.raises(ValueError, match="ds.kind"):
        ds.make_field("nope", p)
    with pytest.raises(ValueError, match="ds.kind"):
        ds.make_field("no_such_module_xyz:f", p)


# -- adaptive DS (eq. 8-9) ---------------------------------------------------------------------
def test_robust_term_sign_too_little_force_moves_inward():
    # outward normal +z; F_e = 3 N < F_d = 5 N -> Lambda_R points inward (-z)
    assert np.allclose(laws.robust_term([0, 0, 3], [0, 0, 5], 0.1), [0, 0, -0.2])
    assert np.allclose(laws.robust_term([1, 2, 3], [0, 0, 5], 0.1, mask=[1, 0, 1]), [0.1, 0, -0.2])


def test_adaptive_ds_eq8_and_mask():
    L = np.diag([2.0, 1.0, 0.5])
    assert np.allclose(laws.adaptive_ds(L, [1, 2, 3], [0.1, 0, -0.2]), [2.1, 2.0, 1.3])
    Lm = laws.mask_potential(np.full((3, 3), 3.0), [1, 0, 1])
    assert np.allclose(Lm, [[3, 0, 3], [0, 1, 0], [3, 0, 3]])


# -- passivity observer (eq. 22-28) and port power ---------------------------------------------
def test_passivity_observer_hand_values():
    P_ref, P_star, P_tot = laws.passivity_observer(np.eye(3), [0, 0, -1], [0, 0, -0.2],
                                                   [0, 0, 3], [0, 0, 5])
    assert (P_ref, P_star, P_tot) == pytest.approx((4.0, 5.0, -1.0))
    assert laws.port_power([0, 0, -0.1], [0, 0, 4]) == pytest.approx(0.4)


# -- potential factor (eq. 31-33, resolved) ----------------------------------------------------
def test_xi_identity_in_free_space():
    assert np.array_equal(laws.potential_factor([0, 0, 0], [0, 0, 5]), np.eye(3))
    assert np.array_equal(laws.potential_factor([0.1, 0, 0.2], [0, 0, 5]), np.eye(3))
    assert np.array_equal(laws.potential_factor([0, 0, 4.0], [0, 0, 0]), np.eye(3))  # no F_d yet


def test_xi_normal_eigenvalue_zero_at_setpoint_and_tangential_two():
    Xi = laws.potential_factor([0, 0, 5], [0, 0, 5])
    assert np.allclose(Xi, np.diag([2.0, 2.0, 0.0]))


def test_xi_hand_value_oblique():
    w = np.array([0.6, 0.0, 0.8])
    Xi = laws.potential_factor(5 * w, 10 * w)  # 1/rho = 0.5
    P = np.outer(w, w)
    assert np.allclose(Xi, 0.5 * P + 1.5 * (np.eye(3) - P))
    assert np.allclose(laws.potential_factor_basis(5 * w, 10 * w), Xi)


@settings(max_examples=60, deadline=None)
@given(vec3, st.floats(2.0, 30.0), st.floats(0.05, 3.0))
def test_xi_eigen_signs(dirn, Fd, ratio):
    n = np.linalg.norm(dirn)
    if n < 1e-3:
        return
    w = dirn / n
    F_e = ratio * Fd * w  # |F_e| / F_d = ratio
    Xi = laws.potential_factor(F_e, Fd * w, f_on=1.0, width=0.5)
    if np.linalg.norm(F_e) < 1.0:
        return
    lam = Xi @ w @ w
    if ratio < 1:
        assert lam > 0
    elif ratio > 1:
        assert lam < 0
    t = np.cross(w, [1.0, 0.0, 0.0]) if abs(w[0]) < 0.9 else np.cross(w, [0.0, 1.0, 0.0])
    t /= np.linalg.norm(t)
    assert t @ Xi @ t > 1.0
    assert np.allclose(Xi @ w, lam * w)
    assert np.allclose(Xi, Xi.T)
    Q = laws.orthonormal_basis(w)
    assert np.allclose(Q.T @ Q, np.eye(3)) and np.allclose(abs(Q[:, 0] @ w), 1.0)
    assert np.allclose(laws.potential_factor_basis(F_e, Fd * w), Xi)


def test_xi_bounded_by_inv_rho_max():
    Xi = laws.potential_factor([0, 0, 100.0], [0, 0, 0.5], inv_rho_max=10.0)
    assert np.allclose(np.linalg.eigvalsh(Xi), [-9.0, 11.0, 11.0])


# -- learning update (eq. 29-30, resolved) -----------------------------------------------------
def test_learning_step_hand_value():
    dL = laws.learning_step([0, 0, 3], [0, 0, 5], [1, 0, -1])
    assert np.allclose(dL, [[0, 0, 0], [0, 0, 0], [-2, 0, 2]])


@settings(max_examples=100, deadline=None)
@given(vec3, vec3, vel3, st.floats(0.0, 0.5), st.floats(0.0, 1.0))
def test_learning_step_is_descent_on_P_tot(F_e, F_d, f, K_u, K_r):
    Xi = laws.potential_factor(F_e, F_d)
    L_R = laws.robust_term(F_e, F_d, K_r)
    dL = laws.learning_step(F_e, F_d, f)
    _, _, P0 = laws.passivity_observer(Xi, f, L_R, F_e, F_d)
    _, _, P1 = laws.passivity_observer(Xi + K_u * dL, f, L_R, F_e, F_d)
    drop = K_u * np.sum((F_e - F_d) ** 2) * np.sum(f ** 2)
    assert P1 == pytest.approx(P0 - drop, rel=1e-9, abs=1e-9)
    assert P1 <= P0 + 1e-9
    # the clipped step is still a descent step
    Lam, corr = laws.update_potential(Xi, np.zeros((3, 3)), dL, K_u, 0.01, "rebase", 0.5)
    _, _, P2 = laws.passivity_observer(Lam, f, L_R, F_e, F_d)
    assert P2 <= P0 + 1e-9
    assert np.linalg.norm(corr) <= 0.5 + 1e-12


def test_accumulate_mode_is_bounded():
    corr = np.zeros((3, 3))
    Xi = np.eye(3)
    for _ in range(2000):
        Lam, corr = laws.update_potential(Xi, corr, np.full((3, 3), 50.0), 0.5, 0.01, "accumulate", 2.0)
    assert np.linalg.norm(corr) == pytest.approx(2.0)
    assert np.linalg.norm(Lam - Xi) <= 2.0 + 1e-12
    with pytest.raises(ValueError, match="adapt.mode"):
        laws.update_potential(Xi, corr, corr, 0.5, 0.01, "other")


# -- energy tank -------------------------------------------------------------------------------
def test_tank_keeps_observed_energy_below_budget():
    rng = np.random.default_rng(1)
    E, E0, h, observed = 0.5, 0.5, 0.01, 0.0
    corr = np.zeros((3, 3))
    for k in range(3000):
        F_e = np.array([0, 0, 5.0]) + rng.normal(0, 3, 3)
        f = rng.normal(0, 0.5, 3)
        out = laws.planner_step(f, F_e, [0, 0, 5.0], corr, E, 0.1, 0.5, h,
                                tank_enabled=True, E_low=0.2, E_max=1.0)
        P_tot, E = out[7], out[8]
        observed += h * P_tot
        assert 0.0 <= E <= 1.0
    assert observed <= E0 + 1e-9
    # without the tank the same inputs accumulate far more (sanity)
    rng = np.random.default_rng(1)
    free = 0.0
    for k in range(3000):
        F_e = np.array([0, 0, 5.0]) + rng.normal(0, 3, 3)
        f = rng.normal(0, 0.5, 3)
        free += h * max(laws.planner_step(f, F_e, [0, 0, 5.0], corr, 0.0, 0.1, 0.5, h)[7], 0.0)
    assert free > E0


def test_planner_step_order_and_values():
    f = np.array([0.0, 0.0, -1.0])
    out = laws.planner_step(f, [0, 0, 5.0], [0, 0, 5.0], np.zeros((3, 3)), 0.0, 0.1, 0.5, 0.01)
    xa_dot, Lam = out[0], out[1]
    # at F_e = F_d the normal DS component vanishes (lambda_1 = 0), no force error -> no motion in z
    assert np.allclose(xa_dot, [0, 0, 0])
    assert np.allclose(Lam, np.diag([2, 2, 0]))
