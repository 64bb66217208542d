"""The Panda plant's compiled step kernel evaluates the same laws as the plant's Python."""
from __future__ import annotations

import math
from operator import add

import numpy as np
import pytest

from plant.contact_laws import HUNT_CROSSLEY
from plant.kinematics import PandaKinematics
from plant.limits import QD_MAX
from plant.robot import DEFAULT_PROBE_LENGTH, DEFAULT_Q_START
from plant.step_kernel import LAYOUT, PandaStepKernel
from plant.tissue import TissueParams, contact, contact_powers, stored_energy
from robots.panda import flange_angular_velocity, kinetic_energy

KIN = PandaKinematics(0.0, DEFAULT_PROBE_LENGTH)
HH = 5e-4
H = 1e-3
#: the last outputs' tip velocity (m/s), contact force (N), port energy (J), the contact's
#: friction, damping, field and breathing powers (W) and energies (J)
PREVIOUS = (0.01, -0.02, 0.03, 1.5, -0.5, 4.0, 0.125, 0.2, 0.01, -0.03, 0.02, 0.05, 0.002, 0.001,
            0.004)
#: the breathing skin's displacement (m) and rate (m/s) at the step's end and the coming mid-step
SURFACE, SURFACE_MID = (0.003, 0.01), (0.00305, 0.0099)
#: an F/T sensor step with noise, drift and a filter state (FTSensor.step_inputs)
SENSOR_IN = ([0.01, 0.0, -0.02, 0.0, 0.001, 0.0], [1.0, 2.0, 3.0, 0.1, 0.2, 0.3],
             [0.3, -1.2, 0.5, 2.0, -0.7, 0.1, 1.1, -0.4, 0.9, -2.2, 0.05, 0.6],
             0.02 * math.sqrt(H), (0.05, 0.03), 1.0 - math.exp(-2.0 * math.pi * 4.0 * H), 0.0)
SENSOR = (True, True)


def _call(k, q, qd):
    return k(q, qd, HH, PREVIOUS, H, *SENSOR_IN, surface=SURFACE, surface_mid=SURFACE_MID)


def _tip(q):
    return KIN(q, [0.0] * 7)[0]


def _tissues():
    """Built-in environments with the start pose's tip 5 mm inside the tissue."""
    px, py, pz = _tip(DEFAULT_Q_START)
    return {
        "flat": TissueParams(environment="flat", surface_height=pz + 0.005, friction=0.3),
        "abdomen": TissueParams(environment="abdomen", abdomen_center=(px + 0.02, 0.0, pz - 0.245)),
        "abdomen breathing": TissueParams(environment="abdomen", abdomen_center=(px + 0.02, 0.0, pz - 0.245),
                                          breathing_amplitude=0.008),
        "irregular": TissueParams(environment="irregular", object_center=(px - 0.26, py),
                                  law_parameters=HUNT_CROSSLEY.values(exponent=1.0, damping=0.0),
                                  stiffness=850.0),
        "force_field": TissueParams(environment="force_field", field_center=(px, py + 0.1),
                                    field_radius=0.15),
        "none": TissueParams(environment="none"),
    }


def _close(a, b):
    np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-13)


def _states(n=40, seed=3):
    rng = np.random.default_rng(seed)
    q0 = np.asarray(DEFAULT_Q_START)
    return [(q0 + rng.normal(0.0, 0.01, 7), rng.normal(0.0, 0.3, 7)) for _ in range(n)]


@pytest.mark.parametrize("env", sorted(_tissues()))
def test_compiled_kernel_matches_the_laws_on_floats(env):
    tp = _tissues()[env]
    k = PandaStepKernel(tp, KIN, 0.0, DEFAULT_PROBE_LENGTH, SENSOR)
    assert k.compiled
    contacts = 0
    for q, qd in _states():
        y_c = np.array(_call(k, q, qd))
        load_c = k.contact_load(q, qd, HH, SURFACE_MID)
        k.compiled = False
        y_p = np.array(_call(k, q, qd))
        load_p = k.contact_load(q, qd, HH, SURFACE_MID)
        k.compiled = True
        _close(load_c, y_c[LAYOUT["contact_torque"]])
        _close(load_p, y_p[LAYOUT["contact_torque"]])
        # the last bits may differ: C's hypot against CPython's math.hypot (abdomen, disc-shaped
        # environments), and CasADi forms the flange-to-tip lever from the kinematic chain, where
        # the floats subtract the two rounded positions
        field = [LAYOUT["contact_energies"].start + 2, LAYOUT["contact_powers"].start + 2]
        rest = np.setdiff1d(np.arange(len(y_c)), field)
        _close(y_c[rest], y_p[rest])
        # the field's power is a difference quotient over the look-ahead: the last bits of the
        # penetration above, divided by the look-ahead, show in its 12th digit
        np.testing.assert_allclose(y_c[field], y_p[field], rtol=1e-8, atol=1e-11)
        contacts += y_c[LAYOUT["tip_contact"]][13] > 0.0
    if env != "none":
        assert contacts >= 5                 # the contact laws were exercised


