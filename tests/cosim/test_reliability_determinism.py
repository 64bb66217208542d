"""Same scenario, seed and options -> bitwise identical results: twice in one process, in two
processes, and with the controller as FMU or in-process block (identical metrics and columns)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from cosim.runs import run_scenario
from tests.support import TWO_MASS

ROOT = Path(__file__).resolve().parents[2]
TIMING = ("wall_time_s", "realtime_factor", "setup_wall_s")


def same_data(a, b):
    assert list(a) == list(b)
    bad = [k for k in a if not np.array_equal(a[k], b[k], equal_nan=True)
           or a[k].dtype != b[k].dtype]
    assert not bad, f"columns differ: {bad[:5]}"


def metrics(out):
    m = json.loads((Path(out) / "metrics.json").read_text())
    return {k: v for k, v in m.items() if k not in TIMING}


@pytest.mark.parametrize("name,stop,ov", [
    (TWO_MASS, 1.0, []),
    ("case2", 1.0, []),
    ("case2", 0.5, ["components.plant.parameters.sensor.noise_std=0.2",
                    "components.plant.parameters.sensor.drift_rate=0.05",
                    "components.plant.parameters.sensor.seed=7"]),
    ("liver-scan", 0.2, []),
])
def test_in_process_repeat_is_bitwise_identical(tmp_path, name, stop, ov):
    r1 = run_scenario(name, ov, tmp_path / "a", stop_time=stop, write_report=False)
    r2 = run_scenario(name, ov, tmp_path / "b", stop_time=stop, write_report=False)
    assert r1.status == r2.status == "ok"
    same_data(r1.data(), r2.data())
    assert metrics(tmp_path / "a") == metrics(tmp_path / "b")


def test_across_processes_is_bitwise_identical(tmp_path):
    outs = []
    for k in range(2):
        out = tmp_path / f"p{k}"
        subprocess.run([sys.executable, "-m", "cosim.cli", "run", "case2", "--stop-time", "1",
                        "--no-criteria", "--out", str(out), "-q"], cwd=ROOT, check=True, capture_output=True,
                       timeout=300)
        outs.append(out)
    t0, t1 = (pq.read_table(o / "results.parquet") for o in outs)
    assert t0.schema.names == t1.schema.names
    same_data({n: t0.column(n).to_numpy() for n in t0.schema.names},
              {n: t1.column(n).to_numpy() for n in t1.schema.names})
    assert metrics(outs[0]) == metrics(outs[1])


@pytest.mark.fmu
def test_controller_fmu_and_block_agree_bitwise(tmp_path):
    from cosim.cli.build import build_all

    # --use fmu takes every component that names an FMU from its FMU: build both into tmp_path
    plant, ctrl = build_all(["PlantProbe", "Controller"], tmp_path / "fmus")
    ov = [f"components.plant.fmu={plant}", f"components.controller.fmu={ctrl}"]
    rp = run_scenario("case2", ov, tmp_path / "py", stop_time=1, controller="python", write_report=False)
    rf = run_scenario("case2", ov, tmp_path / "fmu", stop_time=1, controller="fmu", write_report=False)
    assert rp.status == rf.status == "ok"
    same_data(rp.data(), rf.data())
    assert metrics(tmp_path / "py") == metrics(tmp_path / "fmu")
