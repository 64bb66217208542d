"""The plant FMUs under fmpy: validation, standalone runs, equality with the block, state, errors."""
import math
import re

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.validation import validate_fmu

from cosim.fmi.export import build_fmu
from plant.block import PandaPlant, ProbePlant
from plant.ports import energy_outputs, rate_outputs
from plant.robot import DEFAULT_Q_START, gravity_torques, make_robot

pytestmark = pytest.mark.fmu

H = 1e-3
SENSOR = {"sensor.noise_std": 0.2, "sensor.drift_rate": 0.5, "sensor.cutoff": 30.0,
          "sensor.seed": 3}


@pytest.fixture(scope="module")
def fmus(fmu_dir):
    return {"PlantProbe": build_fmu("PlantProbe", "plant.block:ProbePlant", {}, fmu_dir),
            "PlantPanda": build_fmu("PlantPanda", "plant.block:PandaPlant", {}, fmu_dir)}


_UNZIPPED = {}
_KEEP = []  # ctypes callbacks must outlive the instances


def open_fmu(path, params, log=None):
    """Instantiated FMU2Slave in initialization mode with ``params`` set (by name); log messages
    are appended to ``log`` when given."""
    md = read_model_description(str(path))
    if path not in _UNZIPPED:
        _UNZIPPED[path] = extract(str(path))
    s = FMU2Slave(guid=md.guid, unzipDirectory=_UNZIPPED[path],
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="t")
    callbacks = None
    if log is not None:
        def logger(env, name, status, category, message):
            log.append(message.decode())

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        callbacks.allocateMemory = defaultCallbacks.allocateMemory
        callbacks.freeMemory = defaultCallbacks.freeMemory
        _KEEP.append((callbacks, logger))
    s.instantiate(callbacks=callbacks, loggingOn=log is not None)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    vr = {v.name: (v.valueReference, v.type) for v in md.modelVariables}
    for name, x in params.items():
        ref, typ = vr[name]
        if typ == "String":
            s.setString([ref], [x])
        elif typ == "Integer":
            s.setInteger([ref], [int(x)])
        else:
            s.setReal([ref], [float(x)])
    return md, s, {k: r for k, (r, _) in vr.items()}


def make_block(cls, params):
    b = cls()
    b.setup_experiment(0.0)
    b.enter_initialization_mode()
    b.set_by_name(**params)
    b.exit_initialization_mode()
    return b


def outputs_of(md):
    return [v.valueReference for v in md.modelVariables if v.causality == "output"]


def probe_inputs(k):
    t = k * H
    return {"probe.position_cmd[1]": 0.02 * math.sin(3 * t), "probe.position_cmd[3]": -0.012,
            "probe.velocity_cmd[1]": 0.06 * math.cos(3 * t), "probe.force_cmd[3]": -1.0}


TAU_G = gravity_torques(make_robot(), DEFAULT_Q_START)


def panda_inputs(k):
    t = k * H
    return {f"robot.tau[{i + 1}]": TAU_G[i] * (1.0 - 0.05 * math.sin(5 * t)) for i in range(7)}


CASES = {
    "PlantProbe": (ProbePlant, {**SENSOR, "tissue.surface_height": 0.0, "tissue.friction": 0.2},
                   probe_inputs),
    "PlantPanda": (PandaPlant, {**SENSOR, "tissue.environment": "abdomen",
                                "tissue.abdomen_center[3]": 0.0}, panda_inputs),
}


@pytest.mark.parametrize("name", list(CASES))
def test_validates_and_declares_no_feedthrough(fmus, name):
    assert validate_fmu(str(fmus[name])) == []
    md = read_model_description(str(fmus[name]))
    assert md.outputs and all(o.dependencies == [] for o in md.outputs)
    units = {v.name: v.unit for v in md.modelVariables}
    assert units["contact.force[3]"] == "N" and units["probe.position[1]"] == "m"


