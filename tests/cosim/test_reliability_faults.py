"""Faults end a run as failed (exit 1), naming component and time, with readable results.

Matrix: {in-process block, pythonfmu FMU} x {doStep raises, NaN output, inf output, hang in sleeps,
busy loop} x {gauss-seidel, jacobi}; plus a consumer whose setReal raises, the stale-file and
checkpoint behaviour of the run folder.
"""
from __future__ import annotations

import json

import pyarrow.parquet as pq
import pytest
import yaml

from cosim.cli import main
from cosim.master import Master
from cosim.runs import run_scenario
from cosim.system import Connection, System
from tests.support import TWO_MASS

FAULTS = ("raise", "nan", "inf", "hang", "spin")


@pytest.fixture(scope="module")
def faulty_fmu(tmp_path_factory):
    from cosim.fmi.export import build_fmu

    return build_fmu("Faulty", "tests.support.blocks:Faulty", {}, tmp_path_factory.mktemp("faulty"))


def scenario(tmp_path, fault, src, master, fmu_path=None, **ex):
    a = {"block": "tests.support.blocks:Faulty"} if src == "block" else {"fmu": str(fmu_path)}
    a["parameters"] = {"fault": fault, "fail_at": 0.05}
    exp = {"stop_time": 0.2, "step_size": 0.01, "master": master, "step_timeout_s": 0.3}
    exp.update(ex)
    d = {"system": {"components": {"a": a, "b": {"block": "benchmarks.trivial:Integrator"}},
                    "connections": [{"from": "a.y", "to": "b.u"}, {"from": "b.y", "to": "a.u"}],
                    "order": ["a", "b"]},
         "experiment": exp, "record": ["a.y", "b.y"]}
    p = tmp_path / f"{fault}-{src}-{master}.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


def check_failed_run(out, component, time_s, reason_part, initialised=True):
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "failed"
    assert m["failed_component"] == component
    assert m["failed_time_s"] == pytest.approx(time_s)
    assert reason_part in m["reason"]
    table = pq.read_table(out / "results.parquet")        # complete file, rows up to the fault
    assert table.num_rows == m["steps"] + 1 or not initialised and table.num_rows == 0
    if initialised:
        assert table.column("time").to_pylist()[-1] == pytest.approx(time_s)
    names = sorted(p.name for p in out.iterdir())
    assert not [n for n in names if n.endswith(".part")] and "results.partial.parquet" not in names
    html = (out / "report.html").read_text()
    assert "FAILED" in html and f"in component {component}" in html
    return m


