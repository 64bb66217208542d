"""ControllerBlock: ports, parameters, the sampled grid, state snapshots, schedule, closed loops."""
import math

import numpy as np
import pytest

from cosim.block import BlockError
from controller.block import ControllerBlock


def make(**params):
    b = ControllerBlock(**params)
    b.setup_experiment(0.0)
    b.enter_initialization_mode()
    return b


def start(b, pos=(0.3, 0.0, 0.25)):
    b.set_real(b.vrs("probe.position[*]"), pos)
    b.exit_initialization_mode()
    return b


def test_ports_follow_the_interface_contract():
    b = ControllerBlock()
    names = {v.name: v for v in b.variables}
    for n in ("sensor.force[3]", "probe.position[3]", "probe.velocity[3]", "robot.q[7]", "robot.qd[7]"):
        assert names[n].causality == "input"
    for n in ("probe.position_cmd[3]", "probe.velocity_cmd[3]", "robot.tau[7]", "force.desired[3]",
              "force.desired_normal", "force.measured_normal", "force.error_normal", "ds.xi_a[3]",
              "ds.xi_a_dot[3]", "blf.e1[3]", "blf.margin", "po.power", "po.energy", "po.port_power",
              "tank.energy"):
        assert names[n].causality == "output"
    assert all(v.depends_on == () for v in b.variables if v.causality == "output")
    assert names["blf.gamma[1]"].start == 0.05 and names["blf.delta_r[3]"].start == 75.0
    assert names["adapt.K_r"].unit == "m/(N.s)"
    assert all(v.unit for v in b.variables if v.type == "Real")


def test_wrong_shape_and_negative_gains_name_the_parameter():
    with pytest.raises(BlockError, match=r"blf\.gamma"):
        ControllerBlock(**{"blf.gamma": [0.05, 0.05]})
    with pytest.raises(BlockError, match=r"blf\.delta1"):
        ControllerBlock(**{"blf.delta1": [[23, 23, 25]]})
    with pytest.raises(BlockError, match=r"adapt\.K_r"):
        ControllerBlock(**{"adapt.K_r": [0.1, 0.2]})
    with pytest.raises(BlockError, match=r"no_such\.gain"):
        ControllerBlock(**{"no_such.gain": 1.0})
    for name, val, pat in [("blf.delta_r", [50, -1, 75], r"blf\.delta_r\[2\]: must be >= 0, got -1\.0$"),
                           ("adapt.K_r", -0.1, r"adapt\.K_r"), ("adapt.K_u", -1.0, r"adapt\.K_u"),
                           ("blf.gamma", [0.05, 0.0, 0.05], r"blf\.gamma\[2\]"),
                           ("bfnn.beta_G", -5.0, r"bfnn\.beta_G"), ("controller.rate", 0.0, r"controller\.rate"),
                           ("force.setpoints", "5,x", r"force\.setpoints"), ("ds.kind", "nope", r"ds\.kind"),
                           ("controller.mode", "fast", r"controller\.mode"), ("adapt.mode", "x", r"adapt\.mode")]:
        b = make(**{name: val})
        with pytest.raises(BlockError, match=pat):
            b.exit_initialization_mode()


def test_counted_sample_grid_and_zero_order_hold():
    b = start(make(**{"controller.rate": 100.0, "ds.goal": [0.5, 0.0, 0.25]}))
    xs = []
    for k in range(100):
        b.do_step(k * 1e-3, 1e-3)
        xs.append(b.get_by_name("ds.xi_a[1]")[0])
    xs = np.array(xs)
    changes = np.nonzero(np.diff(xs))[0] + 1
    assert list(changes) == list(range(10, 100, 10))  # a new sample every 10th step
    assert b.get_internal_state()["k"] == 10
    # the first sample initialises the reference at the measured pose
    assert xs[0] == 0.3


