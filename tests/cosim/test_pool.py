"""Sweeps on long-lived local workers (cosim/pool.py): runs isolated, crashes and hangs confined."""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from cosim.sweeps import run_sweep
from cosim.sweeps.backends import pool_env
from cosim.sweeps.pool import WorkerPool
from cosim.sweeps.run import resolve_scenario
from tests.support import ROOT

KR = "components.controller.parameters.adapt.K_r"
SEED = "components.plant.parameters.sensor.seed"
#: sensor noise on (a random stream carried from one run to the next would show) and the probe
#: starting at the object, so that the force loop (controller and plant state) acts within 0.3 s
NOISY = ["components.plant.parameters.sensor.noise_std=0.05",
         "components.plant.parameters.probe.position_start[1]=0.31"]

FAULTS = """name: fault-demo
system:
  components:
    src:
      block: benchmarks.trivial:Integrator
      parameters: {x0: 1.0}
    sink:
      block: tests.support.blocks:Faulty
      parameters: {fault: none, fail_at: 0.02}
  connections:
    - {from: src.y, to: sink.u}
experiment: {stop_time: 0.05, step_size: 0.01}
"""


def _data(run_dir: Path) -> dict:
    return pq.read_table(run_dir / "results.parquet").to_pydict()


def _fresh(scenario: str, out: Path, sets: list[str]) -> dict:
    """The same run in a fresh process (the one-run child of the Dask path)."""
    p = subprocess.run([sys.executable, "-m", "cosim.runs.exit", scenario, str(out), *sets],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode in (0, 3), p.stderr
    return _data(out)


def _rows(out: Path) -> dict:
    return {r["run_id"]: r for r in pq.read_table(out / "sweep.parquet").to_pylist()}


def _bitwise_after_other_runs(tmp_path, fixed: list[str]):
    """Four runs in one worker, the last after three with other gains and sensor seeds: the first
    and the last are bitwise the runs of a fresh process (results.parquet holds time and the
    recorded variables: data columns only)."""
    out = tmp_path / "sw"
    r = run_sweep("case2", [f"{SEED}=3,5", f"{KR}=0.35,0.2"], out=out, stop_time=0.3, workers=1,
                    sets=NOISY + fixed, html=False)
    assert r["executed"] == 4 and r["by_status"] == {"ok": 4}
    runs = json.loads((out / "sweep.json").read_text())["runs"]
    first, last = runs[0], runs[-1]
    for run in (first, last):
        sets = [f"{k}={v}" for k, v in run["set"].items()] + NOISY + fixed + ["experiment.stop_time=0.3"]
        fresh = _fresh(resolve_scenario("case2"), tmp_path / f"fresh-{run['id']}", sets)
        pooled = _data(out / "runs" / run["id"])
        assert list(pooled) == list(fresh)
        for col in fresh:
            assert pooled[col] == fresh[col], col     # equal floats, NaN nowhere: bitwise
    # the runs differ from each other, so equality above is not trivial
    a, c = _data(out / "runs" / first["id"]), _data(out / "runs" / last["id"])
    assert a["plant.contact.force_normal"] != c["plant.contact.force_normal"]
    assert a["plant.sensor.force[1]"] != c["plant.sensor.force[1]"]
    assert a["controller.probe.velocity_cmd[1]"] != c["controller.probe.velocity_cmd[1]"]
    return out


def test_worker_runs_are_bitwise_fresh_process_runs_blocks(tmp_path):
    _bitwise_after_other_runs(tmp_path, [])


@pytest.mark.fmu
def test_worker_runs_are_bitwise_fresh_process_runs_fmus(tmp_path, fmu_dir):
    from cosim.cli.build import build_all

    plant, ctrl = build_all(["PlantProbe", "Controller"], fmu_dir)
    out = _bitwise_after_other_runs(tmp_path, ["components.plant.use=fmu",
                                               f"components.plant.fmu={plant}",
                                               "components.controller.use=fmu",
                                               f"components.controller.fmu={ctrl}"])
    for d in (out / "runs").iterdir():       # every run had both components as FMUs
        assert set(json.loads((d / "provenance.json").read_text())["fmus"]) == {"plant", "controller"}


def test_crash_or_hang_kills_only_that_run(tmp_path):
    scen = tmp_path / "fault-demo.yaml"
    scen.write_text(FAULTS)
    out = tmp_path / "sw"
    with WorkerPool(1, cwd=str(ROOT), env=pool_env()) as pool:
        r = run_sweep(str(scen), ["components.sink.parameters.fault=none,exit,segfault,hang,raise,none"],
                        out=out, timeout=3.0, pool=pool, html=False)
        replaced = pool.replaced
    assert r["executed"] == 6 and r["by_status"] == {"ok": 2, "error": 3, "failed": 1}
    assert replaced == 3             # one new worker after each of exit, segfault, hang
    by = {row["components.sink.parameters.fault"]: row for row in _rows(out).values()}
    assert by["none"]["status"] == "ok" and by["none"]["steps"] == 5
    assert by["exit"]["status"] == "error" and by["exit"]["exit_code"] == 70
    assert "exited with code 70" in by["exit"]["error"] and "worker replaced" in by["exit"]["error"]
    assert by["segfault"]["status"] == "error" and by["segfault"]["exit_code"] == -signal.SIGSEGV
    assert "killed by SIGSEGV" in by["segfault"]["error"]
    assert by["hang"]["status"] == "error" and by["hang"]["error"] == "timeout after 3.0 s"
    # a component's exception is an ordinary failed run, in the same worker
    assert by["raise"]["status"] == "failed" and "deliberate failure" in by["raise"]["error"]
    rows = list(_rows(out).values())
    assert rows[-1]["status"] == "ok"     # the run after the faults completes


def test_interrupt_stops_workers_writes_what_completed_and_exits_nonzero(tmp_path):
    scen = tmp_path / "fault-demo.yaml"
    scen.write_text(FAULTS)
    out = tmp_path / "sw"
    p = subprocess.Popen([sys.executable, "-m", "cosim.cli", "sweep", str(scen), "--grid",
                          "components.sink.parameters.fault=none,hang,none", "--workers", "1",
                          "--out", str(out)], cwd=ROOT, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    first = out / "runs"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:       # the first run done: the worker now hangs in the second
        if any((d / "sweep_run.json").is_file() for d in first.glob("*")):
            break
        time.sleep(0.05)
    time.sleep(0.5)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 1 and "interrupted" in err
    rows = list(_rows(out).values())
    assert [r["status"] for r in rows] == ["ok", "missing", "missing"]
    hung = json.loads((out / "runs" / rows[1]["run_id"] / "metrics.json").read_text())
    assert hung["status"] == "running"        # redone on resume
    # no worker is left behind (they run in their own sessions, so Ctrl-C does not reach them)
    time.sleep(0.5)
    assert _workers_here() == []


def _workers_here() -> list[str]:
    """Worker processes started from this worktree (its root is their working directory)."""
    pids = []
    for d in Path("/proc").iterdir():
        try:
            cmd = (d / "cmdline").read_bytes().split(b"\0")
            if b"cosim.sweeps.pool" in cmd and (d / "cwd").resolve() == ROOT.resolve():
                pids.append(d.name)
        except OSError:
            continue
    return pids