def _hold_input():
    """fmpy's input table holding the Panda against gravity at its start posture."""
    names = [f"robot.tau[{i + 1}]" for i in range(7)]
    table = np.zeros(2, dtype=[("time", float)] + [(n, float) for n in names])
    table["time"] = [0.0, 1.0]
    for n, g in zip(names, TAU_G):
        table[n] = g
    return table


@pytest.mark.parametrize("name", list(CASES))
def test_simulate_standalone(fmus, name):
    inp = _hold_input() if name == "PlantPanda" else None
    res = simulate_fmu(str(fmus[name]), stop_time=0.05, step_size=H, output_interval=H, input=inp,
                       output=["probe.position[3]", "contact.force_normal", "robot.q[2]"])
    assert len(res) >= 50 and np.all(np.isfinite(res["probe.position[3]"]))
    if name == "PlantPanda":          # held against gravity: the arm stays where it starts
        assert np.max(np.abs(res["robot.q[2]"] - DEFAULT_Q_START[1])) < 1e-3


def test_a_panda_commanded_no_torque_is_stopped_by_its_torque_rate_reflex(fmus):
    """The Panda's torque input is the joint torque itself, gravity included: all zeros after the
    hold before the first command drop the hold within one cycle, which the robot refuses."""
    with pytest.raises(Exception, match="fmi2DoStep"):
        simulate_fmu(str(fmus["PlantPanda"]), stop_time=0.05, step_size=H, output_interval=H)


@pytest.mark.parametrize("name", list(CASES))
def test_fmu_matches_block_and_state_restores(fmus, name):
    cls, params, inputs = CASES[name]
    md, s, vr = open_fmu(fmus[name], params)
    s.exitInitializationMode()
    b = make_block(cls, params)
    outs = outputs_of(md)
    n = 150
    fmu_trace, blk_trace = [], []
    state = None
    for k in range(n):
        u = inputs(k)
        s.setReal([vr[x] for x in u], list(u.values()))
        b.set_real([b.vr[x] for x in u], list(u.values()))
        if k == 100:
            state = s.getFMUstate()
            blk_state = b.get_state()
        s.doStep(k * H, H)
        b.do_step(k * H, H)
        fmu_trace.append(s.getReal(outs))
        blk_trace.append(b.get_real(outs))
    f, g = np.array(fmu_trace), np.array(blk_trace)
    assert np.max(np.abs(f - g)) <= 1e-12
    # restore in the FMU (also through serialisation) and in-process: bitwise the same outputs
    for restore in (lambda: s.setFMUstate(state),
                    lambda: s.setFMUstate(s.deSerializeFMUstate(s.serializeFMUstate(state)))):
        restore()
        b.set_state(blk_state)
        for k in range(100, n):
            u = inputs(k)
            s.setReal([vr[x] for x in u], list(u.values()))
            b.set_real([b.vr[x] for x in u], list(u.values()))
            s.doStep(k * H, H)
            b.do_step(k * H, H)
        assert s.getReal(outs) == fmu_trace[-1]
        assert b.get_real(outs) == blk_trace[-1]
    s.terminate()
    s.freeInstance()


#: every setting of the sensor model on: a named class, values overriding it, a bias on force and
#: torque, quantisation and a delay line
SENSOR_MODELS = {
    "ati-mini45": {"sensor.model": "ati-mini45", "sensor.noise_std": 0.2, "sensor.drift_rate": 0.5,
                   "sensor.cutoff": 30.0, "sensor.force_bias[3]": 0.4, "sensor.torque_bias[1]": -0.01,
                   "sensor.delay": 3, "sensor.seed": 3},
    "franka-estimate": {"sensor.model": "franka-estimate", "sensor.force_resolution": 0.01,
                        "sensor.delay": 2, "sensor.seed": 5},
}


