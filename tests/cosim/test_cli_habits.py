"""The command line's habits: "did you mean" for a scenario name, a missing FMU's error naming
`cosim build` and the path it writes, progress bars on a terminal (one without a window size
too), library logs quiet unless -v, the set-up's stages on one line each, and the README's
scenario list equal to `cosim list`."""
from __future__ import annotations

import logging
import os
import pty
import select
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cosim.cli import main

ROOT = Path(__file__).resolve().parents[2]
TWO_MASS = str(ROOT / "examples" / "two-mass.yaml")


def test_a_misspelt_scenario_gets_did_you_mean(capsys):
    assert main(["run", "liver-scn"]) == 2
    err = capsys.readouterr().err
    assert "unknown scenario 'liver-scn'; did you mean 'liver-scan'?" in err
    assert main(["run", "zzz-nothing"]) == 2
    err = capsys.readouterr().err
    assert "did you mean" not in err and "known: case1, case2, liver-scan, liver-scan-franka, paper-sec5" in err


def test_a_missing_fmu_names_cosim_build_and_the_path_it_writes(capsys, monkeypatch, tmp_path):
    from cosim.paths import fmu_build_dir

    monkeypatch.chdir(tmp_path)             # a checkout without built FMUs, run elsewhere
    missing = tmp_path / "none" / "fmus"
    monkeypatch.setattr("cosim.paths.fmu_build_dir", lambda: missing)
    monkeypatch.setattr("cosim.components.ROOT", tmp_path / "none")
    assert main(["run", "case2", "--use", "fmu", "--stop-time", "0.01", "--no-prediction"]) == 2
    err = capsys.readouterr().err
    assert f"run `cosim build`, which writes {missing / 'PlantProbe.fmu'}" in err
    assert "cosim/scenarios/fmus" not in err
    # an FMU cosim build does not make: where it writes the others, and to give this one's path
    assert main(["run", "case2", "--use", "fmu", "--set", "components.plant.fmu=fmus/Mine.fmu",
                 "--stop-time", "0.01", "--no-prediction"]) == 2
    err = capsys.readouterr().err
    assert "give the path of this one" in err and f"into {missing}" in err
    assert fmu_build_dir() is not None


def _under_pty(args: list[str], timeout: float = 240.0) -> str:
    """Run ``args`` with stdin, stdout and stderr on a pseudo-terminal that has no window size
    (as under `script` or a CI runner's pty); its output."""
    master, slave = pty.openpty()
    p = subprocess.Popen(args, stdin=slave, stdout=slave, stderr=slave, cwd=ROOT, close_fds=True)
    os.close(slave)
    out, t0 = b"", time.time()
    while time.time() - t0 < timeout:
        ready, _, _ = select.select([master], [], [], 0.2)
        if ready:
            try:
                chunk = os.read(master, 65536)
            except OSError:
                break
            if not chunk:
                break
            out += chunk
        elif p.poll() is not None:
            break
    p.wait(timeout=30)
    os.close(master)
    return out.decode(errors="replace")


def test_progress_bars_on_a_terminal_without_a_window_size(tmp_path):
    cosim = [sys.executable, "-m", "cosim.cli"]
    out = _under_pty(cosim + ["run", TWO_MASS, "--stop-time", "0.5", "--out", str(tmp_path / "r")])
    assert "0.500/0.500 s" in out or "100%" in out, out[-2000:]
    quiet = _under_pty(cosim + ["run", TWO_MASS, "--stop-time", "0.5", "-q", "--out", str(tmp_path / "q")])
    assert "%|" not in quiet
    out = _under_pty(cosim + ["sweep", TWO_MASS, "--grid", "components.mass1.parameters.m=1,2",
                              "--stop-time", "0.05", "--workers", "1", "--out", str(tmp_path / "s")])
    assert "/2 [" in out and "run/s" in out, out[-2000:]
    # no terminal, no bar: the lines a log keeps
    p = subprocess.run(cosim + ["run", TWO_MASS, "--stop-time", "0.5", "--out", str(tmp_path / "n")],
                       cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert p.returncode == 0 and "%|" not in p.stderr


def test_library_logs_are_quiet_unless_verbose(monkeypatch):
    from cosim.cli.conventions import LIBRARY_LOGGERS, configure_logging

    monkeypatch.delenv("DASK_LOGGING__DISTRIBUTED", raising=False)
    configure_logging("warning", 0)
    assert all(logging.getLogger(n).level == logging.WARNING for n in LIBRARY_LOGGERS)
    assert os.environ["DASK_LOGGING__DISTRIBUTED"] == "warning"
    configure_logging("warning", 1)
    assert logging.getLogger("distributed").level == logging.INFO
    assert os.environ["DASK_LOGGING__DISTRIBUTED"] == "info"
    configure_logging("warning", 0)


@pytest.mark.parametrize("verbose", [[], ["-v"]])
def test_a_dask_sweep_prints_the_sweeps_lines_only(tmp_path, verbose):
    pytest.importorskip("distributed")
    p = subprocess.run([sys.executable, "-m", "cosim.cli", *verbose, "sweep", TWO_MASS, "--grid",
                        "components.mass1.parameters.m=1,2", "--backend", "dask", "--workers", "1",
                        "--stop-time", "0.05", "--out", str(tmp_path / "d")],
                       cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    lines = (p.stdout + p.stderr).splitlines()
    infos = [ln for ln in lines if "distributed" in ln and "INFO" in ln]
    if verbose:
        assert infos                                   # asked for: shown
    else:
        assert infos == [] and len(lines) <= 4, lines


def test_setup_stages_print_one_line_each_and_are_never_silent(tmp_path):
    script = (f". {ROOT / '.ci' / 'stage.sh'}\n"
              "SETUP_HEARTBEAT_S=2 stage 'a long one' sleep 5\n"
              "stage 'a chatty one' bash -c 'for i in 1 2 3; do echo noise $i; done'\n"
              "stage 'a failing one' bash -c 'echo why it failed; exit 3'\n"
              "echo not reached\n")
    p = subprocess.run(["bash", "-c", script], capture_output=True, text=True, timeout=60)
    out = p.stdout.splitlines()
    assert out[0] == "setup: a long one ..." and out[1].startswith("setup: a long one ... still at it after")
    assert out[-1] == "setup: a failing one ..." and "setup: a chatty one done" in p.stdout
    assert "noise" not in p.stdout and "not reached" not in p.stdout
    assert p.returncode == 1 and "a failing one FAILED" in p.stderr and "why it failed" in p.stderr
    setup = (ROOT / ".ci" / "setup").read_text()
    assert "PYTHONWARNINGS=ignore" in setup and "stage " in setup


def test_readme_scenario_list_is_cosim_list():
    from cosim.cli.scenarios import scenario_lines

    readme = (ROOT / "README.md").read_text()
    block = readme.split("<!-- cosim list -->")[1].split("<!-- end cosim list -->")[0]
    listed = [ln for ln in block.splitlines() if ln and not ln.startswith("```")]
    assert listed == scenario_lines()
    assert len(listed) == len(list((ROOT / "cosim" / "scenarios").glob("*.yaml")))
