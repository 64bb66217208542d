"""A non-editable install: metadata matching the pins, `cosim build` writing FMUs into the working
folder's fmus/ (never into site-packages), and `cosim run liver-scan --use fmu` finding them."""
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_metadata_matches_the_pins():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert meta["requires-python"] == ">=3.11"        # numpy 2.4 / scipy 1.17 need 3.11
    assert meta["readme"] == "README.md" and (ROOT / "README.md").is_file()
    assert meta["authors"]
    assert sys.version_info >= (3, 11)


@pytest.mark.slow
@pytest.mark.fmu
def test_installed_package_builds_into_the_working_folder(tmp_path):
    site = tmp_path / "site"
    p = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site),
                        str(ROOT)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    work = tmp_path / "work"
    work.mkdir()
    env = dict(os.environ, PYTHONPATH=str(site))   # the installed copy, not the checkout

    def cosim(*args):
        r = subprocess.run([sys.executable, "-m", "cosim", *args], capture_output=True, text=True,
                           cwd=work, env=env, timeout=600)
        assert r.returncode == 0, r.stderr[-3000:]
        return r.stdout

    where = subprocess.run([sys.executable, "-c", "import cosim; print(cosim.__file__)"], env=env,
                           cwd=work, capture_output=True, text=True).stdout.strip()
    assert where.startswith(str(site)), where
    out = cosim("build", "PlantPanda", "Controller", "--no-warm")
    assert f"built {work / 'fmus' / 'PlantPanda.fmu'}" in out
    assert not list(site.rglob("*.fmu"))                 # nothing written into the installation
    out = cosim("run", "liver-scan", "--use", "fmu", "--stop-time", "0.05", "-q", "--no-criteria")
    assert out.strip().endswith(f"report: {Path('reports') / 'liver-scan' / 'report.html'}")
    prov = (work / "reports" / "liver-scan" / "provenance.json").read_text()
    assert str(work / "fmus" / "PlantPanda.fmu") in prov