def test_kernel_outputs_are_the_plant_laws():
    from plant.sensor import update

    tp = _tissues()["abdomen"]
    k = PandaStepKernel(tp, KIN, 0.0, DEFAULT_PROBE_LENGTH, SENSOR)
    q, qd = _states(1)[0]
    y = _call(k, q, qd)
    p, v, pf, pm, vm, J = KIN(q, qd, HH)
    f, fn, nrm, pen, stiff = contact(p, v, tp)
    assert pen > 0.0
    np.testing.assert_allclose(y[0:14], [*p, *v, *f, fn, *nrm, pen], rtol=1e-13)
    r = np.subtract(p, pf)
    wrench = [*f, *np.cross(r, f)]
    np.testing.assert_allclose(y[LAYOUT["wrench"]], wrench, rtol=1e-12, atol=1e-12)
    offset, meas = update(wrench, *SENSOR_IN, *SENSOR)
    np.testing.assert_allclose(y[LAYOUT["sensor"]], meas, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(y[LAYOUT["sensor_offset"]], offset, rtol=1e-15)
    pv = PREVIOUS
    energy = pv[6] + 0.5 * H * (np.dot(pv[0:3], pv[3:6]) + np.dot(v, f))
    np.testing.assert_allclose(y[LAYOUT["stiffness_energy"]],
                               [stiff, energy, stored_energy(pen, stiff, tp)], rtol=1e-13)
    np.testing.assert_allclose(y[LAYOUT["qd_utilisation"]], np.abs(qd) / QD_MAX, rtol=1e-15)
    fm = contact(pm, vm, tp)[0]
    np.testing.assert_allclose(y[LAYOUT["contact_torque"]], np.reshape(J, (3, 7)).T @ fm,
                               rtol=1e-12, atol=1e-12)
    assert y[LAYOUT["q"]] == list(q) and y[LAYOUT["qd"]] == list(qd)
    # the arm's kinetic energy and the flange's angular velocity, from robots.panda
    np.testing.assert_allclose(y[LAYOUT["energies"]][0], kinetic_energy(q, qd), rtol=1e-13)
    np.testing.assert_allclose(y[LAYOUT["flange_omega"]], flange_angular_velocity(q, qd), rtol=1e-13,
                               atol=1e-15)
    # the contact's powers from their own terms and their trapezoids over the step
    powers = contact_powers(p, v, f, fn, nrm, pen, stiff, tp)
    np.testing.assert_allclose(y[LAYOUT["contact_powers"]], powers, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(y[LAYOUT["contact_energies"]],
                               [pv[11 + i] + 0.5 * H * (pv[7 + i] + powers[i]) for i in range(4)],
                               rtol=1e-12)
    assert powers[1] != 0.0                           # the damping acts in this state
    # at initialisation (h = 0) no energy is added
    y0 = k(q, qd, HH, PREVIOUS, 0.0, *SENSOR_IN)
    assert y0[LAYOUT["stiffness_energy"]][1] == pv[6] and y0[LAYOUT["contact_energies"]] == list(pv[11:15])


def test_a_user_geometry_runs_the_same_laws_in_python():
    flat = _tissues()["flat"]

    def user_flat(p, tp):
        return p[2] - flat.surface_height, (0.0, 0.0, 1.0), tp.stiffness

    user = TissueParams(environment="mine:flat", user_geometry=user_flat,
                        surface_height=flat.surface_height, friction=0.3)
    ku = PandaStepKernel(user, KIN, 0.0, DEFAULT_PROBE_LENGTH, SENSOR)
    kb = PandaStepKernel(flat, KIN, 0.0, DEFAULT_PROBE_LENGTH, SENSOR)
    assert not ku.compiled and kb.compiled
    for q, qd in _states(10):
        _close(_call(ku, q, qd), _call(kb, q, qd))
        _close(ku.contact_load(q, qd, HH), kb.contact_load(q, qd, HH))


def test_no_contact_gives_exact_zeros():
    below = TissueParams(environment="flat", surface_height=_tip(DEFAULT_Q_START)[2] - 0.05)
    k = PandaStepKernel(below, KIN, 0.0, DEFAULT_PROBE_LENGTH)
    y = k(np.asarray(DEFAULT_Q_START), np.full(7, -0.1), HH, PREVIOUS, H,
          *SENSOR_IN[0:2], [0.0] * 12, 0.0, (0.0, 0.0), 1.0, 1.0)
    assert y[13] == 0.0 and y[9] == 0.0
    for x in (*y[6:9], *y[LAYOUT["wrench"]], *y[LAYOUT["contact_torque"]], *y[LAYOUT["sensor"]]):
        assert x == 0.0 and math.copysign(1.0, x) == 1.0


def test_the_breach_flag_is_the_guards_verdict():
    """The kernel's state_breach says 1 exactly when the limit guard reports a breach: states
    scattered across the joint, velocity and Cartesian-speed limits."""
    from robots.panda import LIMITS
    from plant.limits import LimitGuard, state_breached

    k = PandaStepKernel(_tissues()["none"], KIN, 0.0, DEFAULT_PROBE_LENGTH)
    rng = np.random.default_rng(7)
    lo, hi = np.asarray(LIMITS["q_min"]), np.asarray(LIMITS["q_max"])
    flags = []
    for _ in range(300):
        q = np.asarray(DEFAULT_Q_START) + rng.normal(0.0, 0.02, 7)
        j = rng.integers(7)
        q[j] = rng.choice([lo[j], hi[j]]) + rng.normal(0.0, 0.01)     # near a joint's bound
        qd = rng.normal(0.0, 0.5, 7) * rng.choice([0.1, 1.0, 4.0])    # at times beyond qd_max or the tip speed
        y = _call(k, q, qd)
        g = LimitGuard("saturate")
        g.state(q.tolist(), qd.tolist(), y[3:6], 0.0, 1e-3)
        breached = g.time_beyond > 0.0
        assert y[LAYOUT["state_breach"]][0] == float(breached)
        assert state_breached(q.tolist(), qd.tolist(), y[3:6]) == float(breached)
        flags.append(breached)
    assert 30 < sum(flags) < 270          # both verdicts occur


@pytest.mark.parametrize("saturate", [False, True])
def test_the_compiled_torque_limits_are_the_law_on_floats(saturate):
    """Commanded torques around the torque and torque-rate limits: the compiled law gives the
    float law's applied torques, utilisations and verdict, bit for bit, and both verdicts occur."""
    from plant.limits import TAU_MAX, torque_limits
    from plant.step_kernel import torque_law

    law = torque_law(saturate)
    assert law is not None
    rng = np.random.default_rng(11)
    acted = []
    for _ in range(300):
        prev = rng.uniform(-1.0, 1.0, 7) * np.asarray(TAU_MAX)
        tau = prev + rng.normal(0.0, 1.0, 7) * rng.choice([0.1, 1.0, 3.0])
        if rng.random() < 0.2:
            tau[rng.integers(7)] = rng.choice([-1.0, 1.0]) * (TAU_MAX[0] + rng.normal(0.0, 1.0))
        applied, util, a = torque_limits(tuple(tau), tuple(prev), 1e-3, saturate)
        load = tuple(rng.normal(0.0, 2.0, 7))
        assert law(tuple(tau), tuple(prev), 1e-3, load) == [*applied, *util, a,
                                                             *map(add, applied, load)]
        acted.append(a)
    assert 20 < sum(acted) < 280


def test_the_scalar_laws_take_any_penetration():
    """Both values of a select are computed, so the laws must not fail (nor go complex) where the
    other branch is taken: a negative penetration gives zero force and energy."""
    from plant.contact_laws import hunt_crossley, hunt_crossley_potential

    for d in (-0.02, -0.0, 0.0):
        assert hunt_crossley(d, 0.3, 6000.0, 1.5, 5.0) == 0.0
        assert hunt_crossley_potential(d, 6000.0, 1.5) == 0.0
        for env in ("abdomen", "force_field"):
            assert stored_energy(d, 6000.0, TissueParams(environment=env)) == 0.0
    assert hunt_crossley(0.01, 0.0, 6000.0, 1.5, 5.0) == 6000.0 * 0.01 ** 1.5
