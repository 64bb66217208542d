"""One validated path to the output folder: an unusable --out is bad input (exit 2) found before
anything runs, a folder in use is refused (exit 2, lock), and a scenario name cannot move the
default folder out of reports/."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

import cosim.system as system_mod
from cosim.cli import main
from cosim.errors import InputError
from cosim.results.out_folder import LOCK_NAME, RunFolder, default_out
from tests.support import TWO_MASS, first_stderr_line

ROOT = Path(__file__).resolve().parents[2]
SHORT = ["--stop-time", "0.05", "-q"]


@pytest.fixture
def never_built(monkeypatch):
    """Fail the test if the system is built: a bad --out must be found first."""
    def boom(*a, **k):
        raise AssertionError("the system was built before --out was checked")
    monkeypatch.setattr(system_mod, "build_system", boom)


def bad_outs(tmp_path):
    f = tmp_path / "a-file"
    f.write_text("x")
    outs = {"existing file": f, "dev-null": Path("/dev/null"), "below a file": f / "sub",
            "over-long name": tmp_path / ("x" * 300), "over-long path": tmp_path / "/".join(["y" * 200] * 30)}
    if os.geteuid() != 0:                 # root writes into read-only folders anyway
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        outs["read-only folder"] = ro / "out"
    return outs


def test_unusable_out_is_bad_input_before_building(tmp_path, never_built, capsys):
    for what, out in bad_outs(tmp_path).items():
        assert main(["run", TWO_MASS, "--out", str(out), *SHORT]) == 2, what
        err = capsys.readouterr().err
        assert err.startswith("error: --out") and "Traceback" not in err and err.count("\n") == 1, err
    with pytest.raises(InputError, match="NUL"):      # (argv cannot carry one; the API can)
        RunFolder.open(str(tmp_path) + "/a\x00b")


def test_second_run_into_a_folder_in_use_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    held = RunFolder.open(out)
    try:
        assert main(["run", TWO_MASS, "--out", str(out), *SHORT]) == 2
        assert "in use by another run (process" in capsys.readouterr().err
        assert not (out / "metrics.json").exists()          # nothing of the holder's touched
    finally:
        held.release()
    assert main(["run", TWO_MASS, "--out", str(out), *SHORT]) == 0   # free again
    assert json.loads((out / "metrics.json").read_text())["status"] == "ok"


def test_concurrent_cli_runs_do_not_interleave(tmp_path):
    out = tmp_path / "out"
    a = subprocess.Popen([sys.executable, "-m", "cosim.cli", "run", TWO_MASS, "--stop-time", "1e4",
                          "--out", str(out)], cwd=ROOT, stderr=subprocess.PIPE, text=True)
    assert first_stderr_line(a).startswith("running")
    b = subprocess.run([sys.executable, "-m", "cosim.cli", "run", TWO_MASS, "--stop-time", "0.05",
                        "--out", str(out), "-q"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    a.send_signal(signal.SIGTERM)
    a.communicate(timeout=60)
    assert b.returncode == 2 and "in use by another run" in b.stderr
    assert a.returncode == 1
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "failed" and "SIGTERM" in m["reason"]     # a's record, whole


def test_the_lock_is_released_when_the_holder_dies(tmp_path):
    out = tmp_path / "out"
    subprocess.run([sys.executable, "-c", "import os, sys; from cosim.results.out_folder import "
                    "RunFolder; RunFolder.open(sys.argv[1]); os._exit(0)", str(out)], check=True,
                   timeout=120)
    assert (out / LOCK_NAME).is_file()
    RunFolder.open(out).release()                      # the kernel dropped the dead holder's lock


@pytest.mark.parametrize("name", ["/abs/dir", "../../x", "..", "a/b", "", " x", "a\\b", "n\x00"])
def test_scenario_name_cannot_leave_the_runs_folder(tmp_path, name, monkeypatch, capsys):
    if name == "":
        assert default_out(name) == Path("reports/run")
        return
    with pytest.raises(InputError, match="not a plain folder name"):
        default_out(name)
    d = yaml.safe_load(Path(TWO_MASS).read_text())
    d["name"] = name
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(d))
    monkeypatch.chdir(tmp_path)
    rc = main(["run", str(p), *SHORT])
    assert rc == 2, capsys.readouterr()
    assert not (tmp_path / "reports").exists() and not Path("/abs").exists()


def test_plain_scenario_name_is_the_default_folder(tmp_path, monkeypatch):
    d = yaml.safe_load(Path(TWO_MASS).read_text())
    d["name"] = "my-run.1"
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(d))
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(p), *SHORT]) == 0
    assert (tmp_path / "reports" / "my-run.1" / "results.parquet").is_file()


def test_scenario_name_cannot_leave_the_sweeps_folder(tmp_path, monkeypatch):
    d = yaml.safe_load(Path(TWO_MASS).read_text())
    d["name"] = "../../escaped"
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(d))
    monkeypatch.chdir(tmp_path)
    assert main(["sweep", str(p), "--grid", "experiment.stop_time=0.01,0.02"]) == 2
    assert not (tmp_path.parent / "escaped").exists()


def test_rerun_clears_debris_and_the_previous_provenance(tmp_path, monkeypatch):
    import cosim.results.provenance as provenance

    out = tmp_path / "out"
    assert main(["run", TWO_MASS, "--out", str(out), *SHORT]) == 0
    assert (out / "provenance.json").is_file()
    (out / ".results.parquet.123.abc.part").write_text("half")     # a killed writer's debris
    (out / "results.parquet.part").write_text("half")
    monkeypatch.setattr(provenance, "write_provenance", lambda *a, **k: None)
    assert main(["run", TWO_MASS, "--out", str(out), *SHORT]) == 0
    assert not (out / "provenance.json").exists()                   # not the previous run's
    assert not [p for p in os.listdir(out) if p.endswith(".part")]
