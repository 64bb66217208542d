"""The master with FMU components (pythonfmu shells of the mock blocks under fmpy)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from cosim.fmi.export import build_fmu
from cosim.master import Master
from cosim.runs import run_scenario
from cosim.scenario.schema import load_scenario
from cosim.system import build_system
from tests.support import TWO_MASS

pytestmark = pytest.mark.fmu
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def fmus(fmu_dir):
    blocks = {"Integrator": "benchmarks.trivial", "Mass": "demoblocks", "SpringMass": "demoblocks",
              "Failing": "tests.support.blocks", "Gain": "tests.support.blocks"}
    return {n: build_fmu(n, f"{mod}:{n}", {}, fmu_dir) for n, mod in blocks.items()}


def two_mass_fmu(tmp_path, fmus, extra=""):
    p = tmp_path / "tm.yaml"
    p.write_text(f"""
name: two-mass-fmu
system:
  components:
    mass1:
      fmu: {fmus['Mass']}
      block: demoblocks:Mass
      parameters: {{m: 1.0, k: 10.0, c: 0.1, x0: 0.1, substeps: 4}}
    spring:
      fmu: {fmus['SpringMass']}
      use: fmu
      parameters: {{kc: 20.0, k: 10.0, c: 0.1, d0: -0.1, substeps: 4}}
  connections:
    - {{from: spring.F, to: mass1.F}}
    - {{from: mass1.v, to: spring.v_in}}
  bonds:
    - {{force: spring.F, velocity: mass1.v, name: coupling}}
experiment: {{stop_time: 0.5, step_size: 0.01, master: jacobi{extra}}}
""")
    return p


def test_fmu_run_equals_block_run_bitwise(tmp_path, fmus):
    p = two_mass_fmu(tmp_path, fmus)
    a = run_scenario(p, controller="fmu")
    b = run_scenario(TWO_MASS, {"experiment.stop_time": 0.5, "experiment.master": "jacobi",
                                  "components.mass1.parameters.substeps": 4,
                                  "components.spring.parameters.substeps": 4}, step_size=0.01)
    assert a.status == b.status == "ok"
    da, db = a.data(), b.data()
    for col in ("mass1.x", "mass1.v", "spring.F", "spring.x"):
        assert np.array_equal(da[col], db[col]), col
    assert a.energy_residual_J == b.energy_residual_J


def test_controller_option_selects_the_source(tmp_path, fmus):
    p = two_mass_fmu(tmp_path, fmus)
    sc = load_scenario(p)
    s_fmu = build_system(sc, prefer="fmu")
    s_py = build_system(sc, prefer="block")
    try:
        assert s_fmu.components["mass1"].kind == "fmu" and s_py.components["mass1"].kind == "block"
        assert s_py.components["spring"].kind == "fmu"      # only an fmu source given
    finally:
        s_fmu.terminate()
        s_py.terminate()


def test_rollback_restores_bitwise_fmu(tmp_path, fmus):
    sc = load_scenario(two_mass_fmu(tmp_path, fmus))
    m = Master.from_scenario(sc, build_system(sc, prefer="fmu"))
    try:
        m.initialize()
        m.advance(10)
        s = m.save_state()
        m.advance(20)
        y1 = list(m.y)
        m.restore_state(s)
        m.advance(20)
        assert m.y == y1
        m.free_state(s)
    finally:
        m.system.terminate()


def test_adaptive_with_fmus_uses_state_rollback(tmp_path, fmus):
    p = two_mass_fmu(tmp_path, fmus, ", adaptive: {enabled: true, tolerance: 1.0e-3, h_max: 0.1}")
    a = run_scenario(p, step_size=0.001, controller="fmu")
    b = run_scenario(p, step_size=0.001, controller="python")
    assert a.status == "ok" and a.adaptive and a.rejected_steps == b.rejected_steps
    assert np.array_equal(a.data()["mass1.x"], b.data()["mass1.x"])


@pytest.mark.parametrize("adaptive", [False, True])
def test_do_step_promises_no_rollback_only_when_none_can_come(tmp_path, fmus, adaptive):
    """doStep's noSetFMUStatePriorToCurrentPoint is true for a fixed-step run and false for the
    adaptive one, which rolls rejected steps back with setFMUstate."""
    extra = ", adaptive: {enabled: true, tolerance: 1.0e-3, h_max: 0.1}" if adaptive else ""
    sc = load_scenario(two_mass_fmu(tmp_path, fmus, extra))
    system = build_system(sc, prefer="fmu")
    try:
        Master.from_scenario(sc, system)
        assert [c.kind for c in system.components.values()] == ["fmu", "fmu"]
        assert all(c.no_set_prior is (not adaptive) for c in system.components.values())
    finally:
        system.terminate()


def test_many_instances_of_one_fmu(tmp_path, fmus):
    comps = "\n".join(f"    i{j}: {{fmu: {fmus['Integrator']}, parameters: {{x0: {j}.0}}}}"
                      for j in range(4))
    conns = "\n".join(f"    - {{from: i{j}.y, to: i{j + 1}.u}}" for j in range(3))
    p = tmp_path / "chain.yaml"
    p.write_text(f"system:\n  components:\n{comps}\n  connections:\n{conns}\n"
                 f"experiment: {{stop_time: 1.0, step_size: 0.1}}\n")
    r = run_scenario(p)
    assert r.status == "ok" and r.data()["i3.y"][-1] > 3.0


def test_failing_fmu_is_exit_1_with_component_time_and_logged_reason(tmp_path, fmus):
    p = tmp_path / "fail.yaml"
    p.write_text(f"""
system:
  components:
    src: {{fmu: {fmus['Integrator']}, parameters: {{x0: 1.0}}}}
    f: {{fmu: {fmus['Failing']}, parameters: {{fail_at: 0.3}}}}
  connections:
    - {{from: src.y, to: f.u}}
experiment: {{stop_time: 1.0, step_size: 0.1}}
""")
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "cosim.cli", "run", str(p), "--out", str(out), "-q"],
                       cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 1, r.stderr
    assert "f at t=0.3" in r.stderr and "deliberate failure" in r.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "failed" and m["failed_component"] == "f" and m["failed_time_s"] == pytest.approx(0.3)
    assert "deliberate failure" in m["reason"]
    t = pq.read_table(out / "results.parquet")
    assert t.num_rows == 4 and t.column("time").to_pylist()[-1] == pytest.approx(0.3)


def test_algebraic_loop_from_fmu_model_structure(tmp_path, fmus):
    from cosim.errors import InputError

    p = tmp_path / "loop.yaml"
    p.write_text(f"""
system:
  components:
    g: {{fmu: {fmus['Gain']}}}
    i: {{fmu: {fmus['Integrator']}}}
    h: {{block: tests.support.blocks:Gain}}
  connections:
    - {{from: g.y, to: h.u}}
    - {{from: h.y, to: g.u}}
experiment: {{stop_time: 1.0, step_size: 0.1}}
""")
    with pytest.raises(InputError, match=r"algebraic loop.*g\.u -> g\.y"):
        build_system(load_scenario(p))
    # through the Integrator (no feedthrough, declared in its ModelStructure) there is no loop
    p.write_text(p.read_text().replace("to: h.u}\n    - {from: h.y, to: g.u}",
                                       "to: i.u}\n    - {from: i.y, to: g.u}"))
    s = build_system(load_scenario(p))
    s.terminate()