@pytest.mark.fmu
@pytest.mark.parametrize("master", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("src", ["block", "fmu"])
@pytest.mark.parametrize("fault", FAULTS)
def test_component_fault_fails_the_run(tmp_path, faulty_fmu, fault, src, master, capsys):
    p = scenario(tmp_path, fault, src, master, faulty_fmu)
    out = tmp_path / "out"
    assert main(["run", str(p), "--out", str(out), "-q"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.startswith("failed: a at t=0.05")
    want = {"raise": "deliberate failure", "nan": "non-finite output y = nan",
            "inf": "non-finite output y = inf", "hang": "step timeout", "spin": "step timeout"}[fault]
    check_failed_run(out, "a", 0.05, want)


@pytest.mark.fmu
@pytest.mark.parametrize("src", ["block", "fmu"])
def test_hang_in_initialisation_times_out(tmp_path, faulty_fmu, src, capsys):
    p = scenario(tmp_path, "hang_init", src, "gauss-seidel", faulty_fmu)
    out = tmp_path / "out"
    assert main(["run", str(p), "--out", str(out), "-q"]) == 1
    m = check_failed_run(out, "a", 0.0, "step timeout: call at t=0", initialised=False)
    assert m["steps"] == 0


def test_nan_reaching_a_consumer_blames_its_producer():
    """The consumer's set_real raises BlockError on NaN: the producer is the failed component."""
    from cosim.block import BlockError
    from cosim.components import BlockComponent

    a = BlockComponent("a", "tests.support.blocks:Faulty")
    a.set_parameters({"fault": "nan", "fail_at": 0.02})
    b = BlockComponent("b", "benchmarks.trivial:Integrator")
    with pytest.raises(BlockError):
        b.block.set_real([2], [float("nan")])
    sysm = System({"a": a, "b": b}, [Connection("a", "y", "b", "u")], {"a": 1, "b": 1}, ["a", "b"])
    r = Master(sysm, stop_time=0.1, step_size=0.01).run()
    assert (r.status, r.failed_component, r.failed_time_s) == ("failed", "a", pytest.approx(0.02))
    assert "non-finite output y" in r.reason


def test_set_real_exception_is_a_failed_run_of_the_consumer(monkeypatch):
    """Any exception from writing inputs (not only NaN) is a failed run naming the consumer."""
    from cosim.block import BlockError
    from cosim.components import BlockComponent

    a = BlockComponent("a", "benchmarks.trivial:Integrator")
    a.set_parameters({"x0": 1.0})
    b = BlockComponent("b", "benchmarks.trivial:Integrator")

    def bad(vrs, values):
        if b.block.time >= 0.03 - 1e-12:
            raise BlockError("Integrator: value out of range for 'u'")
    b.write = bad
    sysm = System({"a": a, "b": b}, [Connection("a", "y", "b", "u")], {"a": 1, "b": 1}, ["a", "b"])
    r = Master(sysm, stop_time=0.1, step_size=0.01).run()
    assert (r.status, r.failed_component, r.failed_time_s) == ("failed", "b", pytest.approx(0.03))
    assert r.reason.startswith("setReal(t=0.03): BlockError: Integrator: value out of range")


def test_nan_at_initialisation_fails_at_t0():
    from cosim.components import BlockComponent

    a = BlockComponent("a", "benchmarks.trivial:Integrator")
    a.set_parameters({"x0": float("inf")})
    r = Master(System({"a": a}, [], {"a": 1}, ["a"]), stop_time=0.1, step_size=0.01).run()
    assert (r.status, r.failed_component, r.failed_time_s) == ("failed", "a", 0.0)


def test_rerun_into_the_same_folder_leaves_no_stale_complete_table(tmp_path):
    out = tmp_path / "out"
    run_scenario(TWO_MASS, out_dir=out, stop_time=0.05, write_report=False)
    assert pq.read_table(out / "results.parquet").num_rows == 51
    (out / "results.parquet.part").write_text("half")      # debris of a crash
    with pytest.raises(Exception):
        run_scenario(TWO_MASS, ["components.mass1.parameters.m=oops"], out_dir=out)
    # bad input: nothing run, nothing removed
    assert (out / "results.parquet").is_file()
    r = run_scenario(scenario(tmp_path, "raise", "block", "gauss-seidel"), out_dir=out,
                     write_report=False)
    assert r.status == "failed"
    assert pq.read_table(out / "results.parquet").num_rows == 6   # the new run's rows only


def test_checkpoint_writes_a_readable_partial_table(tmp_path, monkeypatch):
    """While running, results.partial.parquet (marked incomplete) is refreshed; removed at the end."""
    seen = []
    out = tmp_path / "out"

    def progress(t):
        part = out / "results.partial.parquet"
        if part.is_file():
            t_ = pq.read_table(part)
            seen.append((t_.num_rows, json.loads(t_.schema.metadata[b"cosim.incomplete"])))

    r = run_scenario(TWO_MASS, ["experiment.checkpoint_s=1e-9"], out_dir=out, stop_time=0.5,
                     progress=progress, write_report=False)
    assert r.status == "ok" and seen and all(inc is True for _, inc in seen)
    assert seen[-1][0] > seen[0][0]
    assert not (out / "results.partial.parquet").exists()
    assert json.loads((out / "metrics.json").read_text())["safety_events"] == []
