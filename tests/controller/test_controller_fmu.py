"""The exported Controller FMU validates under fmpy and reproduces the in-process block."""
import math

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from controller.block import ControllerBlock
from cosim.fmi.export import build_fmu

pytestmark = pytest.mark.fmu


@pytest.fixture(scope="module")
def controller_fmu(fmu_dir):
    return build_fmu("Controller", "controller.block:ControllerBlock", {}, fmu_dir)


def test_validates_and_declares_no_feedthrough(controller_fmu):
    assert validate_fmu(str(controller_fmu)) == []
    md = read_model_description(str(controller_fmu))
    outs = {o.variable.name: o for o in md.outputs}
    assert "robot.tau[7]" in outs and "po.energy" in outs
    assert all(o.dependencies == [] for o in md.outputs)
    units = {v.name: v.unit for v in md.modelVariables}
    assert units["blf.gamma[1]"] == "m" and units["adapt.K_r"] == "m/(N.s)"


def _inputs(k):
    return dict(force=[0.3, 0.0, 0.05 * k], vel=[0.02 * math.sin(k / 7), 0.0, -0.001 * k],
                pos=[0.45, 0.05, 0.30 - 2e-6 * k * k])


@pytest.mark.parametrize("mode, extra", [("ideal", {}), ("torque", {}),
                                         ("torque", {"sensor.tare_time": 0.05, "sensor.load_mass": 0.4})],
                         ids=["ideal", "torque", "torque-tared"])
def test_fmu_matches_block(controller_fmu, mode, extra):
    md = read_model_description(str(controller_fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [v for v in md.modelVariables if v.causality == "output"]
    out_vrs = [v.valueReference for v in outs]
    blk = ControllerBlock()
    assert [v.name for v in blk.variables] == [v.name for v in md.modelVariables]
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(controller_fmu)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="c")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    blk.setup_experiment(0.0)
    blk.enter_initialization_mode()
    strs = {"controller.mode": mode, "force.setpoints": "4,8"}
    reals = {"controller.rate": 500.0, "force.setpoint_period": 0.1, **extra}
    s.setString([vr[n] for n in strs], list(strs.values()))
    s.setReal([vr[n] for n in reals], list(reals.values()))
    blk.set_string([vr[n] for n in strs], list(strs.values()))
    blk.set_real([vr[n] for n in reals], list(reals.values()))
    pos_vr = [vr[f"probe.position[{i}]"] for i in (1, 2, 3)]
    s.setReal(pos_vr, [0.45, 0.05, 0.30])
    blk.set_real(pos_vr, [0.45, 0.05, 0.30])
    s.exitInitializationMode()
    blk.exit_initialization_mode()
    h = 1e-3
    for k in range(200):
        u = _inputs(k)
        for name, val in (("sensor.force", u["force"]), ("probe.velocity", u["vel"]), ("probe.position", u["pos"])):
            refs = [vr[f"{name}[{i}]"] for i in (1, 2, 3)]
            s.setReal(refs, val)
            blk.set_real(refs, val)
        s.doStep(k * h, h)
        blk.do_step(k * h, h)
        a = np.array(s.getReal(out_vrs))
        b = np.array(blk.get_real(out_vrs))
        assert np.allclose(a, b, rtol=0, atol=1e-12), (k, [o.name for o, x, y in zip(outs, a, b) if x != y])
    assert blk.get_by_name("force.desired_normal")[0] == 8.0
    s.terminate()
    s.freeInstance()
