"""The Panda's limits in the plant (reflex and saturate), the controller's actuator limits with
anti-windup, the DS speed bounds, and the master's record of a component's own safety stop."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from cosim.block import BlockError
from cosim.master.safety import component_safety_event
from plant.block import PandaPlant
from plant.checks import make
from plant.robot import DEFAULT_Q_START, gravity_torques, make_robot
from robots.panda import LIMITS

ROOT = Path(__file__).resolve().parents[2]
H = 1e-3
CP = "components.controller.parameters"
G = gravity_torques(make_robot(), DEFAULT_Q_START)
TAU_MAX = np.array(LIMITS["tau_max"])
QD_MAX = np.array(LIMITS["qd_max"])


def _panda(tau, **params):
    return make(PandaPlant, {"robot.tau[*]": list(tau)}, **{"tissue.environment": "none", **params})


def _set_tau(b, tau):
    b.set_real(b.vrs("robot.tau[*]"), list(tau))


# -- plant: reflex -----------------------------------------------------------------------------
def test_reflex_on_a_torque_beyond_the_limit_names_joint_value_and_limit():
    tau = G.copy()
    b = _panda(tau)
    b.do_step(0.0, H)                                   # gravity hold: within the limits
    tau[5] = 13.0                                       # joint 6: 13 N m against 12
    _set_tau(b, tau)
    with pytest.raises(BlockError, match=r"safety: robot\.tau\[6\] = 13 > max 12 at t=0\.001 s; "
                                         r"reflex: joint 6 torque 13 N\.m beyond its limit 12 N\.m"):
        b.do_step(H, H)


def test_reflex_on_the_torque_rate_and_not_on_the_first_torque():
    b = _panda(G)
    b.do_step(0.0, H)              # the first command: its rate is taken from the torque at the start
    tau = G.copy()
    tau[1] += 0.9                  # 900 N m/s: inside 1000
    _set_tau(b, tau)
    b.do_step(H, H)
    tau[1] += 1.1                  # 1100 N m/s
    _set_tau(b, tau)
    with pytest.raises(BlockError, match=r"robot\.tau_rate\[2\] = 1100 > max 1000 .*joint 2 torque rate"):
        b.do_step(2 * H, H)


def test_reflex_on_the_joint_velocity_of_a_falling_arm():
    b = _panda([0.0] * 7)          # nothing commanded at the start: the arm holds itself
    # the torques released within the rate limit (0.9 N m per 1 ms step), then none: the arm falls
    with pytest.raises(BlockError, match=r"robot\.qd\[\d\] = .* joint \d velocity .* rad/s beyond"):
        for k in range(2000):
            _set_tau(b, G * max(0.0, 1.0 - 0.9 * (k + 1) / np.max(np.abs(G))))
            b.do_step(k * H, H)
    qd = np.abs(b.get_by_name("robot.qd[*]"))
    assert np.any(qd > QD_MAX) and np.all(qd < 1.2 * QD_MAX)   # stopped at the first breach


def test_before_the_first_command_the_arm_holds_itself_and_a_release_at_once_is_a_torque_rate_reflex():
    """Nothing commanded at the start: the recorded torque is the gravity hold (the robot holds
    itself before its first command), and dropping it to zero in one cycle is beyond the rate."""
    b = _panda([0.0] * 7)
    assert b.get_by_name("robot.tau_applied[*]") == pytest.approx(list(G), abs=1e-9)
    with pytest.raises(BlockError, match=r"robot\.tau_rate\[\d\] = .* torque rate .* beyond its limit 1000"):
        b.do_step(0.0, H)


@pytest.mark.parametrize("h", [5e-4, 2.5e-4])
def test_the_torque_rate_is_taken_over_the_robots_cycle_at_a_shorter_step(h):
    """At a step shorter than the robot's 1 ms cycle, a command held for 1 ms and then raised by
    0.9 N m (900 N m/s over the cycle) passes, as on the robot, where the same change over one
    co-simulation step would read 1800 or 3600 N m/s; 1.1 N m over the cycle is still a reflex."""
    b = _panda(G)
    n = round(H / h)
    tau = G.copy()
    k = 0
    for rise in (0.9, 0.9):
        tau[1] += rise
        for _ in range(n):
            _set_tau(b, tau)
            b.do_step(k * h, h)
            k += 1
    tau[1] += 1.1
    _set_tau(b, tau)
    with pytest.raises(BlockError, match=r"robot\.tau_rate\[2\] = 1100 > max 1000"):
        b.do_step(k * h, h)


@pytest.mark.parametrize("h", [5e-4, 1e-3, 2e-3])
def test_the_robots_rates_do_not_depend_on_the_step(h):
    """The same torque ramp on joint 2 reads the same torque-rate utilisation and nearly the same
    joint accelerations whatever the co-simulation step."""
    b = _panda(G)
    out = []
    for k in range(round(0.02 / h)):
        tau = G.copy()
        tau[1] += 400.0 * (k + 1) * h            # 400 N m/s
        _set_tau(b, tau)
        b.do_step(k * h, h)
    out = b.get_by_name("limits.tau_rate_utilisation[2]", "limits.qdd_utilisation[2]")
    rate = 400.0 * max(h, H) / H / 1000.0        # the change within one robot cycle, over T
    assert out[0] == pytest.approx(rate, rel=1e-9)
    assert 0.0 < out[1] < 1.0


# -- plant: saturate ---------------------------------------------------------------------------
def test_saturate_clips_torque_and_rate_and_counts_the_time():
    tau = G.copy()
    b = _panda(tau, **{"limits.mode": "saturate"})
    b.do_step(0.0, H)
    assert b.get_by_name("limits.time_saturated", "limits.saturated") == [0.0, 0.0]
    tau[5] = 20.0                  # beyond 12 N m, and 16.9 N m above the last applied torque
    for k in range(1, 21):
        _set_tau(b, tau)
        b.do_step(k * H, H)
        if k == 1:                 # the rate clip first: 1 N m per 1 ms step
            assert b.get_by_name("robot.tau_applied[6]")[0] == pytest.approx(G[5] + 1.0, abs=1e-12)
    applied = b.get_by_name("robot.tau_applied[*]")
    assert applied[5] == 12.0 and applied[:5] == pytest.approx(list(G[:5]), abs=1e-12)
    assert b.get_by_name("limits.tau_utilisation[6]")[0] == pytest.approx(20.0 / 12.0)
    assert b.get_by_name("limits.saturated")[0] == 1.0
    assert b.get_by_name("limits.time_saturated")[0] == pytest.approx(20 * H)
    # back inside: the clip stops, the counted time stays
    _set_tau(b, G)
    for k in range(21, 40):
        b.do_step(k * H, H)
    assert b.get_by_name("limits.saturated")[0] == 0.0
    t_sat = b.get_by_name("limits.time_saturated")[0]
    assert 20 * H < t_sat < 40 * H            # the way back down is rate-clipped too


def test_bad_limits_mode_is_a_one_line_error():
    with pytest.raises(BlockError, match=r"parameter 'limits.mode' must be one of reflex, saturate, got 'clip'"):
        _panda(G, **{"limits.mode": "clip"})


# -- scenario runs: reflex exit 1, saturate reports the time -----------------------------------
#: liver-scan with the controller's limits, smooth switching and speed bounds off: the unbounded
#: line DS from the first step (no tare holding the arm still)
UNLIMITED = [f"{CP}.limits.torque_scale=0", f"{CP}.limits.rate_scale=0", f"{CP}.ds.accel_max=0",
             f"{CP}.ds.approach_speed=0", f"{CP}.ds.speed_max=0", f"{CP}.ds.scan_speed=0"]
NO_TARE = [f"{CP}.sensor.tare_time=0"]


def _cosim(*args):
    return subprocess.run([sys.executable, "-m", "cosim.cli", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)


def test_a_scenario_beyond_the_torque_limit_fails_with_the_reflex(tmp_path):
    out = tmp_path / "run"
    sets = [a for s in NO_TARE + UNLIMITED[:5] for a in ("--set", s)]
    p = _cosim("run", "liver-scan", "--stop-time", "0.5", "-q", "--no-criteria", "--out", str(out), *sets)
    assert p.returncode == 1, p.stdout + p.stderr
    text = p.stdout + p.stderr
    assert "reflex: joint" in text and "Traceback" not in text
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "failed"
    [ev] = m["safety_events"]
    assert ev["action"] == "reflex" and ev["signal"].startswith("plant.robot.tau")
    j = int(ev["signal"].split("[")[1].rstrip("]"))
    assert f"joint {j} torque" in text
    assert abs(ev["value"]) > abs(ev["bound"])
    assert (out / "results.parquet").is_file()          # results so far are written


def test_the_same_scenario_in_saturate_mode_runs_and_reports_the_time(tmp_path):
    out = tmp_path / "run"
    sets = [a for s in NO_TARE + UNLIMITED[:3] + ["components.plant.parameters.limits.mode=saturate"]
            for a in ("--set", s)]
    p = _cosim("run", "liver-scan", "--stop-time", "0.3", "-q", "--no-criteria", "--out", str(out), *sets)
    assert p.returncode == 0, p.stdout + p.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "ok" and m["safety_events"] == []
    tab = pq.read_table(out / "results.parquet")
    sat = tab.column("plant.limits.saturated").to_numpy()
    assert m["limits_time_saturated_s"] == pytest.approx(sat.sum() * H, abs=1e-9)
    assert m["limits_time_saturated_s"] > 0.0
    applied = np.column_stack([tab.column(f"plant.robot.tau_applied[{j}]").to_numpy() for j in range(1, 8)])
    assert np.all(np.abs(applied) <= TAU_MAX + 1e-12)
    assert np.max(np.abs(np.diff(applied[1:], axis=0)) / H) <= 1000.0 * (1 + 1e-9)


def test_utilisation_matches_the_recorded_columns(tmp_path):
    out = tmp_path / "run"
    p = _cosim("run", "liver-scan", "--stop-time", "3.0", "-q", "--no-criteria", "--out", str(out))
    assert p.returncode == 0, p.stdout + p.stderr
    m = json.loads((out / "metrics.json").read_text())
    tab = pq.read_table(out / "results.parquet")
    c = {n: tab.column(n).to_numpy() for n in tab.column_names}
    tau = np.column_stack([c[f"controller.robot.tau[{j}]"] for j in range(1, 8)])
    qd = np.column_stack([c[f"plant.robot.qd[{j}]"] for j in range(1, 8)])
    ut = np.column_stack([c[f"plant.limits.tau_utilisation[{j}]"] for j in range(1, 8)])
    uv = np.column_stack([c[f"plant.limits.qd_utilisation[{j}]"] for j in range(1, 8)])
    # row k: the torque the controller holds over the step ending at t_k, which the plant applied
    # (row 0 is the plant's initial input, before the controller's first output)
    assert np.allclose(ut[1:], np.abs(tau[1:]) / TAU_MAX, rtol=1e-12, atol=1e-15)
    assert np.allclose(uv, np.abs(qd) / QD_MAX, rtol=1e-12, atol=1e-15)
    assert m["joint_torque_utilisation_max"] == pytest.approx(list(ut.max(axis=0)), rel=1e-12)
    assert m["joint_velocity_utilisation_max"] == pytest.approx(list(uv.max(axis=0)), rel=1e-12)
    assert max(m["joint_torque_utilisation_max"]) <= 0.8
    assert max(m["joint_velocity_utilisation_max"]) <= 0.8
    assert m["limits_time_saturated_s"] == 0.0           # reflex mode: nothing clipped in the plant


# -- controller: actuator limits and anti-windup -----------------------------------------------
def test_actuator_limits_clip_torque_and_rate_on_both_backends():
    import casadi as ca

    from controller.torque_loop import actuator_limits

    P = {"limits.torque_scale": 0.5, "limits.rate_scale": 1.0}
    prev = np.zeros(7)
    tau = np.array([100.0, -0.5, 0.0, 0.0, 0.0, 0.2, -30.0])
    out, clip = actuator_limits(tau, prev, P, 1e-3)       # rate: +-1 N m per 1 ms
    assert np.allclose(out, [1.0, -0.5, 0.0, 0.0, 0.0, 0.2, -1.0]) and clip == pytest.approx(99.0)
    prev = np.array([43.0, 0, 0, 0, 0, 0, -5.9])
    out, clip = actuator_limits(tau, prev, P, 1e-3)       # torque: +-43.5 / +-6 N m
    assert out[0] == 43.5 and out[6] == -6.0
    x, p = ca.SX.sym("x", 7), ca.SX.sym("p", 7)
    f = ca.Function("f", [x, p], list(actuator_limits(x, p, P, 1e-3)))
    o2, c2 = f(tau, prev)
    assert np.allclose(np.array(o2).ravel(), out) and float(c2) == pytest.approx(clip)
    off = {"limits.torque_scale": 0.0, "limits.rate_scale": 0.0}
    out, clip = actuator_limits(tau, np.zeros(7), off, 1e-3)
    assert np.array_equal(out, tau) and clip == 0.0


def test_bfnn_weights_freeze_while_a_limit_clips():
    from controller.block import ControllerBlock

    def run(**p):
        b = ControllerBlock(**{"controller.mode": "torque", "controller.rate": 1000.0, **p})
        b.setup_experiment(0.0)
        b.enter_initialization_mode()
        b.set_real(b.vrs("probe.position[*]"), [0.45, 0.05, 0.30])
        b.exit_initialization_mode()
        for k in range(20):
            b.set_real(b.vrs("probe.velocity[*]"), [0.05 * k, 0, 0])   # far off the reference: big F_c
            b.do_step(k * 1e-3, 1e-3)
        return b

    clipped = run(**{"limits.torque_scale": 0.05})
    assert clipped.get_by_name("limits.clip")[0] > 1.0
    assert np.all(clipped.get_internal_state()["W_G"] == 0.0)          # conditional integration: held
    free = run(**{"limits.torque_scale": 0.0, "limits.rate_scale": 0.0})
    assert free.get_by_name("limits.clip")[0] == 0.0
    assert np.any(free.get_internal_state()["W_G"] != 0.0)             # the same inputs, learning


# -- planner: speed bounds ---------------------------------------------------------------------
def test_speed_limit_law_bounds_the_norm_and_keeps_the_direction():
    from controller import laws

    v = np.array([0.3, 0.0, -0.4])
    assert np.allclose(laws.speed_limit(v, 0.05), v / 0.5 * 0.05)
    assert np.array_equal(laws.speed_limit(v, 1.0), v)
    assert np.array_equal(laws.speed_limit(np.zeros(3), 0.05), np.zeros(3))


def test_planner_bounds_nominal_and_output_speed():
    from controller import laws

    f = [1.0, 0.0, -1.0]                        # |f| = 1.41 m/s, the unbounded line DS at the start
    out = laws.planner_step(f, [0, 0, 0], [0, 0, 0], np.zeros((3, 3)), 0.0, 0.1, 0.5, 0.01,
                            speed_max=0.04)
    assert np.linalg.norm(out[0]) == pytest.approx(0.04)
    out = laws.planner_step(f, [0, 0, 8.0], [0, 0, 5.0], np.zeros((3, 3)), 0.0, 0.1, 0.5, 0.01,
                            output_speed_max=0.05)
    assert np.linalg.norm(out[0]) == pytest.approx(0.05)
    out = laws.planner_step(f, [0, 0, 0], [0, 0, 0], np.zeros((3, 3)), 0.0, 0.1, 0.5, 0.01)
    assert np.linalg.norm(out[0]) == pytest.approx(np.sqrt(2.0))      # no bound: unchanged


# -- master: a component's own safety stop -----------------------------------------------------
def test_component_safety_event_is_parsed_from_the_reason():
    ev = component_safety_event("plant", "BlockError: PlantPanda: safety: robot.tau[6] = 13 > max 12 "
                                         "at t=0.001 s; reflex: joint 6 torque ...")
    assert ev == dict(time_s=0.001, signal="plant.robot.tau[6]", value=13.0, limit="max", bound=12.0,
                      action="reflex")
    assert component_safety_event("plant", "BlockError: input 'robot.tau[1]' must be finite") is None


def test_the_reflex_through_the_plant_fmu_is_a_failed_run_not_bad_input(tmp_path):
    """The FMU plant's reflex on its very first step: exit 1 with the safety event (a BlockError
    on the first step is otherwise read as a bad parameter, exit 2)."""
    p = _cosim("build", "PlantPanda", "--out", str(tmp_path / "fmus"))
    assert p.returncode == 0, p.stderr
    out = tmp_path / "run"
    sets = [a for s in NO_TARE + UNLIMITED[:2] + [f"{CP}.ds.approach_speed=0", f"{CP}.ds.speed_max=0",
                                        "components.plant.use=fmu",
                                        f"components.plant.fmu={tmp_path / 'fmus' / 'PlantPanda.fmu'}"]
            for a in ("--set", s)]
    p = _cosim("run", "liver-scan", "--stop-time", "0.1", "-q", "--no-criteria", "--out", str(out), *sets)
    assert p.returncode == 1, p.stdout + p.stderr
    [ev] = json.loads((out / "metrics.json").read_text())["safety_events"]
    assert ev["action"] == "reflex" and ev["signal"].startswith("plant.robot.tau")


def test_a_bad_limits_mode_in_a_scenario_is_bad_input(tmp_path):
    p = _cosim("run", "liver-scan", "--stop-time", "0.01", "-q", "--no-criteria", "--out", str(tmp_path / "run"),
               "--set", "components.plant.parameters.limits.mode=clip")
    assert p.returncode == 2, p.stdout + p.stderr
    assert "limits.mode" in p.stderr and "Traceback" not in p.stderr


def test_the_compiled_rates_law_records_what_the_float_law_records():
    """RobotRates with the compiled rate_utilisations gives bit for bit the float law's
    utilisations and history over steps shorter and longer than the robot's cycle, and the
    compiled law itself moves with its inputs (a faster joint reads a higher utilisation)."""
    from plant.limits import RobotRates, rates_law

    law = rates_law()
    if law is None:
        pytest.skip("no C compiler: the float law is the only one")
    rng = np.random.default_rng(3)
    for h in (0.25e-3, 1e-3, 2e-3):
        a, b = RobotRates(), RobotRates(law=law)
        z3 = (0.0, 0.0, 0.0)
        for r in (a, b):
            r.start(0.0, (0.0,) * 7, (1.0,) * 7, z3, z3)
        for k in range(1, 40):
            q, qd, tau = (tuple(rng.normal(size=7).tolist()) for _ in range(3))
            v, w = tuple(rng.normal(size=3).tolist()), tuple(rng.normal(size=3).tolist())
            assert a.record(k * h, q, qd, tau, v, w) == b.record(k * h, q, qd, tau, v, w)
            assert a.get_state() == b.get_state()
    y = law((0.0,) * 7, (1.0,) + (0.0,) * 6, (0.0,) * 7, z3, z3, *([(0.0,) * 7] * 2), z3, z3, (0.0,) * 7,
            z3, z3, 1e-3, 1e-3)
    y2 = law((0.0,) * 7, (2.0,) + (0.0,) * 6, (0.0,) * 7, z3, z3, *([(0.0,) * 7] * 2), z3, z3, (0.0,) * 7,
             z3, z3, 1e-3, 1e-3)
    assert y2[7] == 2.0 * y[7] > 0.0 and y[0] == y2[0]   # joint 1's acceleration, not its position
    assert y2[34] == 2000.0 and y[34] == 1000.0          # qdd of joint 1 (rad/s^2) carried out
