"""A killed run: SIGTERM and SIGINT end it as failed (exit 1) with results; SIGKILL leaves a
readable checkpoint table marked incomplete and no complete-looking results.parquet."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from tests.support import TWO_MASS, first_stderr_line

ROOT = Path(__file__).resolve().parents[2]


def start(out, *extra):
    p = subprocess.Popen([sys.executable, "-m", "cosim.cli", "run", TWO_MASS, "--stop-time", "1e4",
                          "--out", str(out), *extra], cwd=ROOT, stderr=subprocess.PIPE, text=True)
    first = first_stderr_line(p)          # printed once built, just before stepping
    assert first.startswith(f"running {TWO_MASS}"), first
    return p


@pytest.mark.parametrize("sig,word", [(signal.SIGTERM, "SIGTERM"), (signal.SIGINT, "interrupted")])
def test_signal_ends_run_as_failed_with_results(tmp_path, sig, word):
    out = tmp_path / "out"
    p = start(out)
    time.sleep(0.5)
    os.kill(p.pid, sig)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 1, err
    assert word in err and "Traceback" not in err
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "failed" and m["steps"] > 0 and m["failed_time_s"] > 0
    assert word in m["reason"]
    assert pq.read_table(out / "results.parquet").num_rows == m["steps"] + 1
    assert "FAILED" in (out / "report.html").read_text()
    assert not (out / "results.partial.parquet").exists()


@pytest.mark.slow
def test_sigkill_leaves_readable_partial_checkpoint(tmp_path):
    out = tmp_path / "out"
    p = start(out, "--set", "experiment.checkpoint_s=0.2")
    part = out / "results.partial.parquet"
    deadline = time.monotonic() + 60
    while not part.is_file() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.3)
    os.kill(p.pid, signal.SIGKILL)
    p.communicate(timeout=60)
    assert p.returncode == -signal.SIGKILL
    table = pq.read_table(part)                   # atomic rename: never half-written
    assert table.num_rows > 0
    assert json.loads(table.schema.metadata[b"cosim.incomplete"]) is True
    assert not (out / "results.parquet").exists()
    assert json.loads((out / "metrics.json").read_text()) == {"status": "running"}   # visibly incomplete


@pytest.mark.fmu
def test_sigterm_inside_an_fmu_is_reported_as_the_interrupt(tmp_path):
    """The signal may land in a pythonfmu FMU's Python code: the FMU's failed call is then reported
    as the interrupt, not as a component failure."""
    import yaml

    from cosim.fmi.export import build_fmu

    fmu = build_fmu("Faulty", "tests.support.blocks:Faulty", {}, tmp_path / "fmus")
    d = {"system": {"components": {"a": {"fmu": str(fmu), "parameters": {"fault": "none"}},
                                   "b": {"block": "benchmarks.trivial:Integrator"}},
                    "connections": [{"from": "a.y", "to": "b.u"}, {"from": "b.y", "to": "a.u"}]},
         "experiment": {"stop_time": 1e4, "step_size": 0.001}}
    sc = tmp_path / "s.yaml"
    sc.write_text(yaml.safe_dump(d))
    out = tmp_path / "out"
    p = subprocess.Popen([sys.executable, "-m", "cosim.cli", "run", str(sc), "--out", str(out)],
                         cwd=ROOT, stderr=subprocess.PIPE, text=True)
    assert first_stderr_line(p).startswith("running")
    time.sleep(0.5)
    os.kill(p.pid, signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 1 and "interrupted (SIGTERM)" in err, err
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "failed" and m["reason"] == "interrupted (SIGTERM)"
    assert pq.read_table(out / "results.parquet").num_rows == m["steps"] + 1
