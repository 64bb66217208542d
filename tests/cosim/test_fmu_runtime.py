"""The project's FMI runtime (cosim/fmi/native/fmi2_pyslave.c) against pythonfmu's own binary."""
import math
import zipfile

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

from cosim.fmi import runtime as fmu_runtime
from cosim.fmi.export import build_fmu

pytestmark = [pytest.mark.fmu,
              pytest.mark.skipif(fmu_runtime.runtime_library() is None,
                                 reason=f"runtime not built: {fmu_runtime.last_reason}")]

H = 1e-3
_KEEP = []  # ctypes callbacks must outlive the instances


@pytest.fixture(scope="module")
def probe_fmus(fmu_dir):
    """PlantProbe built twice: with the project's runtime and with pythonfmu's binary."""
    native = build_fmu("PlantProbe", "plant.block:ProbePlant", {}, fmu_dir / "native")
    mp = pytest.MonkeyPatch()
    mp.setenv("COSIM_FMU_RUNTIME", "pythonfmu")
    try:
        legacy = build_fmu("PlantProbe", "plant.block:ProbePlant", {}, fmu_dir / "pythonfmu")
    finally:
        mp.undo()
    return {"cosim": native, "pythonfmu": legacy}


def _open(path, log=None, unzipped=None):
    md = read_model_description(str(path))
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped or extract(str(path)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="t")
    cb = None
    if log is not None:
        def logger(env, name, status, category, message):
            log.append((status, category.decode(), message.decode()))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = defaultCallbacks.allocateMemory
        cb.freeMemory = defaultCallbacks.freeMemory
        _KEEP.append((cb, logger))
    s.instantiate(callbacks=cb, loggingOn=log is not None)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return md, s, vr


def _start(s):
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()


def test_build_ships_the_compiled_runtime(probe_fmus):
    lib = fmu_runtime.runtime_library().read_bytes()
    with zipfile.ZipFile(probe_fmus["cosim"]) as z:
        assert z.read("binaries/linux64/PlantProbe.so") == lib
    with zipfile.ZipFile(probe_fmus["pythonfmu"]) as z:
        assert z.read("binaries/linux64/PlantProbe.so") != lib
    tools = {k: read_model_description(str(p)).generationTool for k, p in probe_fmus.items()}
    assert tools == {"cosim": "cosim (pythonfmu shell, cosim runtime)",
                     "pythonfmu": "cosim (pythonfmu shell, pythonfmu runtime)"}


def _trajectory(path):
    """300 steps of a position command that drives the probe 5 mm into the tissue and back, every
    output per step;
    a state taken at step 150 and restored (live and serialised) must replay steps 150..299."""
    md, s, vr = _open(path)
    _start(s)
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    cmd = vr["probe.position_cmd[3]"]
    rows, state = [], None
    for k in range(300):
        if k == 150:
            state = s.getFMUstate()
            blob = s.serializeFMUstate(state)
        s.setReal([cmd], [-0.015 * math.sin(math.pi * k / 300)])
        s.doStep(k * H, H)
        rows.append(s.getReal(outs))
    replays = []
    for restore in (lambda: s.setFMUstate(state), lambda: s.setFMUstate(s.deSerializeFMUstate(blob))):
        restore()
        rep = []
        for k in range(150, 300):
            s.setReal([cmd], [-0.015 * math.sin(math.pi * k / 300)])
            s.doStep(k * H, H)
            rep.append(s.getReal(outs))
        replays.append(rep)
    s.freeFMUstate(state)
    s.terminate()
    s.freeInstance()
    return rows, replays


def test_both_runtimes_give_the_same_trajectory_bitwise(probe_fmus):
    rows, replays = _trajectory(probe_fmus["cosim"])
    ref, _ = _trajectory(probe_fmus["pythonfmu"])
    assert rows == ref
    assert all(rep == rows[150:] for rep in replays)
    md = read_model_description(str(probe_fmus["cosim"]))
    names = [v.name for v in md.modelVariables if v.causality == "output"]
    fz = [r[names.index("contact.force_normal")] for r in rows]
    assert max(fz) > 1.0        # the probe is in contact: the trajectory exercises the tissue


