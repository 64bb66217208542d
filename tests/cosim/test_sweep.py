"""cosim sweep: grid and Monte-Carlo runs on Dask, failures recorded, resume, Parquet + HTML."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from cosim.sweeps import backends, make_runs, parse_grid, run_sweep
from cosim.errors import InputError
from tests.support import TWO_MASS

ROOT = Path(__file__).resolve().parents[2]
K = "components.mass1.parameters.k"
SUB = "components.spring.parameters.substeps"

FAILING = """name: fail-demo
system:
  components:
    src:
      block: benchmarks.trivial:Integrator
      parameters: {x0: 1.0}
    sink:
      block: tests.support.blocks:Failing
      parameters: {fail_at: 10.0}
  connections:
    - {from: src.y, to: sink.u}
experiment: {stop_time: 0.1, step_size: 0.01}
"""


@pytest.fixture(scope="module")
def client():
    from dask.distributed import Client, LocalCluster

    cluster = LocalCluster(processes=True, n_workers=2, threads_per_worker=1,
                           dashboard_address=":0", silence_logs=40)
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


def test_grid_2x2_parquet_report_and_resume(tmp_path, client):
    out = tmp_path / "sw"
    grid = [f"{K}=5,10", f"{SUB}=2,4"]
    r = run_sweep(TWO_MASS, grid, out=out, stop_time=0.05, client=client)
    assert r["runs"] == 4 and r["executed"] == 4 and r["skipped"] == 0
    assert r["by_status"] == {"ok": 4}
    t = pq.read_table(out / "sweep.parquet")
    assert t.num_rows == 4
    cols = set(t.column_names)
    assert {"run_id", K, SUB, "status", "exit_code", "error"} <= cols
    for k in ("status", "wall_time_s", "realtime_factor", "steps", "force_rms_error_N",
              "max_contact_force_N", "po_energy_J"):
        assert k in cols
    rows = t.to_pylist()
    assert sorted((row[K], row[SUB]) for row in rows) == [(5, 2), (5, 4), (10, 2), (10, 4)]
    assert all(row["steps"] == 50 for row in rows)
    index = json.loads((out / "sweep.json").read_text())
    assert index["grid"] == grid and len(index["runs"]) == 4
    html = (out / "sweep.html").read_text()
    assert "Plotly" in html and "<script src=" not in html      # plotly.js inline, nothing external
    # resume: everything complete, nothing executed
    r2 = run_sweep(TWO_MASS, grid, out=out, stop_time=0.05, client=client)
    assert r2["executed"] == 0 and r2["skipped"] == 4
    # one run's metrics lost: exactly that one is executed again
    victim = out / "runs" / index["runs"][2]["id"] / "metrics.json"
    victim.unlink()
    r3 = run_sweep(TWO_MASS, grid, out=out, stop_time=0.05, client=client)
    assert r3["executed"] == 1 and r3["skipped"] == 3 and victim.is_file()
    assert pq.read_table(out / "sweep.parquet").num_rows == 4


def test_failures_are_recorded_with_error(tmp_path, client):
    scen = tmp_path / "fail-demo.yaml"
    scen.write_text(FAILING)
    out = tmp_path / "sw"
    r = run_sweep(str(scen), ["components.sink.parameters.fail_at=0.05,10",
                                "experiment.step_size=0.01,-1"], out=out, client=client, html=True)
    assert r["executed"] == 4
    rows = {(row["components.sink.parameters.fail_at"], row["experiment.step_size"]): row
            for row in pq.read_table(out / "sweep.parquet").to_pylist()}
    ok = rows[(10, 0.01)]
    assert ok["status"] == "ok" and ok["exit_code"] == 0 and ok["error"] is None
    failed = rows[(0.05, 0.01)]
    assert failed["status"] == "failed" and failed["exit_code"] == 1
    assert "deliberate failure" in failed["error"]
    for fa in (0.05, 10):
        bad = rows[(fa, -1)]
        assert bad["status"] == "bad-input" and bad["exit_code"] == 2
        assert "step_size" in bad["error"]
    assert (out / "sweep.html").is_file()


def test_monte_carlo_reproducible_for_a_seed():
    ps = parse_grid([f"{K}=5:15", "components.plant.parameters.sensor.seed=0:100"], ranges=True)
    a = make_runs(ps, samples=6, seed=42)
    b = make_runs(ps, samples=6, seed=42)
    c = make_runs(ps, samples=6, seed=43)
    assert a == b and a != c
    assert len({r["id"] for r in a}) == 6
    for r in a:
        assert 5 <= r["values"][K] <= 15
        s = r["values"]["components.plant.parameters.sensor.seed"]
        assert isinstance(s, int) and 0 <= s <= 100


def test_grid_is_cartesian_product():
    runs = make_runs(parse_grid([f"{K}=1,2,3", f"{SUB}=4,5"]))
    assert len(runs) == 6
    assert {(r["values"][K], r["values"][SUB]) for r in runs} == {(a, b) for a in (1, 2, 3) for b in (4, 5)}


@pytest.mark.parametrize("spec,ranges", [("nokey", False), ("=1,2", False), ("a.b=", False),
                                         ("a.b=1,,2", False), ("a.b=1:2", False),
                                         ("a.b=3:1", True), ("a.b=x:y", True)])
def test_bad_grid_spec_raises_naming_it(spec, ranges):
    with pytest.raises(InputError, match="--grid"):
        ps = parse_grid([spec], ranges=ranges)
        make_runs(ps)


def _cosim(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "cosim.cli", *args], capture_output=True, text=True,
                          cwd=ROOT, timeout=timeout)


def test_cli_bad_grid_exit_2_names_the_spec(tmp_path):
    p = _cosim("sweep", TWO_MASS, "--grid", "components.mass1.parameters.k", "--out", str(tmp_path / "x"))
    assert p.returncode == 2
    assert "components.mass1.parameters.k" in p.stderr and "Traceback" not in p.stderr
    p = _cosim("sweep", TWO_MASS, "--grid", "experiment.step_size=1:2", "--out", str(tmp_path / "x"))
    assert p.returncode == 2 and "experiment.step_size=1:2" in p.stderr
    p = _cosim("sweep", TWO_MASS, "--samples", "3", "--grid", "experiment.step_size=0.1,0.2",
               "--out", str(tmp_path / "x"))
    assert p.returncode == 2 and "low:high" in p.stderr


@pytest.mark.slow
def test_cli_sweep_prints_summary(tmp_path):
    p = _cosim("sweep", TWO_MASS, "--grid", f"{K}=5,10", "--stop-time", "0.02", "--workers", "1",
               "--out", str(tmp_path / "cli"))
    assert p.returncode == 0, p.stderr
    assert "2 runs (2 executed, 0 skipped as complete): 2 ok" in p.stdout
    assert pq.read_table(tmp_path / "cli" / "sweep.parquet").num_rows == 2


@pytest.mark.slow
def test_cli_sweep_on_an_existing_scheduler(tmp_path):
    """--scheduler ADDRESS: the runs go to a cluster started outside (dask scheduler + worker)."""
    import time

    dask = str(Path(sys.executable).with_name("dask"))
    sf = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([dask, "scheduler", "--scheduler-file", str(sf), "--port", "0",
                               "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for _ in range(300):
            if sf.is_file() and sf.stat().st_size:
                break
            time.sleep(0.1)
        address = json.loads(sf.read_text())["address"]
        procs.append(subprocess.Popen([dask, "worker", address, "--nworkers", "1", "--nthreads", "1",
                                       "--no-dashboard"], stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL))
        p = _cosim("sweep", TWO_MASS, "--grid", f"{K}=5,10", "--stop-time", "0.02",
                   "--scheduler", address, "--out", str(tmp_path / "ext"))
        assert p.returncode == 0, p.stderr
        assert "2 runs (2 executed, 0 skipped as complete): 2 ok" in p.stdout
        assert json.loads((tmp_path / "ext" / "sweep.json").read_text())["scheduler"] == address
        assert pq.read_table(tmp_path / "ext" / "sweep.parquet").column("status").to_pylist() == ["ok", "ok"]
    finally:
        for pr in reversed(procs):
            pr.terminate()
            pr.wait(timeout=30)


@pytest.mark.parametrize("address", ["nonsense", "tcp://127.0.0.1:1"])
def test_unreachable_scheduler_is_an_input_error(tmp_path, monkeypatch, address):
    monkeypatch.setattr(backends, "SCHEDULER_TIMEOUT_S", 1.0)
    with pytest.raises(InputError, match=r"--scheduler .*cannot connect"):
        run_sweep(TWO_MASS, [f"{K}=5"], out=tmp_path / "x", scheduler=address, html=False)


@pytest.mark.parametrize("backend", ["pool", "dask"])
def test_a_relative_out_from_another_directory_holds_every_run(tmp_path, monkeypatch, backend, client):
    """The workers run in the project's folder: a relative ``--out`` given from elsewhere is the
    caller's, so every run's files land there and the table counts them."""
    monkeypatch.chdir(tmp_path)
    kw = {"client": client} if backend == "dask" else {"workers": 2}
    r = run_sweep(TWO_MASS, [f"{K}=5,10"], out=Path("sw"), stop_time=0.05, html=False,
                  backend=backend, **kw)
    assert r["by_status"] == {"ok": 2}
    runs = sorted((tmp_path / "sw" / "runs").iterdir())
    assert len(runs) == 2 and all((d / "metrics.json").is_file() for d in runs)
    rows = pq.read_table(tmp_path / "sw" / "sweep.parquet").to_pylist()
    assert [row["status"] for row in rows] == ["ok", "ok"] and all(row["steps"] > 0 for row in rows)
    assert not (ROOT / "sw").exists()
