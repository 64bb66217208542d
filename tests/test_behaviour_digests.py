"""Behaviour held bit for bit: every named scenario and example run to its stop time gives the
results it gave when the digests in ``tests/data/result_digests.json`` were captured.

A change that must not alter results (a restructure, a speed-up) keeps this test green. A change
that alters results on purpose captures the digests anew and says why in its commit::

    .venv/bin/python -m tests.test_behaviour_digests --capture
"""
from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DIGESTS = ROOT / "tests" / "data" / "result_digests.json"
#: label -> scenario (a name, or a path under the repository)
RUNS = {"case1": "case1", "case2": "case2", "liver-scan": "liver-scan", "liver-scan-franka": "liver-scan-franka",
        "paper-sec5": "paper-sec5",
        "two-mass": "examples/two-mass.yaml", "multirate-demo": "examples/multirate-demo.yaml"}


def digest(columns) -> dict:
    """Rows, columns and SHA-256 over every column's name and float64 bytes, in table order."""
    h = hashlib.sha256()
    for name, col in columns.items():
        h.update(name.encode())
        h.update(np.ascontiguousarray(np.asarray(col, dtype=np.float64)).tobytes())
    return {"rows": int(len(columns["time"])), "columns": len(columns), "sha256": h.hexdigest()}


def run_digest(label: str) -> dict:
    import cosim

    scenario = RUNS[label]
    if scenario.endswith(".yaml"):
        scenario = str(ROOT / scenario)
    run = cosim.run(scenario, use="block", criteria=False, prediction=False)
    assert run.status == "ok", run.metrics
    return digest(run.columns)


@pytest.fixture(scope="module")
def captured() -> dict:
    return json.loads(DIGESTS.read_text())


def test_every_named_scenario_has_a_digest(captured):
    import cosim

    assert set(cosim.scenarios()) <= set(captured)


@pytest.mark.parametrize("label", sorted(RUNS))
def test_results_are_bitwise_those_captured(label, captured):
    assert run_digest(label) == captured[label]


def test_a_changed_result_changes_its_digest():
    a = {"time": np.array([0.0, 1.0]), "x": np.array([1.0, 2.0])}
    b = {"time": np.array([0.0, 1.0]), "x": np.array([1.0, np.nextafter(2.0, 3.0)])}
    assert digest(a) != digest(b)
    assert digest(a) == digest({k: v.copy() for k, v in a.items()})


if __name__ == "__main__" and "--capture" in sys.argv:
    DIGESTS.write_text(json.dumps({label: run_digest(label) for label in sorted(RUNS)}, indent=1) + "\n")
    print(f"wrote {DIGESTS}")