def test_string_and_integer_values_pass_through(probe_fmus):
    md, s, vr = _open(probe_fmus["cosim"])
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    env = vr["tissue.environment"]
    assert s.getString([env]) == [b"flat"]
    s.setString([env], ["abdomen"])
    assert s.getString([env]) == [b"abdomen"]
    seed = vr["sensor.seed"]
    s.setInteger([seed], [17])
    assert s.getInteger([seed]) == [17]
    s.exitInitializationMode()
    s.freeInstance()


def test_bad_references_and_unsupported_calls_are_errors_with_a_reason(probe_fmus):
    log = []
    md, s, vr = _open(probe_fmus["cosim"], log)
    _start(s)
    with pytest.raises(Exception, match="fmi2GetReal"):
        s.getReal([9999])
    assert any("fmi2GetReal" in m and "9999 out of range" in m for _, _, m in log), log
    with pytest.raises(Exception, match="fmi2Reset"):
        s.reset()
    assert any("fmi2Reset is not supported" in m for _, _, m in log), log
    # a bad reference in setReal is refused at once (nothing is stored), as an output is
    with pytest.raises(Exception, match="fmi2SetReal"):
        s.setReal([9999], [1.0])
    assert any(st == 3 and "value reference 9999 is not a Real input" in m for st, _, m in log), log
    assert math.isfinite(s.getReal([vr["probe.position[3]"]])[0])   # still answers
    s.freeInstance()


def test_log_messages_keep_percent_signs(probe_fmus):
    """Messages are printf formats for the logger; through fmpy's logger proxy (as the master
    instantiates FMUs) a '%' in a value arrives unchanged."""
    from cosim.components import FMUComponent, StepFailed

    c = FMUComponent("plant", probe_fmus["cosim"])
    c.setup(0.0, 1.0)
    c.enter_initialization()
    c.set_string([c.var("tissue.environment").vr], ["50%d jelly"])
    with pytest.raises(StepFailed):
        c.exit_initialization()
        c.do_step(0.0, H)
    assert any("'50%d jelly'" in m for m in c.messages), c.messages
    c.terminate()


def test_missing_resources_fail_instantiate_with_a_message(probe_fmus, tmp_path):
    unzipped = extract(str(probe_fmus["cosim"]), str(tmp_path / "fmu"))
    (tmp_path / "fmu" / "resources" / "slavemodule.txt").unlink()
    log = []
    with pytest.raises(Exception, match="instantiate"):
        _open(probe_fmus["cosim"], log, unzipped=unzipped)
    assert any("slavemodule.txt not found" in m for _, _, m in log), log


def _component(path, fast: bool, monkeypatch):
    from cosim import components

    if not fast:
        monkeypatch.setattr(fmu_runtime, "call_module", lambda: None)
    c = components.FMUComponent("plant", path)
    monkeypatch.undo()
    return c


def test_c_calls_of_the_master_match_ctypes_bitwise(probe_fmus, monkeypatch):
    """FMUComponent's hot read / write / do_step through cosim_fmi2_call and through ctypes: the
    same outputs, bit for bit, on both runtimes."""
    from cosim import components

    assert fmu_runtime.call_module() is not None
    runs = {}
    for runtime, path in probe_fmus.items():
        for fast in (True, False):
            c = _component(path, fast, monkeypatch)
            assert isinstance(c, components.CCallPath) is fast     # the call path is the class
            if fast:    # the project's runtime is stepped holding the GIL, any other binary not
                assert c.in_python is (runtime == "cosim")
            c.setup(0.0, 1.0)
            c.enter_initialization()
            c.exit_initialization()
            cmd = c.real_port([c.var("probe.position_cmd[3]").vr])
            outs = c.real_port([v.vr for v in c.outputs()])
            rows = []
            for k in range(200):
                c.write(cmd, (-0.015 * math.sin(math.pi * k / 200),))
                c.do_step(k * H, H)
                rows.append(c.read(outs))
            c.terminate()
            runs[(runtime, fast)] = rows
    ref = runs[("pythonfmu", False)]
    assert all(rows == ref for rows in runs.values())


