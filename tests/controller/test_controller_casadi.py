"""Every law evaluated on NumPy and on CasADi SX agrees to 1e-12 (one law, two backends)."""
import numpy as np
import pytest

from controller import bfnn, blf, ds, laws
from robots import panda
from controller.panda import task_torque
from cosim.codegen import casadi_function
from cosim.ops import to_numpy

rng = np.random.default_rng(42)
V3, M3 = (3, 1), (3, 3)


def _cmp(name, law, shapes, args, *static, **kw):
    f = casadi_function(name, law, shapes, *static, **kw)
    # numpy evaluation: the static values go back to the None positions
    it = iter(static)
    it_args = iter(args)
    full = [next(it) if s is None else next(it_args) for s in shapes]
    ref = law(*full, **kw)
    refs = list(ref) if isinstance(ref, tuple) else [ref]
    outs = f(*args)
    outs = list(outs) if isinstance(outs, (tuple, list)) else [outs]
    assert len(outs) == len(refs)
    for r, o in zip(refs, outs):
        r = np.asarray(r, dtype=float)
        o = to_numpy(o).reshape(r.shape)
        assert np.max(np.abs(r - o), initial=0.0) <= 1e-12 * max(1.0, np.max(np.abs(r), initial=0.0)), name


def r3(s=1.0):
    return rng.normal(0, s, 3)


CASES = 10


@pytest.mark.parametrize("k", range(CASES))
def test_planner_laws_agree(k):
    F_e, F_d, f = r3(6) + [0, 0, 4], r3(2) + [0, 0, 6], r3(0.5)
    L, corr = rng.normal(0, 1, (3, 3)), rng.normal(0, 0.3, (3, 3))
    mask = (1.0, 0.0, 1.0)
    _cmp("rt", lambda a, b: laws.robust_term(a, b, 0.1, mask), [V3, V3], [F_e, F_d])
    _cmp("mp", lambda a: laws.mask_potential(a, mask), [M3], [L])
    _cmp("ads", laws.adaptive_ds, [M3, V3, V3], [L, f, r3()])
    _cmp("po", laws.passivity_observer, [M3, V3, V3, V3, V3], [L, f, r3(), F_e, F_d])
    _cmp("pp", laws.port_power, [V3, V3], [f, F_e])
    _cmp("eig", laws.potential_eigenvalues, [V3, V3], [F_e, F_d])
    _cmp("xi", laws.potential_factor, [V3, V3], [F_e, F_d])
    _cmp("xib", laws.potential_factor_basis, [V3, V3], [F_e, F_d])
    _cmp("Q", laws.orthonormal_basis, [V3], [F_e])
    _cmp("ls", laws.learning_step, [V3, V3, V3], [F_e, F_d, f])
    _cmp("clip", lambda a: laws.clip_norm(a, 0.7), [M3], [L])
    for mode in ("rebase", "accumulate"):
        _cmp("up", lambda a, b, c: laws.update_potential(a, b, c, 0.5, 0.01, mode, 1.5),
             [M3, M3, M3], [L, corr, rng.normal(0, 3, (3, 3))])
    for tank in (False, True):
        _cmp("ps", lambda a, b, c, d, e: laws.planner_step(a, b, c, d, e, 0.1, 0.5, 0.01, mask=mask,
                                                           tank_enabled=tank, E_low=0.2),
             [V3, V3, V3, M3, (1, 1)], [f, F_e, F_d, corr, 0.05 + 0.1 * k])
    _cmp("tu", lambda E, P: laws.tank_update(E, P, 0.01, 1.0), [(1, 1), (1, 1)], [0.3, r3()[0] * 10])


