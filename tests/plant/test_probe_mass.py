"""The probe's mass: a rigid body on the flange whose weight and inertia the F/T sensor between
them measures, and the controller's compensation with a stated calibration (docs/design.md, The
probe's mass)."""
import numpy as np
import pytest

import cosim
from plant.kinematics import PandaKinematics
from plant.robot import DEFAULT_PROBE, DEFAULT_PROBE_LENGTH, DEFAULT_Q_START
from plant.step_kernel import LAYOUT, MASSLESS_PROBE, PandaStepKernel
from plant.tissue import TissueParams
from robots import panda

PLANT, CTRL = "components.plant.parameters.", "components.controller.parameters."
#: no tare either: these tests read the load's compensation by its configured mass alone
QUIET = {PLANT + "sensor.noise_std": 0.0, PLANT + "sensor.drift_rate": 0.0,
         PLANT + "tissue.breathing_amplitude": 0.0, CTRL + "sensor.tare_time": 0.0}
WEIGHT_N = DEFAULT_PROBE[0] * 9.81


def _approach(**sets):
    return cosim.run("liver-scan", set={**QUIET, **sets}, stop_time=1.0, criteria=False, prediction=False)


def test_the_probes_weight_is_in_the_raw_reading_and_gone_after_compensation():
    run = _approach()
    c = run.columns
    late = c["time"] > 0.2
    assert np.mean(c["plant.sensor.force[3]"][late]) == pytest.approx(-WEIGHT_N, abs=0.05)
    assert np.max(np.abs(c["controller.force.measured_normal"][late])) < 0.1
    bare = _approach(**{PLANT + "probe.mass": 0.0, CTRL + "sensor.load_mass": 0.0,
                        CTRL + "robot.load_mass": 0.0})
    assert np.max(np.abs(bare.columns["plant.sensor.force[3]"])) == 0.0


def test_a_calibration_error_is_a_bias_of_its_weight():
    run = _approach(**{CTRL + "sensor.load_mass": 0.45})
    c = run.columns
    late = c["time"] > 0.2
    assert np.mean(c["controller.force.measured_normal"][late]) == pytest.approx(0.05 * 9.81, abs=0.03)


def test_the_sensor_reads_the_probes_weight_less_its_inertia():
    tissue = TissueParams(environment="none")
    kin = PandaKinematics(0.0, DEFAULT_PROBE_LENGTH)
    heavy = PandaStepKernel(tissue, kin, 0.0, DEFAULT_PROBE_LENGTH, probe=DEFAULT_PROBE)
    light = PandaStepKernel(tissue, kin, 0.0, DEFAULT_PROBE_LENGTH, probe=MASSLESS_PROBE)
    q = np.asarray(DEFAULT_Q_START)
    qd = np.array([0.1, -0.2, 0.05, 0.3, -0.1, 0.2, 0.4])
    prev = (0.01, -0.02, 0.005)
    h = 1e-3
    sensor = ([0.0] * 6, [0.0] * 6, [0.0] * 12, 0.0, (0.0, 0.0), 1.0, 1.0)
    y = heavy(q, qd, 0.0, (0.0,) * 15, h, *sensor, com_velocity=prev)
    pc, _ = panda.forward_kinematics(q, (0.0, 0.0, DEFAULT_PROBE[1]))
    vc = np.asarray(panda.jacobian(q, point=pc))[0:3] @ qd
    np.testing.assert_allclose(y[LAYOUT["probe_com_velocity"]], vc, rtol=1e-12, atol=1e-15)
    load = DEFAULT_PROBE[0] * (np.array([0.0, 0.0, -9.81]) - (vc - np.asarray(prev)) / h)
    pf, _ = panda.forward_kinematics(q, (0.0, 0.0, 0.0))
    np.testing.assert_allclose(y[LAYOUT["wrench"]], [*load, *np.cross(np.asarray(pc) - pf, load)],
                               rtol=1e-10, atol=1e-12)
    assert y[LAYOUT["energies"]][0] > light(q, qd, 0.0, (0.0,) * 15, h, *sensor)[LAYOUT["energies"]][0]
