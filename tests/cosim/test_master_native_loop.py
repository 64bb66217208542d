"""The fixed-step loop in C (cosim/master/native_loop.py) against the master's Python loop.

Every component an FMU on the C call path or an in-process block (``src``: both FMUs, both blocks,
or one of each): the loop runs in ``cosim_fmi2_call.run_rows``. Each case is run twice, once in C
and once with the C loop withheld, and must agree bit for bit: the recorded table, the counts, the
held inputs and sample times, the failure (component, time, reason) and the safety events.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml

import cosim.master.fixed_step as fixed_step
import cosim.master.native_loop as native_loop
from cosim.fmi.export import build_fmu
from cosim.fmi.runtime import call_module
from cosim.master import Master
from cosim.scenario.schema import load_scenario
from cosim.system import build_system
from tests.support import first_stderr_line

pytestmark = [pytest.mark.fmu,
              pytest.mark.skipif(call_module() is None, reason="no C compiler: no native call module")]
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def fmus(fmu_dir):
    return {"Faulty": build_fmu("Faulty", "tests.support.blocks:Faulty", {}, fmu_dir),
            "Integrator": build_fmu("Integrator", "benchmarks.trivial:Integrator", {}, fmu_dir),
            "Keeper": build_fmu("Keeper", "tests.support.blocks:Keeper", {}, fmu_dir)}


SOURCES = ["fmu", "block", "mixed"]
BLOCKS = {"Faulty": "tests.support.blocks:Faulty", "Integrator": "benchmarks.trivial:Integrator",
          "Keeper": "tests.support.blocks:Keeper"}


def source(fmus, name, src, first):
    """Component ``name``'s source: its FMU, its block, or (mixed) the block for the first one."""
    block = src == "block" or (src == "mixed" and first)
    return {"block": BLOCKS[name]} if block else {"fmu": str(fmus[name])}


def scenario(tmp_path, fmus, fault="none", fail_at=1.0, stop=0.2, h=0.01, b_multiple=1,
             safety=None, record=("a.y", "b.y"), src="fmu", order=("b", "a"), **ex):
    d = {"system": {"components": {
        "a": {**source(fmus, "Faulty", src, True), "parameters": {"fault": fault, "fail_at": fail_at}},
        "b": {**source(fmus, "Integrator", src, False), "step_multiple": b_multiple,
              "parameters": {"x0": 1.0, "k": -0.5}}},
        "connections": [{"from": "a.y", "to": "b.u"}, {"from": "b.y", "to": "a.u"}],
        "order": list(order)},
        "experiment": {"stop_time": stop, "step_size": h, "master": "gauss-seidel", **ex},
        "record": list(record)}
    if safety is not None:
        d["safety"] = safety
    p = tmp_path / f"s{len(list(tmp_path.iterdir()))}.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


def run(path, native: bool, monkeypatch, progress=None):
    """Master.run on the scenario, in C (native) or with the C loop withheld; returns (result,
    master, number of C loop calls)."""
    calls = [0]
    real = native_loop.runner

    def counted(m):
        r = real(m)
        if r is None:
            return None

        def go(k):
            calls[0] += 1
            return r(k)
        return go

    monkeypatch.setattr(fixed_step, "runner", counted if native else (lambda m: None))
    sc = load_scenario(str(path))
    system = build_system(sc)
    m = Master.from_scenario(sc, system, progress=progress)
    res = m.run()
    return res, m, calls[0]


def same(a, b):
    (ra, ma, ca), (rb, mb, cb) = a, b
    assert ca > 0 and cb == 0                      # the first ran in C, the second in Python
    assert ra.stats() | {"wall_time_s": 0, "realtime_factor": 0} == \
        rb.stats() | {"wall_time_s": 0, "realtime_factor": 0}
    xa, xb = ra.recorder.array(), rb.recorder.array()
    assert xa.shape == xb.shape and xa.tobytes() == xb.tobytes()
    assert np.array(ma.y).tobytes() == np.array(mb.y).tobytes()     # bitwise, NaN included
    assert ma.t == mb.t and ma.steps == mb.steps
    assert ma.t_last == mb.t_last and ma.t_prev == mb.t_prev
    held = lambda m: [np.array(p.held, dtype=float).tobytes() for p in m.plans]   # noqa: E731
    assert held(ma) == held(mb)                                      # bitwise, NaN included
    assert [p.steps for p in ma.plans] == [p.steps for p in mb.plans]
    return ra


