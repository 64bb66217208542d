"""The controller's tare (controller/tare.py): over sensor.tare_time it holds the probe still and
averages the reading into a zero it takes off every later reading, so a constant bias of the
Panda's estimate is gone from the force the controller uses; without it the bias stays."""
from __future__ import annotations

import numpy as np
import pytest

import cosim

PLANT = "components.plant.parameters."
CTRL = "components.controller.parameters."
#: free space only (the probe meets the skin after 2.5 s), a bias along z alone
FREE = {PLANT + "sensor.force_bias[1]": 0.0, PLANT + "sensor.force_bias[2]": 0.0,
        PLANT + "sensor.force_bias[3]": 0.7}


def _free_space(tare_time: float):
    r = cosim.run("liver-scan-franka", set={**FREE, CTRL + "sensor.tare_time": tare_time},
                  stop_time=1.5, use="block", prediction=False, check=False)
    assert r.status == "ok", r.metrics.get("reason")
    return r.columns


def test_the_tare_takes_a_constant_bias_off_the_reading():
    c = _free_space(0.5)
    after = c["time"] > 0.6
    # the reading the controller uses (along F_d's direction in free space) is the bias less its
    # own average: what is left is the filtered noise's average over the window and the probe's
    # inertia as the approach speeds up (0.4 kg at up to 0.2 m/s^2)
    assert abs(np.mean(c["controller.force.measured_normal"][after])) < 0.05
    still = c["time"] < 0.5
    tip_x = c["plant.probe.position[1]"]
    assert np.ptp(tip_x[still]) < 2e-4           # held still while taring (m)
    assert np.ptp(tip_x) > 5e-3                  # and moving after it


def test_without_the_tare_the_bias_stays_in_the_reading():
    c = _free_space(0.0)
    after = c["time"] > 0.6
    assert np.mean(c["controller.force.measured_normal"][after]) == pytest.approx(0.7, abs=0.05)


def test_a_restored_controller_tares_alike():
    """The tare's sum, count and offset are held state: a controller saved mid-tare and restored
    gives the same torques as one that ran through."""
    from controller.block import ControllerBlock
    from plant.checks import make

    def trace(restore_at=None, tare_time=0.05):
        b = make(ControllerBlock, None, **{"controller.mode": "torque", "sensor.tare_time": tare_time,
                                           "sensor.load_mass": 0.0})
        F = b.vrs("sensor.force[*]")
        out, saved = [], None
        for k in range(100):
            b.set_real(F, [0.1 * np.sin(k), -0.2, 0.3 + 0.01 * k])
            b.do_step(k * 1e-3, 1e-3)
            if k == restore_at:
                saved = b.get_state()
            out.append(b.get_by_name("robot.tau[*]"))
        if saved is not None:
            b.set_state(saved)
            for k in range(restore_at + 1, 100):
                b.set_real(F, [0.1 * np.sin(k), -0.2, 0.3 + 0.01 * k])
                b.do_step(k * 1e-3, 1e-3)
                out[k] = b.get_by_name("robot.tau[*]")
        return np.array(out)

    through = trace()
    assert np.array_equal(through, trace(restore_at=20))
    assert not np.array_equal(through, trace(tare_time=0.0))    # the torques see the tare