def test_c_call_errors_name_the_call_and_the_reason(probe_fmus, monkeypatch):
    from cosim.components import StepFailed

    c = _component(probe_fmus["cosim"], True, monkeypatch)
    c.setup(0.0, 1.0)
    c.enter_initialization()
    c.exit_initialization()
    cmd = c.real_port([c.var("probe.position_cmd[3]").vr])
    with pytest.raises(ValueError, match="2 values given for 1 value references"):
        c.write(cmd, [0.0, 0.0])
    with pytest.raises(StepFailed, match="getReal.*9999 out of range"):
        c.read(c.real_port([9999]))
    c.write(cmd, [math.nan])
    with pytest.raises(StepFailed, match=r"doStep\(t=0, h=0.001\).*NaN"):
        c.do_step(0.0, H)
    c.terminate()


@pytest.mark.slow
def test_main_job_is_identical_with_pythonfmu_binary_and_ctypes(tmp_path):
    """`cosim build` + `cosim run liver-scan --controller fmu` with the project's runtime and C calls
    and with COSIM_FMU_RUNTIME=pythonfmu (pythonfmu's binary, ctypes): the same table, bit for bit."""
    import os
    import subprocess
    import sys

    import pyarrow.parquet as pq

    tables = {}
    for mode in ("cosim", "pythonfmu"):
        env = dict(os.environ)
        env.pop("COSIM_FMU_RUNTIME", None)
        if mode == "pythonfmu":
            env["COSIM_FMU_RUNTIME"] = "pythonfmu"
        fmus = tmp_path / f"fmus-{mode}"

        def cosim(*args):
            p = subprocess.run([sys.executable, "-m", "cosim.cli", *args], capture_output=True,
                               text=True, env=env, timeout=300)
            assert p.returncode == 0, p.stderr
            return p.stdout

        out = cosim("build", "PlantPanda", "Controller", "--out", str(fmus))
        expected = ("FMI runtime (linux64): cosim," if mode == "cosim"
                    else "FMI runtime (linux64): pythonfmu's binary (COSIM_FMU_RUNTIME=pythonfmu)")
        assert expected in out
        assert ("master's FMI calls: C," if mode == "cosim" else "master's FMI calls: ctypes") in out
        run = tmp_path / f"run-{mode}"
        # approach at 0.1 m/s (scenario: 0.04), reached at 1 m/s^2, so that contact comes at 1.0 s
        cosim("run", "liver-scan", "--controller", "fmu", "--stop-time", "1.1", "-q", "--no-criteria", "--out", str(run),
              "--set", f"components.plant.fmu={fmus / 'PlantPanda.fmu'}",
              "--set", f"components.controller.fmu={fmus / 'Controller.fmu'}",
              "--set", "components.controller.parameters.ds.approach_speed=0.1",
              "--set", "components.controller.parameters.ds.speed_max=0.1",
              "--set", "components.controller.parameters.ds.accel_max=1.0")
        tables[mode] = pq.read_table(run / "results.parquet").to_pydict()
    a, b = tables["cosim"], tables["pythonfmu"]
    assert len(a["time"]) == 1101 and a == b
    assert max(a["plant.contact.force_normal"]) > 1.0      # through first contact


