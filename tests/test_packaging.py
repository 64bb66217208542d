"""A non-editable install: metadata matching the pins and carrying the licence, `cosim build`
writing FMUs into the working folder's fmus/ (never into site-packages), and
`cosim run liver-scan --use fmu` finding them; the sdist carries the licence too."""
import os
import shutil
import subprocess
import sys
import sysconfig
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
    assert meta["license"] == "BSD-3-Clause" and meta["license-files"] == ["LICENSE"]
    assert "urls" not in meta                        # no public hosting yet
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("BSD 3-Clause License") and "Copyright (c) 2026, cosim-tissue maintainers" in text
    build = tomllib.loads((ROOT / "pyproject.toml").read_text())["build-system"]["requires"]
    assert "setuptools>=77" in build                 # the first with PEP 639's license fields


def _licence_in(metadata: str):
    """The built metadata names the licence (SPDX) and ships its file."""
    lines = metadata.splitlines()
    assert "License-Expression: BSD-3-Clause" in lines
    assert "License-File: LICENSE" in lines


def _tree_copy(dest: Path) -> Path:
    """The checkout's tracked and untracked files (not the ignored ones) copied to ``dest``."""
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.split()
    for rel in files:
        if (ROOT / rel).is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / rel, dest / rel)
    return dest


@pytest.mark.slow
def test_a_piece_whose_build_fails_keeps_the_stamp_of_what_it_was_built_from(tmp_path):
    src, site = _tree_copy(tmp_path / "src"), tmp_path / "site"
    suffix = sysconfig.get_config_var("EXT_SUFFIX")

    def install():
        # pip builds in the tree's build/ folder, which the second install finds filled by the first
        r = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--upgrade",
                            "--target", str(site), str(src)], capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr[-2000:]    # the pieces are optional: a failure warns

    def stamp():
        so = site / "cosim" / "fmi" / f"cosim_law_call{suffix}"
        return so.with_name(so.name + ".sha1").read_text().strip()

    def digest():
        r = subprocess.run([sys.executable, "-c", "from cosim.fmi.runtime import source_digest;"
                            "print(source_digest('law_call.c'))"], cwd=tmp_path, capture_output=True,
                           text=True, timeout=120, check=True, env=dict(os.environ, PYTHONPATH=str(site)))
        return r.stdout.strip()

    install()
    assert stamp() == digest()
    c = src / "cosim" / "fmi" / "native" / "law_call.c"
    c.write_text(c.read_text() + "\nthis is not C;\n")
    install()
    # the installed .so is the first build's, left in build/: its stamp says so, so the runtime
    # compiles the piece anew on first use (and reports why it cannot) instead of loading it
    assert stamp() != digest()


@pytest.mark.slow
@pytest.mark.fmu
def test_installed_package_builds_into_the_working_folder(tmp_path):
    site, src = tmp_path / "site", _tree_copy(tmp_path / "src")
    # a piece left in the tree by an earlier editable build of other sources
    stale = src / "cosim" / "fmi" / f"cosim_law_call{sysconfig.get_config_var('EXT_SUFFIX')}"
    stale.write_bytes(b"built from other sources")
    p = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site),
                        str(src)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    # the install stamps what it built, not a piece it found in the tree
    assert not stale.with_name(stale.name + ".sha1").exists()
    assert list(site.glob("cosim/fmi/cosim_law_call*.so.sha1"))
    work = tmp_path / "work"
    work.mkdir()
    env = dict(os.environ, PYTHONPATH=str(site))   # the installed copy, not the checkout

    def cosim(*args):
        r = subprocess.run([sys.executable, "-m", "cosim", *args], capture_output=True, text=True,
                           cwd=work, env=env, timeout=600)
        assert r.returncode == 0, r.stderr[-3000:]
        return r.stdout

    where = subprocess.run([sys.executable, "-c", "import cosim; print(cosim.__file__)"], env=env,
                           cwd=work, capture_output=True, text=True, timeout=120).stdout.strip()
    assert where.startswith(str(site)), where
    info = next(site.glob("cosim_tissue-*.dist-info"))
    _licence_in((info / "METADATA").read_text())
    assert (info / "licenses" / "LICENSE").read_bytes() == (ROOT / "LICENSE").read_bytes()
    out = cosim("build", "PlantPanda", "Controller", "--no-warm")
    assert f"built {work / 'fmus' / 'PlantPanda.fmu'}" in out
    assert not list(site.rglob("*.fmu"))                 # nothing written into the installation
    out = cosim("run", "liver-scan", "--use", "fmu", "--stop-time", "0.05", "-q", "--no-criteria")
    assert out.strip().endswith(f"report: {Path('reports') / 'liver-scan' / 'report.html'}")
    prov = (work / "reports" / "liver-scan" / "provenance.json").read_text()
    assert str(work / "fmus" / "PlantPanda.fmu") in prov


@pytest.mark.slow
def test_sdist_carries_the_licence(tmp_path):
    import tarfile

    # the backend the build-system table asks for, called through its PEP 517 hook
    tools = tmp_path / "tools"
    p = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--target", str(tools),
                        *tomllib.loads((ROOT / "pyproject.toml").read_text())["build-system"]["requires"]],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    out = tmp_path / "dist"
    out.mkdir()
    p = subprocess.run([sys.executable, "-c", "import sys, setuptools.build_meta as b; "
                        "print(b.build_sdist(sys.argv[1]))", str(out)], cwd=ROOT, capture_output=True,
                       text=True, timeout=300, env=dict(os.environ, PYTHONPATH=str(tools)))
    assert p.returncode == 0, p.stderr[-2000:]
    sdist = out / p.stdout.strip().splitlines()[-1]
    with tarfile.open(sdist) as tar:
        top = sdist.name[:-len(".tar.gz")]
        names = tar.getnames()
        assert f"{top}/LICENSE" in names
        _licence_in(tar.extractfile(f"{top}/PKG-INFO").read().decode())
