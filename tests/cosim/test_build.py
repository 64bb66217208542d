"""`cosim build`: the FMUs, the FMI runtime line, and the compiled-code cache warmed for every
named scenario (so the first run of a scenario does not compile inside its timed wall)."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.fmu


def _cosim(env, *args):
    p = subprocess.run([sys.executable, "-m", "cosim.cli", *args], capture_output=True, text=True,
                       cwd=ROOT, env=env, timeout=300)
    assert p.returncode == 0, p.stderr
    return p.stdout


@pytest.mark.slow
def test_build_warms_the_compiled_code_of_the_named_scenarios(tmp_path):
    env = dict(os.environ, COSIM_CASADI_CACHE=str(tmp_path / "cache"))
    out = _cosim(env, "build", "PlantPanda", "--out", str(tmp_path / "fmus"))
    assert (tmp_path / "fmus" / "PlantPanda.fmu").is_file()
    assert "FMI runtime (linux64):" in out and "master's FMI calls:" in out
    assert "compiled code cached for scenarios case1, case2, liver-scan" in out
    cached = {p.name.rsplit("_", 1)[0] for p in (tmp_path / "cache").glob("*.so")}
    assert {"cosim_inner", "cosim_planner", "plant_kinematics"} <= cached
    before = sorted(p.name for p in (tmp_path / "cache").iterdir())
    _cosim(env, "run", "liver-scan", "--stop-time", "0.01", "-q", "--no-criteria", "--out", str(tmp_path / "run"))
    _cosim(env, "run", "case2", "--stop-time", "0.01", "-q", "--no-criteria", "--out", str(tmp_path / "run2"))
    assert sorted(p.name for p in (tmp_path / "cache").iterdir()) == before   # nothing compiled


def test_build_no_warm_leaves_the_cache_cold(tmp_path):
    env = dict(os.environ, COSIM_CASADI_CACHE=str(tmp_path / "cache"))
    out = _cosim(env, "build", "PlantProbe", "--out", str(tmp_path / "fmus"), "--no-warm")
    assert "compiled code cached" not in out
    assert not list((tmp_path / "cache").glob("*.so"))     # (an absent folder globs empty)