def test_state_is_a_snapshot_and_restores_exactly():
    # actuator limits off: the made-up inputs saturate the torques, and the anti-windup would hold
    # the weights this test watches change
    b = start(make(**{"controller.mode": "torque", "controller.rate": 1000.0,
                      "limits.torque_scale": 0.0, "limits.rate_scale": 0.0}))
    f = [0.0, 0.0, 2.0]
    b.set_real(b.vrs("sensor.force[*]"), f)
    for k in range(20):
        b.do_step(k * 1e-3, 1e-3)
    s = b.get_state()
    W = s[2]["W_G"].copy()
    outs = []
    for rep in range(2):
        b.set_state(s)
        for k in range(20, 40):
            b.set_real(b.vrs("probe.velocity[*]"), [0.01 * k, 0, 0])
            b.do_step(k * 1e-3, 1e-3)
        outs.append(b.get_by_name("robot.tau[*]", "po.energy", "blf.force[*]"))
    assert outs[0] == outs[1]
    assert np.array_equal(s[2]["W_G"], W)  # the snapshot was not modified by stepping
    assert not np.array_equal(b.get_internal_state()["W_G"], W)


def test_force_schedule_contact_detection_and_free_space():
    b = start(make(**{"force.setpoints": "5,9,13,17", "force.setpoint_period": 1.0,
                      "controller.rate": 100.0, "force.contact_threshold": 1.0}))
    fd = []
    for k in range(500):
        t = k * 0.01
        F = [0, 0, 0.5] if t < 0.5 else [0, 0, 6.0]  # contact from t = 0.5 s
        b.set_real(b.vrs("sensor.force[*]"), F)
        b.do_step(t, 0.01)
        fd.append(b.get_by_name("force.desired_normal", "force.contact")) 
    fd = np.array(fd)
    t = np.arange(500) * 0.01
    assert np.all(fd[t < 0.5, 0] == 0.0) and np.all(fd[t < 0.5, 1] == 0.0)
    for t0, v in [(0.5, 5), (1.5, 9), (2.5, 13), (3.5, 17), (4.9, 17)]:
        assert fd[int(round(t0 / 0.01)) + 1, 0] == v
    assert b.get_by_name("force.desired[3]")[0] == 17.0  # measured direction (+z)


def _ideal_loop(T=12.0, h=2e-3, k_env=850.0, surface=0.2, **params):
    p = {"ds.goal": [0.6, 0.0, 0.0], "adapt.mask": [1, 0, 1], "controller.rate": 1.0 / h,
         "force.setpoints": "5,9,13", "force.setpoint_period": 4.0}
    p.update(params)
    b = start(make(**p))
    xi = np.array([0.3, 0.0, 0.25])
    rows = []
    for k in range(int(T / h)):
        F = np.array([0.0, 0.0, k_env * max(0.0, surface - xi[2])])
        b.set_real(b.vrs("sensor.force[*]"), F)
        b.set_real(b.vrs("probe.position[*]"), xi)
        b.do_step(k * h, h)
        xi = np.array(b.get_by_name("probe.position_cmd[*]")) + h * np.array(b.get_by_name("probe.velocity_cmd[*]"))
        rows.append(b.get_by_name("force.error_normal", "po.energy", "po.port_energy", "force.contact",
                                  "ds.lambda_norm"))
    return np.array(rows)


@pytest.mark.parametrize("mode", ["rebase", "accumulate"])
def test_ideal_mode_tracks_the_force_schedule(mode):
    r = _ideal_loop(**{"adapt.mode": mode})
    t = np.arange(len(r)) * 2e-3
    assert r[-1, 3] == 1.0
    for t1 in (3.5, 7.5, 11.5):  # 0.5 s before each setpoint change
        w = (t > t1) & (t < t1 + 0.5)
        assert np.max(np.abs(r[w, 0])) < 0.1
    assert np.max(r[:, 1]) < 1.0  # PO energy stays bounded (J)
    assert np.max(r[:, 4]) < 20.0  # Lambda_P bounded


def test_tank_option_bounds_observed_energy():
    r = _ideal_loop(T=4.0, **{"tank.enabled": True, "tank.energy_init": 0.05, "tank.energy_max": 0.1,
                              "tank.energy_low": 0.02})
    assert np.max(r[:, 1]) <= 0.05 + 1e-9


def test_torque_mode_outputs_gravity_compensation_at_rest():
    b = start(make(**{"controller.mode": "torque"}), pos=(0.45, 0.05, 0.30))
    from robots import panda
    q = np.array(b.get_by_name("robot.q[*]"))
    # the arm with the load it is told about (robot.load_mass, robot.load_com: the default probe)
    held = panda.gravity_torque(q, panda.with_load(0.4, 0.1))
    assert np.allclose(b.get_by_name("robot.tau[*]"), held)
    assert not np.allclose(held, panda.gravity_torque(q))
    b.do_step(0.0, 1e-3)
    tau = np.array(b.get_by_name("robot.tau[*]"))
    assert np.all(np.isfinite(tau))
    assert b.get_by_name("blf.margin")[0] == pytest.approx(0.05)  # reference starts at the measured pose


