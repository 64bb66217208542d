"""The FMUs load in a host that is not Python: a plain C program compiled here dlopens each FMU's
linux64 binary with RTLD_NOW (every symbol resolved at load, libpython included), instantiates,
initialises, runs 100 steps and terminates."""
import os
import shutil
import subprocess
import sysconfig
import zipfile
from pathlib import Path

import pytest

from cosim.fmi import runtime
from fmpy import read_model_description

pytestmark = pytest.mark.fmu
HOST = Path(__file__).resolve().parents[1] / "support" / "native" / "fmi2_host.c"


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    from cosim.compile_cache import find_compiler

    cc = find_compiler()
    if cc is None or runtime.runtime_library() is None or not runtime.libpython_flags():
        pytest.skip("needs a C compiler, the project's runtime and a shared libpython")
    exe = tmp_path_factory.mktemp("host") / "fmi2_host"
    subprocess.run([cc, "-O1", f"-I{runtime.FMI2_INCLUDE}", str(HOST), "-o", str(exe), "-ldl"],
                   check=True, capture_output=True, timeout=120)
    return exe


def _env():
    env = dict(os.environ)
    paths = sysconfig.get_paths()
    # the host's Python finds the FMUs' requirements here (the FMU adds its own resources)
    env["PYTHONPATH"] = os.pathsep.join(dict.fromkeys([paths["purelib"], paths["platlib"]]))
    env.pop("PYTHONHOME", None)
    return env


# the host sets no inputs: the unpowered Panda falls under gravity, which its reflex would stop
# within 100 steps, so it runs with the limits in saturate mode (counted, not stopped)
STRINGS = {"PlantPanda": {"limits.mode": "saturate"}}


@pytest.mark.parametrize("name, h", [("PlantProbe", 0.001), ("Controller", 0.01), ("PlantPanda", 0.001)])
def test_c_host_runs_the_fmu(host, fmu_dir, tmp_path, name, h):
    from cosim.cli.build import build_all

    fmu = fmu_dir / f"{name}.fmu"
    if not fmu.is_file():
        build_all([name], fmu_dir)
    d = tmp_path / name
    with zipfile.ZipFile(fmu) as z:
        z.extractall(d)
    md = read_model_description(str(fmu))
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    p = subprocess.run([str(host), str(d / "binaries" / "linux64" / f"{name}.so"),
                        (d / "resources").as_uri(), md.guid, name, repr(h),
                        *[f"{vrs[k]}={v}" for k, v in STRINGS.get(name, {}).items()]],
                       capture_output=True, text=True, env=_env(), cwd=tmp_path, timeout=300)
    assert p.returncode == 0 and p.stdout.strip().endswith("ok 100 steps"), p.stdout[-3000:] + p.stderr[-2000:]
