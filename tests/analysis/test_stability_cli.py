"""``cosim stability`` through subprocess: JSON keys, HTML, exit code 2 for bad input."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
KEYS = {"scenario", "master", "step_size_s", "config", "laws", "law_path", "model", "equilibrium",
        "continuous_eigenvalues", "continuous_stable", "spectral_radius", "stable", "critical",
        "gain_sets", "passivity", "maps"}
SMALL = ["--grid", "K_r=0.05:20:4", "--grid", "K_u=0.05:1.5:3", "--grid", "H=0.005:0.2:3",
         "--grid", "stiffness=4:40:3"]


def _run(*args):
    return subprocess.run([sys.executable, "-W", "ignore", "-m", "cosim.cli", "stability", *args],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)


@pytest.mark.slow
def test_cli_writes_json_and_html(tmp_path):
    r = _run("case1", "--master", "jacobi", "--step-size", "0.01", *SMALL, "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    d = json.loads((tmp_path / "stability.json").read_text())
    assert KEYS <= set(d)
    assert d["master"] == "jacobi" and d["step_size_s"] == 0.01
    assert [(g["K_r"], g["K_u"]) for g in d["gain_sets"]] == [(0.15, 0.08), (0.5, 0.5), (0.6, 1.1)]
    assert all(g["stable_jacobi"] and g["stable_gauss-seidel"] for g in d["gain_sets"])
    assert d["critical"]["K_r"]["jacobi"] <= d["critical"]["K_r"]["gauss-seidel"]
    m = d["maps"][0]
    assert m["x"]["name"] == "K_r" and len(m["x"]["values"]) == 4 and len(m["spectral_radius"]) == 3
    assert set(m["boundary"]) == {"gauss-seidel", "jacobi"}
    html = (tmp_path / "stability.html").read_text()
    assert "Plotly" in html and "<script src=" not in html      # self-contained


@pytest.mark.slow
def test_cli_bad_grid_exit_2(tmp_path):
    r = _run("case1", "--grid", "K_r=1:x", "--out", str(tmp_path))
    assert r.returncode == 2
    assert "K_r=1:x" in r.stderr and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    r = _run("case1", "--grid", "bogus=0:1:3", "--out", str(tmp_path))
    assert r.returncode == 2 and "bogus" in r.stderr


def test_cli_unknown_scenario_exit_2(tmp_path):
    r = _run("no-such-scenario", "--out", str(tmp_path))
    assert r.returncode == 2 and "no-such-scenario" in r.stderr