#: the reading's corrections: the load's weight below the sensor and a tare over the first 30 ms
CORRECTED = {"sensor.load_mass": 0.4, "sensor.tare_time": 0.03}


def _output_rows(mode, compiled, **params):
    b = start(make(**{"controller.mode": mode, "controller.rate": 1000.0, "controller.compiled": compiled,
                      "tank.enabled": True, "force.setpoints": "3", **params}), pos=(0.45, 0.05, 0.30))
    rows = []
    for k in range(150):
        b.set_real(b.vrs("sensor.force[*]"), [0.2, 0.0, 0.03 * k])
        b.set_real(b.vrs("probe.velocity[*]"), [0.01 * math.sin(k / 10), 0.0, -0.002 * k])
        b.set_real(b.vrs("probe.position[*]"), [0.45, 0.05, 0.30 - 1e-5 * k * k])
        b.do_step(k * 1e-3, 1e-3)
        rows.append([b.values[i] for i, v in enumerate(b.variables) if v.causality == "output"])
    return np.array(rows)


@pytest.mark.parametrize("mode, corrections", [("ideal", {}), ("torque", {}), ("torque", CORRECTED)])
def test_compiled_and_numpy_paths_agree(mode, corrections):
    compiled = _output_rows(mode, True, **corrections)
    assert np.allclose(compiled, _output_rows(mode, False, **corrections), rtol=1e-9, atol=1e-9)
    if corrections:    # and the corrections acted on the compiled path: without them it differs
        assert not np.allclose(compiled, _output_rows(mode, True), rtol=1e-6, atol=1e-6)


def test_limit_cycle_reaches_contact_through_sub_threshold_force():
    """Case-2 geometry: a light (< threshold) contact must not stop the probe before contact is
    detected (no virtual wall from K_r F_e with F_d = 0)."""
    b = start(make(**{"ds.kind": "limit_cycle", "ds.K_a": 4.0, "ds.r0": 0.25, "ds.theta_dot": 0.5,
                      "adapt.K_r": 0.2, "adapt.K_u": 0.02, "force.setpoints": "5",
                      "adapt.mask": [1, 1, 0], "controller.rate": 100.0}), pos=(0.4, 0.0, 0.0))
    xi, h = np.array([0.4, 0.0, 0.0]), 0.01
    for i in range(500):
        r = math.hypot(xi[0], xi[1])
        F = np.array([xi[0] / r, xi[1] / r, 0.0]) * 850.0 * max(0.0, 0.27 - r)
        b.set_real(b.vrs("sensor.force[*]"), F)
        b.set_real(b.vrs("probe.position[*]"), xi)
        b.do_step(i * h, h)
        xi = np.array(b.get_by_name("probe.position_cmd[*]")) + h * np.array(b.get_by_name("probe.velocity_cmd[*]"))
    assert b.get_by_name("force.contact")[0] == 1.0
    assert abs(b.get_by_name("force.error_normal")[0]) < 0.05


def test_torque_mode_runs_the_inner_loop_faster_than_the_planner():
    b = start(make(**{"controller.mode": "torque", "controller.rate": 100.0,
                      "controller.inner_rate": 1000.0}), pos=(0.45, 0.05, 0.30))
    xa, tau = [], []
    for k in range(50):
        b.set_real(b.vrs("probe.velocity[*]"), [0.0, 0.0, -0.01 * k])
        b.do_step(k * 1e-3, 1e-3)
        xa.append(b.get_by_name("ds.xi_a[3]")[0])
        tau.append(b.get_by_name("robot.tau[2]")[0])
    assert list(np.nonzero(np.diff(xa))[0] + 1) == [10, 20, 30, 40]
    assert np.count_nonzero(np.diff(tau)) == 49
    st = b.get_internal_state()
    assert (st["k"], st["kp"]) == (50, 5)
    with pytest.raises(BlockError, match=r"controller\.inner_rate"):
        make(**{"controller.mode": "torque", "controller.rate": 100.0,
                "controller.inner_rate": 250.0}).exit_initialization_mode()