def test_free_space_and_setpoint_branches_agree():
    for F_e, F_d in [([0, 0, 0], [0, 0, 5]), ([0, 0, 0.7], [0, 0, 5]), ([0, 0, 5], [0, 0, 5]),
                     ([0, 0, 3], [0, 0, 0]), ([1, 0, 0], [1, 0, 0])]:
        _cmp("xi", laws.potential_factor, [V3, V3], [np.array(F_e, float), np.array(F_d, float)])
    _cmp("Q", laws.orthonormal_basis, [V3], [np.array([1.0, 0, 0])])
    _cmp("Q", laws.orthonormal_basis, [V3], [np.array([-1.0, 0, 0])])


@pytest.mark.parametrize("k", range(CASES))
def test_ds_fields_agree(k):
    xi = r3(0.5)
    _cmp("ds1", ds.ds1, [V3], [xi])
    _cmp("ds2", ds.ds2, [V3], [xi])
    _cmp("lc", lambda x: ds.limit_cycle(x, [0.1, -0.2, 0], 4.0, 0.25, 0.5), [V3], [xi])
    _cmp("ln", lambda x: ds.straight_line(x, [0.75, 0.16, 0.05], [3, 3, 3]), [V3], [xi])


@pytest.mark.parametrize("k", range(CASES))
def test_blf_laws_agree(k):
    g = np.array([0.05, 0.05, 0.05])
    e1 = rng.uniform(-0.049, 0.049, 3)
    if k == 0:
        e1 = np.array([0.0, 1e-7, -3e-4])  # the series branch of the removable singularity
    e2, a1, a1d = r3(0.3), r3(0.3), r3(2)
    d1, dp, dr = np.array([23, 23, 25.0]), np.array([3, 3, 3.0]), np.array([50, 50, 75.0])
    _cmp("Y", blf.barrier_Y, [V3, None], [e1], g)
    _cmp("Yp", blf.barrier_Y_prime, [V3, None], [e1], g)
    _cmp("bg", blf.barrier_gain, [V3, None], [e1], g)
    _cmp("V", blf.barrier_V, [V3, None], [e1], g)
    _cmp("m", blf.margin, [V3, None], [e1], g)
    _cmp("a1", lambda x, e: blf.virtual_control(x, e, g, d1), [V3, V3], [r3(), e1])
    _cmp("a1d", lambda x, e, ed: blf.virtual_control_rate(x, e, ed, g, d1), [V3, V3, V3], [r3(), e1, r3()])
    for mode in ("tanh", "sign"):
        _cmp("Fc", lambda *a: blf.blf_force(*a, g, dp, dr, 0.1, mode), [V3] * 8,
             [e1, e2, a1, a1d, r3(), r3(), r3(), r3(5)])


@pytest.mark.parametrize("k", range(3))
def test_bfnn_agrees(k):
    spec = bfnn.make_spec(3, 8, seed=k)
    n = spec.n_features
    z = rng.normal(0, 1, 6)
    W = [rng.normal(0, 0.1, (n, 3)) for _ in range(3)]
    _cmp("h", lambda x: bfnn.features(x, spec), [(6, 1)], [z])
    h = bfnn.features(z, spec)
    _cmp("est", bfnn.estimates, [(n, 3)] * 3 + [(n, 1)], W + [h])
    _cmp("rates", bfnn.weight_rates, [(n, 3)] * 3 + [(n, 1), V3, V3, V3], W + [h, r3(), r3(), r3()])


@pytest.mark.parametrize("k", range(3))
def test_panda_agrees(k):
    q, qd = rng.uniform(-1.5, 1.5, 7), rng.normal(0, 0.5, 7)
    Rd = panda.forward_kinematics(panda.Q_START)[1]
    _cmp("fk", panda.forward_kinematics, [(7, 1)], [q])
    _cmp("J", panda.jacobian, [(7, 1)], [q])
    _cmp("g", panda.gravity_torque, [(7, 1)], [q])
    _cmp("tau", lambda a, b, F: task_torque(a, b, F, Rd, panda.Q_START), [(7, 1), (7, 1), V3],
         [q, qd, r3(10)])
