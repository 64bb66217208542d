"""Outputs in FMI 2.0 Initialization Mode: a master may read outputs after setting inputs and
parameters and before fmi2ExitInitializationMode (libcosim propagates them so); they are the
values the FMU starts from, on both linux64 binaries, and a master that reads nothing runs the
block's initialisation once."""
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from cosim.block import Block, Variable
from cosim.fmi import runtime as fmu_runtime
from cosim.fmi.export import build_fmu


class Gain(Block):
    """y = k u, counting its initialisations."""

    model_name = "Gain"

    def __init__(self):
        super().__init__([Variable("k", "parameter", start=2.0, variability="fixed"),
                          Variable("u", "input", start=1.0),
                          Variable("y", "output", start=0.0)])
        self.inits = 0

    def initialize(self, t0):
        self.inits += 1
        self.values[2] = self.values[0] * self.values[1]

    def step(self, t, h):
        self.values[2] = self.values[0] * self.values[1]


def test_block_outputs_follow_the_inputs_in_initialization_mode():
    b = Gain()
    b.setup_experiment(0.0)
    b.enter_initialization_mode()
    b.initial_outputs()
    assert b.get_real([2]) == [2.0] and b.inits == 1
    b.initial_outputs()                       # nothing changed: not initialised again
    assert b.inits == 1
    b.set_real([1], [3.0])
    b.initial_outputs()
    assert b.get_real([2]) == [6.0] and b.inits == 2
    b.exit_initialization_mode()              # inputs as last initialised: kept
    assert b.inits == 2 and b.initialized and not b.in_initialization
    b.do_step(0.0, 0.1)
    assert b.get_real([2]) == [6.0]


def test_a_master_that_reads_nothing_in_initialization_initialises_once():
    b = Gain()
    b.setup_experiment(0.0)
    b.enter_initialization_mode()
    b.set_real([1], [3.0])
    assert b.get_real([2]) == [0.0]           # in process, a read does not compute (the FMU shell does)
    b.exit_initialization_mode()
    assert b.inits == 1 and b.get_real([2]) == [6.0]


@pytest.fixture(scope="module")
def pd_fmus(fmu_dir):
    """The demo PD controller (F = kp (x_ref - x) - kd v, feed-through) with either binary."""
    fmus = {}
    if fmu_runtime.runtime_library() is not None:
        fmus["cosim"] = build_fmu("PD", "demoblocks:PD", None, fmu_dir / "init-native")
    mp = pytest.MonkeyPatch()
    mp.setenv("COSIM_FMU_RUNTIME", "pythonfmu")
    try:
        fmus["pythonfmu"] = build_fmu("PD", "demoblocks:PD", None, fmu_dir / "init-pythonfmu")
    finally:
        mp.undo()
    return fmus


@pytest.mark.fmu
@pytest.mark.parametrize("runtime", ["cosim", "pythonfmu"])
def test_fmu_outputs_are_valid_in_initialization_mode(pd_fmus, runtime):
    if runtime not in pd_fmus:
        pytest.skip(f"runtime not built: {fmu_runtime.last_reason}")
    path = pd_fmus[runtime]
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="pd")
    s.instantiate()
    kp, kd, x_ref = s.getReal([vr["kp"], vr["kd"], vr["x_ref"]])
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([vr["x"], vr["v"]], [0.25, 0.5])
    F0 = kp * (x_ref - 0.25) - kd * 0.5
    assert F0 != 0.0
    assert s.getReal([vr["F"]]) == [F0]       # before exit: from the inputs just set
    s.setReal([vr["x"]], [0.0])
    F1 = kp * x_ref - kd * 0.5
    assert F1 != F0 and s.getReal([vr["F"]]) == [F1]
    s.exitInitializationMode()
    assert s.getReal([vr["F"]]) == [F1]
    s.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.01)
    assert s.getReal([vr["F"]]) == [F1]
    s.terminate()
    s.freeInstance()
