"""The step watchdog's verdict is never lost: a block that swallows StepTimeout (``except
Exception``) and carries on still ends the run as failed, naming the component and the timeout."""
from __future__ import annotations

import json

import pytest
import yaml

from cosim.cli import main


def scenario(tmp_path, fault, timeout):
    d = {"system": {"components": {"a": {"block": "tests.support.blocks:Faulty",
                                         "parameters": {"fault": fault, "fail_at": 0.05}},
                                   "b": {"block": "benchmarks.trivial:Integrator"}},
                    "connections": [{"from": "a.y", "to": "b.u"}, {"from": "b.y", "to": "a.u"}]},
         "experiment": {"stop_time": 0.07, "step_size": 0.01, "step_timeout_s": timeout}}
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


def test_swallowed_step_timeout_fails_the_run(tmp_path):
    out = tmp_path / "out"
    assert main(["run", str(scenario(tmp_path, "swallow", 0.2)), "--out", str(out), "-q"]) == 1
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "failed" and m["failed_component"] == "a"
    assert "step timeout" in m["reason"] and m["failed_time_s"] == pytest.approx(0.05)


def test_slow_step_within_the_timeout_is_ok(tmp_path):
    out = tmp_path / "out"        # the same block, a timeout it never reaches: the run is ok
    assert main(["run", str(scenario(tmp_path, "swallow", 5.0)), "--out", str(out), "-q"]) == 0
    assert json.loads((out / "metrics.json").read_text())["status"] == "ok"


def test_a_process_profiles_after_a_step_timeout(tmp_path):
    """After a run whose watchdog fired, the same process still runs (and profiles) code: the
    watchdog leaves no asynchronous exception and no armed eval breaker behind."""
    import subprocess
    import sys

    s = scenario(tmp_path, "swallow", 0.2)
    code = ("import cProfile, sys\n"
            "from cosim.cli import main\n"
            f"assert main(['run', {str(s)!r}, '--out', {str(tmp_path / 'o')!r}, '-q']) == 1\n"
            "def f():\n    return sum(range(10))\n"
            "pr = cProfile.Profile(); pr.enable(); f(); pr.disable()\n"
            "print('profiled')\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and "profiled" in p.stdout, p.stderr[-500:]