@pytest.mark.parametrize("model", list(SENSOR_MODELS))
@pytest.mark.parametrize("name", list(CASES))
def test_fmu_and_block_agree_bit_for_bit_with_every_sensor_setting_on(fmus, name, model):
    cls, params, inputs = CASES[name]
    params = {**params, **SENSOR_MODELS[model]}
    md, s, vr = open_fmu(fmus[name], params)
    s.exitInitializationMode()
    b = make_block(cls, params)
    outs = outputs_of(md)
    sensor = [vr[f"sensor.{q}[{i}]"] for q in ("force", "torque") for i in (1, 2, 3)]
    traces = ([], [])
    for k in range(120):
        u = inputs(k)
        s.setReal([vr[x] for x in u], list(u.values()))
        b.set_real([b.vr[x] for x in u], list(u.values()))
        if k == 80:
            state, blk_state = s.serializeFMUstate(s.getFMUstate()), b.get_state()
        s.doStep(k * H, H)
        b.do_step(k * H, H)
        traces[0].append(s.getReal(outs))
        traces[1].append(b.get_real(outs))
    assert traces[0] == traces[1]                    # every output, every step, bit for bit
    measured = np.array(b.get_real(sensor))
    assert np.all(measured != np.array(b.get_real([vr[f"contact.force[{i}]"] for i in (1, 2, 3)] * 2)))
    s.setFMUstate(s.deSerializeFMUstate(state))      # the delay line travels with the state
    b.set_state(blk_state)
    for k in range(80, 120):
        u = inputs(k)
        s.setReal([vr[x] for x in u], list(u.values()))
        b.set_real([b.vr[x] for x in u], list(u.values()))
        s.doStep(k * H, H)
        b.do_step(k * H, H)
        assert s.getReal(outs) == b.get_real(outs) == traces[0][k]
    s.terminate()
    s.freeInstance()


@pytest.mark.parametrize("name", list(CASES))
def test_bad_input_fails_the_call_not_the_process(fmus, name):
    """A bad parameter fails exitInitializationMode or, at the latest, the first doStep (the shell
    defers it; pythonfmu ignores a failed exit); the logged reason names the variable and value."""
    for params, pattern in (({"tissue.environment": "jelly"}, "tissue.environment.*jelly"),
                            ({"tissue.stiffness": -5.0}, "tissue.stiffness.*-5")):
        log = []
        md, s, vr = open_fmu(fmus[name], params, log)
        with pytest.raises(Exception, match="fmi2ExitInitializationMode|fmi2DoStep"):
            s.exitInitializationMode()
            s.doStep(0.0, H)
        assert any(re.search(pattern, m) for m in log), log
        s.freeInstance()
    log = []
    md, s, vr = open_fmu(fmus[name], {}, log)
    s.exitInitializationMode()
    if name == "PlantPanda":
        s.setReal([vr[f"robot.tau[{i + 1}]"] for i in range(7)], list(TAU_G))
    s.doStep(0.0, H)
    inp = "probe.force_cmd[1]" if name == "PlantProbe" else "robot.tau[2]"
    s.setReal([vr[inp]], [math.nan])
    with pytest.raises(Exception, match="fmi2DoStep"):
        s.doStep(H, H)
    assert any(inp in m and "NaN" in m for m in log), log
    assert np.isfinite(s.getReal([vr["probe.position[3]"]])[0])  # the instance still answers
    s.freeInstance()


def test_plant_bench_drives_every_path_to_identical_outputs(fmus):
    """``python -m benchmarks.plant``: the block, fmpy's FMU2Slave, preallocated ctypes arrays and the
    master's own calls are stepped side by side; it raises if any output differs in any step."""
    from benchmarks.plant import bench_plant

    r = bench_plant(steps=20, fmu_path=fmus["PlantPanda"], rounds=2)
    assert set(r["us_per_step"]) == {"block", "fmu", "fmu_prealloc", "fmu_master"}
    # 35 tip/contact/sensor/joint outputs, 2 port energies, 24 of the limits (applied torques,
    # utilisations, times), 9 energies and powers, 34 utilisations on the robot's cycle, the
    # probe's axis
    assert (r["n_inputs"], r["n_outputs"], r["steps"]) == (7, 61 + len(energy_outputs())
                                                           + len(rate_outputs()) + 3, 20) == (7, 107, 20)
    assert all(v > 0 for v in r["us_per_step"].values())