@pytest.mark.parametrize("src", SOURCES)
def test_ok_run_is_the_python_loop_bit_for_bit(tmp_path, fmus, monkeypatch, src):
    p = scenario(tmp_path, fmus, stop=0.5, src=src)
    r = same(run(p, True, monkeypatch), run(p, False, monkeypatch))
    assert r.status == "ok" and r.steps == 50 and r.recorder.rows == 51
    x = r.recorder.array()
    assert x[-1, 0] == pytest.approx(0.5) and np.ptp(x[:, 2]) > 0.01   # b.y moved


@pytest.mark.parametrize("src", ["fmu", "block"])
def test_inputs_written_leave_the_floats_a_block_keeps_unchanged(tmp_path, fmus, monkeypatch, src):
    """The loop writes a block's inputs into its values (the FMU's fmi2SetReal or the block's list)
    in place where the list alone holds a float; a float the block also holds is replaced."""
    d = {"system": {"components": {
        "k": {**source(fmus, "Keeper", src, True)},
        "b": {**source(fmus, "Integrator", src, False), "parameters": {"x0": 1.0, "k": -0.5}}},
        "connections": [{"from": "b.y", "to": "k.u"}, {"from": "k.y", "to": "b.u"}],
        "order": ["b", "k"]},
        "experiment": {"stop_time": 0.3, "step_size": 0.01, "master": "gauss-seidel"},
        "record": ["k.y", "k.changed"]}
    p = tmp_path / "keeper.yaml"
    p.write_text(yaml.safe_dump(d))
    r = same(run(p, True, monkeypatch), run(p, False, monkeypatch))
    x = r.recorder.array()
    assert r.status == "ok" and len(set(x[1:, 1])) == 30     # a new input every step
    assert not x[:, 2].any()                                  # and no kept one changed


