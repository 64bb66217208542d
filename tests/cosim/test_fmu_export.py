"""The thin pythonfmu shell: complete model description, state, and errors that do not kill the host."""
import math

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from cosim.fmi.export import build_fmu

pytestmark = pytest.mark.fmu


@pytest.fixture(scope="module")
def integrator_fmu(fmu_dir):
    return build_fmu("Integrator", "benchmarks.trivial:Integrator", {}, fmu_dir)


def _open(path):
    md = read_model_description(str(path))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="t")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    return md, slave


def test_validation_passes_and_dependencies_declared(integrator_fmu):
    assert validate_fmu(str(integrator_fmu)) == []
    md = read_model_description(str(integrator_fmu))
    (out,) = md.outputs
    assert out.variable.name == "y" and out.dependencies == []
    assert [u.variable.name for u in md.initialUnknowns] == ["y"]
    assert {v.name: v.unit for v in md.modelVariables}["k"] == "1/s"


def test_state_roundtrip_and_serialisation(integrator_fmu):
    md, s = _open(integrator_fmu)
    s.setReal([1], [1.0])
    s.exitInitializationMode()
    s.setReal([2], [1.0])
    s.doStep(0.0, 0.1)
    st = s.getFMUstate()
    s.doStep(0.1, 0.1)
    ref = s.getReal([3])
    s.setFMUstate(st)
    s.doStep(0.1, 0.1)
    assert s.getReal([3]) == ref == [1.2000000000000002]
    blob = s.serializeFMUstate(st)
    s.setFMUstate(s.deSerializeFMUstate(blob))
    s.doStep(0.1, 0.1)
    assert s.getReal([3]) == ref


def test_nan_input_fails_the_step_not_the_process(integrator_fmu):
    md, s = _open(integrator_fmu)
    s.exitInitializationMode()
    s.setReal([2], [math.nan])
    with pytest.raises(Exception, match="fmi2DoStep"):
        s.doStep(0.0, 0.1)
    assert s.getReal([3]) == [0.0]  # the instance still answers