@pytest.mark.parametrize("fast", [True, False])
def test_each_fmu_instance_gets_its_own_log_messages(probe_fmus, monkeypatch, fast):
    """Two instances: the first one's error reaches the first one's reason, none the second's
    (fmpy's logger proxy sent every message to the last instance created)."""
    import gc

    from cosim.components import StepFailed

    a = _component(probe_fmus["cosim"], fast, monkeypatch)
    b = _component(probe_fmus["cosim"], fast, monkeypatch)
    for c in (a, b):
        c.setup(0.0, 1.0)
        c.enter_initialization()
        c.exit_initialization()
    cmd = a.real_port([a.var("probe.position_cmd[3]").vr])
    a.write(cmd, [math.nan])
    with pytest.raises(StepFailed, match="NaN given for 'probe.position_cmd.3.'"):
        a.do_step(0.0, H)
    b.do_step(0.0, H)
    assert a.messages == ["BlockError: PlantProbe: NaN given for 'probe.position_cmd[3]'"] * 2
    assert b.messages == []
    for c in (a, b):
        c.terminate()
    del a, b
    gc.collect()
    # an instance created later still logs safely (no callback of the freed ones is left behind)
    log = []
    md, s, vr = _open(probe_fmus["cosim"], log)
    _start(s)
    s.setReal([vr["probe.position_cmd[3]"]], [math.nan])
    with pytest.raises(Exception, match="fmi2DoStep"):
        s.doStep(0.0, H)
    assert any("NaN" in m for _, _, m in log)
    s.freeInstance()


def test_a_bad_parameter_of_the_first_fmu_is_named_in_the_main_job(fmu_dir, tmp_path):
    """The plant FMU (instantiated before the controller FMU) rejects a parameter: exit 2 and a
    message that names it (each instance's messages go to its own logger, not the last one's)."""
    import subprocess
    import sys

    fmus = {n: build_fmu(n, b, {}, fmu_dir / "main") for n, b in
            (("PlantPanda", "plant.block:PandaPlant"), ("Controller", "controller.block:ControllerBlock"))}
    p = subprocess.run([sys.executable, "-m", "cosim.cli", "run", "liver-scan", "--controller", "fmu",
                        "--stop-time", "0.01", "-q", "--out", str(tmp_path / "run"),
                        "--set", f"components.plant.fmu={fmus['PlantPanda']}",
                        "--set", f"components.controller.fmu={fmus['Controller']}",
                        "--set", "components.plant.parameters.tissue.stiffness=-5"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert "tissue.stiffness" in p.stderr and "-5" in p.stderr


def test_an_fmu_built_after_one_was_loaded_still_has_its_binary(probe_fmus, tmp_path):
    """In a process that loads an FMU before pythonfmu is imported, the FMU's resources (with a
    copy of pythonfmu lacking its binaries) must not shadow the installed packages, or a later
    build packs an FMU without binaries/linux64 (the runtime appends resources to sys.path)."""
    import subprocess
    import sys

    script = f"""
import sys, zipfile
from cosim.components import FMUComponent
c = FMUComponent("p", {str(probe_fmus["cosim"])!r})
c.setup(0.0, 1.0); c.enter_initialization(); c.exit_initialization()
import pythonfmu
assert "site-packages" in pythonfmu.__file__, pythonfmu.__file__
from cosim.fmi.export import build_fmu
p = build_fmu("Integrator", "benchmarks.trivial:Integrator", {{}}, {str(tmp_path)!r})
assert "binaries/linux64/Integrator.so" in zipfile.ZipFile(p).namelist()
c.terminate()
print("ok")
"""
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0 and p.stdout.strip().endswith("ok"), p.stderr[-2000:]


def test_build_warns_on_a_pythonfmu_the_contract_was_not_checked_against(monkeypatch):
    """cosim/fmi/README.md states what the runtime and the shell rely on in pythonfmu; another
    version is named at build time."""
    import warnings

    import pythonfmu

    assert fmu_runtime.pythonfmu_mismatch() is None
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fmu_runtime.check_pythonfmu()
    monkeypatch.setattr(pythonfmu, "__version__", "0.0.1")
    assert "pythonfmu 0.0.1" in fmu_runtime.pythonfmu_mismatch()
    with pytest.warns(RuntimeWarning, match="README.md"):
        fmu_runtime.check_pythonfmu()
