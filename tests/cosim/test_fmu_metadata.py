"""FMUs as FMI tools expect them: unit definitions with SI base exponents, DefaultExperiment,
author/version/licence/generation time, discrete planner outputs, the Python requirements in
resources and description, a clear instantiation error in a host without one, and resources
limited to what the FMU runs."""
import subprocess
import sys
import sysconfig
import xml.etree.ElementTree as ET
import zipfile

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from cosim.fmi.units import base_unit

pytestmark = pytest.mark.fmu


@pytest.fixture(scope="module")
def built(fmu_dir):
    from cosim.cli.build import build_all

    return dict(zip(("PlantProbe", "Controller"), build_all(["PlantProbe", "Controller"], fmu_dir)))


@pytest.mark.parametrize("unit, exps", [
    ("N", {"kg": 1, "m": 1, "s": -2}), ("N.s/m", {"kg": 1, "s": -1}), ("m/(N.s)", {"kg": -1, "s": 1}),
    ("N.m.s/rad", {"kg": 1, "m": 2, "s": -1, "rad": -1}), ("m/s2", {"m": 1, "s": -2}),
    ("1/W", {"kg": -1, "m": -2, "s": 3}), ("1", {}), ("Hz", {"s": -1})])
def test_base_unit_exponents(unit, exps):
    assert base_unit(unit) == (1.0, exps)


@pytest.mark.parametrize("unit", ["N/m^n", "N/s0.5", "N/m1.5", "furlong", "m/s/s"])
def test_units_without_integer_si_exponents_are_refused(unit):
    assert base_unit(unit) is None


def test_model_description_metadata(built):
    for name, path in built.items():
        assert validate_fmu(str(path)) == [], name
        md = read_model_description(str(path), validate=True)
        assert md.author and md.version == "0.1.0" and md.license
        assert md.generationDateAndTime.endswith("Z")
        assert "numpy==" in md.description and "exudyn==" in md.description
        assert md.defaultExperiment.startTime == "0.0"
        root = ET.fromstring(zipfile.ZipFile(path).read("modelDescription.xml"))
        units = {u.get("name"): u.find("BaseUnit").attrib for u in root.iter("Unit")}
        assert units["N"] == {"kg": "1", "m": "1", "s": "-2"}
        used = {v.unit for v in md.modelVariables if v.unit}
        assert used <= set(units), used - set(units)     # every unit is defined, none invalid
        assert not any("^" in u or "0.5" in u for u in used)
    mdp = read_model_description(str(built["PlantProbe"]))
    k = next(v for v in mdp.modelVariables if v.name == "tissue.stiffness")
    assert k.unit is None and "N/m^1.5 at the default n = 1.5" in k.description
    mdc = read_model_description(str(built["Controller"]))
    var = {v.name: v for v in mdc.modelVariables}
    assert mdc.defaultExperiment.stepSize == "0.01"
    assert var["force.desired_normal"].variability == "discrete"      # planner samples only
    assert var["probe.position_cmd[1]"].variability == "discrete"
    assert var["blf.margin"].variability == "continuous"              # the inner loop's


def test_requirements_and_resources(built):
    with zipfile.ZipFile(built["PlantProbe"]) as z:
        names = z.namelist()
        reqs = z.read("resources/requirements.txt").decode().splitlines()
    assert any(r.startswith("exudyn==") for r in reqs) and any(r.startswith("casadi==") for r in reqs)
    assert "resources/cosim/block.py" in names and "resources/plant/block.py" in names
    for absent in ("resources/cosim/cli/__init__.py", "resources/cosim/sweep.py",
                   "resources/cosim/report/__init__.py", "resources/cosim/master/__init__.py"):
        assert absent not in names, absent
    assert not any(n.startswith("resources/benchmarks/") for n in names)


def _python(code, cwd):
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=cwd, timeout=300)


def test_resources_alone_run_the_block(built, tmp_path):
    """The plant block imports and steps from the FMU's resources with only third-party packages
    on the path (no project checkout)."""
    with zipfile.ZipFile(built["PlantProbe"]) as z:
        z.extractall(tmp_path / "fmu")
    res = tmp_path / "fmu" / "resources"
    purelib, platlib = sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]
    code = f"""
import sys
sys.path[:] = [{str(res)!r}, {purelib!r}, {platlib!r}] + [p for p in sys.path if "site-packages" not in p and p]
import cosim
assert cosim.__file__.startswith({str(res)!r}), cosim.__file__
from plant.block import ProbePlant
b = ProbePlant()
b.setup_experiment(0.0, None, None); b.enter_initialization_mode(); b.exit_initialization_mode()
b.do_step(0.0, 0.001)
print("ok")
"""
    p = subprocess.run([sys.executable, "-S", "-c", code], capture_output=True, text=True,
                       cwd=tmp_path, timeout=300)
    assert p.returncode == 0 and p.stdout.strip().endswith("ok"), p.stderr[-3000:]


def test_host_without_exudyn_gets_a_clear_message(built, tmp_path):
    code = f"""
import sys
sys.modules["exudyn"] = None          # this host lacks exudyn
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
path = {str(built["PlantProbe"])!r}
md = read_model_description(path)
msgs = []
def logger(env, name, status, category, message):
    msgs.append(message.decode())
from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, calloc, free
cb = fmi2CallbackFunctions()
cb.logger = fmi2CallbackLoggerTYPE(logger)
cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
s = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier="PlantProbe", instanceName="p")
try:
    s.instantiate(loggingOn=False, callbacks=cb)
except Exception as exc:
    print("FAILED", exc)
print("\\n".join(msgs))
"""
    p = _python(code, tmp_path)
    assert "FAILED" in p.stdout, p.stdout + p.stderr[-2000:]
    assert "lacks exudyn" in p.stdout and "resources/requirements.txt" in p.stdout, p.stdout
    assert "exudyn==" in p.stdout