@pytest.mark.parametrize("src", SOURCES)
@pytest.mark.parametrize("every,multiple", [(3, 1), (1, 2), (4, 3)])
def test_record_every_and_multirate(tmp_path, fmus, monkeypatch, every, multiple, src):
    p = scenario(tmp_path, fmus, stop=0.37, b_multiple=multiple, record_every=every, src=src)
    r = same(run(p, True, monkeypatch), run(p, False, monkeypatch))
    assert r.component_steps["b"] == -(-37 // multiple)


@pytest.mark.parametrize("src", SOURCES)
def test_recorder_chunks_and_progress(tmp_path, fmus, monkeypatch, src):
    """More rows than a recorder chunk (4096), the progress callback at the same times."""
    p = scenario(tmp_path, fmus, stop=9.0, h=0.001, src=src)
    seen_a, seen_b = [], []
    a = run(p, True, monkeypatch, progress=seen_a.append)
    b = run(p, False, monkeypatch, progress=seen_b.append)
    r = same(a, b)
    assert r.recorder.rows == 9001 and len(r.recorder._chunks) == 2
    assert seen_a == seen_b and len(seen_a) == 100


@pytest.mark.parametrize("src", SOURCES)
@pytest.mark.parametrize("order", [("b", "a"), ("a", "b")])
@pytest.mark.parametrize("fault,reason", [("raise", "deliberate failure"),
                                          ("nan", "non-finite output y = nan"),
                                          ("inf", "non-finite output y = inf")])
def test_failures_as_in_python(tmp_path, fmus, monkeypatch, fault, reason, src, order):
    """With a before b, a's NaN reaches b's inputs within the step: b's write refuses it and the
    failure is a's, the NaN's producer."""
    p = scenario(tmp_path, fmus, fault=fault, fail_at=0.05, src=src, order=order)
    r = same(run(p, True, monkeypatch), run(p, False, monkeypatch))
    assert r.status == "failed" and r.failed_component == "a" and reason in r.reason
    assert r.failed_time_s == pytest.approx(0.05)


@pytest.mark.parametrize("src", SOURCES)
@pytest.mark.parametrize("action", ["stop", "retract"])
def test_safety_limits_as_in_python(tmp_path, fmus, monkeypatch, action, src):
    """b.y falls from 1 below 0.9: a stop at once, or a retract (a.fail_at set to 1) for 0.05 s."""
    safety = {"limits": [{"signal": "b.y", "min": 0.9}], "action": action,
              "retract_input": "a.fail_at", "retract_time_s": 0.05}
    p = scenario(tmp_path, fmus, stop=1.0, safety=safety, src=src)
    r = same(run(p, True, monkeypatch), run(p, False, monkeypatch))
    assert r.status == "failed" and r.reason.startswith("safety: b.y")
    ev = r.safety_events
    assert len(ev) == 1 and ev[0]["signal"] == "b.y" and ev[0]["action"] == action
    t_breach = ev[0]["time_s"]
    assert 0.0 < t_breach < 1.0
    assert r.sim_time_s == pytest.approx(t_breach + (0.05 if action == "retract" else 0.0))


@pytest.mark.parametrize("src", SOURCES)
def test_limits_within_bounds_do_not_stop(tmp_path, fmus, monkeypatch, src):
    safety = {"limits": [{"signal": "b.y", "min": 0.0, "max": 1.5}]}
    p = scenario(tmp_path, fmus, stop=0.5, safety=safety, src=src)
    r = same(run(p, True, monkeypatch), run(p, False, monkeypatch))
    assert r.status == "ok" and r.safety_events == []


@pytest.mark.parametrize("src", SOURCES)
def test_python_loop_kept_where_c_cannot_follow(tmp_path, fmus, monkeypatch, src):
    """Jacobi, a step timeout, a wrapped component call: no C loop."""
    for ex in ({"master": "jacobi"}, {"step_timeout_s": 5.0}):
        p = scenario(tmp_path, fmus, src=src, **ex)
        _, _, calls = run(p, True, monkeypatch)
        assert calls == 0, ex
    sc = load_scenario(str(scenario(tmp_path, fmus, src=src)))
    system = build_system(sc)
    try:
        m = Master.from_scenario(sc, system)
        m.initialize()
        assert m.algorithm.plain(m) and native_loop.runner(m) is not None
        c = m.plans[0].comp
        c.do_step = c.do_step          # wrapped on the instance (as instrumentation does)
        assert native_loop.runner(m) is None
    finally:
        system.terminate()


@pytest.mark.parametrize("src", SOURCES)
def test_sigterm_in_the_c_loop_fails_the_run_with_its_rows(tmp_path, fmus, src):
    p = scenario(tmp_path, fmus, stop=1e4, h=0.001, record=["a.y", "b.y"], src=src)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "cosim.cli", "run", str(p), "--out", str(out)],
                            cwd=ROOT, stderr=subprocess.PIPE, text=True)
    first = first_stderr_line(proc)
    assert first.startswith("running"), first
    time.sleep(1.0)
    os.kill(proc.pid, signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1 and "interrupted (SIGTERM)" in err, err
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "failed" and m["reason"] == "interrupted (SIGTERM)" and m["steps"] > 100
    assert pq.read_table(out / "results.parquet").num_rows == m["steps"] + 1


@pytest.mark.parametrize("src", SOURCES)
def test_a_signal_during_the_write_back_waits_for_it(tmp_path, fmus, monkeypatch, src):
    """A SIGTERM whose handler would run between the recorder's rows and the master's count (the
    C loop's write-back) is raised after it: the table keeps one row per counted step."""
    import cosim.cli.run as cli_run
    from cosim.results.recorder import Recorder

    real, sent = Recorder.native_rows, []

    def rows_then_signal(self, n):
        real(self, n)
        if not sent and self.rows > 1000:
            sent.append(self.rows)
            os.kill(os.getpid(), signal.SIGTERM)

    monkeypatch.setattr(Recorder, "native_rows", rows_then_signal)
    p = scenario(tmp_path, fmus, stop=100.0, h=0.001, src=src)
    old = cli_run.install_signal_handlers()
    try:
        res, m, calls = run(p, True, monkeypatch)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        for sig, h in old.items():
            signal.signal(sig, h)
    assert sent and calls >= 1
    assert res.status == "failed" and res.reason == "interrupted (SIGTERM)"
    assert m.recorder.rows == m.steps + 1 >= sent[0]
    # raised in a component's own Python code, the interrupt fails that call mid-sweep
    assert all(m.steps <= n <= m.steps + 1 for n in res.component_steps.values())


@pytest.mark.parametrize("src", SOURCES)
def test_stepping_a_step_at_a_time_is_one_run(tmp_path, fmus, monkeypatch, src):
    """advance(1) over and over (an interactive caller) gives the run's table, in C each time."""
    p = scenario(tmp_path, fmus, stop=0.3, src=src)
    whole, _, _ = run(p, True, monkeypatch)
    sc = load_scenario(str(p))
    system = build_system(sc)
    try:
        m = Master.from_scenario(sc, system)
        m.initialize()
        for _ in range(m.n_steps()):
            m.advance(1)
        assert m._native_loop is not None and m.steps == 30
        assert m.recorder.array().tobytes() == whole.recorder.array().tobytes()
    finally:
        system.terminate()


def test_blocks_stay_in_python_without_the_call_module(tmp_path, fmus, monkeypatch):
    """No C compiler, no call module: in-process blocks run in the Python loop, and the same."""
    p = scenario(tmp_path, fmus, stop=0.3, src="block")
    with_c, _, calls = run(p, True, monkeypatch)
    assert calls > 0
    monkeypatch.setattr(native_loop, "call_module", lambda: None)
    without, _, calls = run(p, True, monkeypatch)
    assert calls == 0
    assert without.recorder.array().tobytes() == with_c.recorder.array().tobytes()
