"""Scenario schema and `cosim run` input errors (exit 2, one line naming the culprit), via subprocess."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import yaml

from cosim.errors import InputError
from cosim.scenario.schema import load_scenario, register_section, SECTIONS
from tests.support import FAILING_AT_50MS, TWO_MASS, first_stderr_line

ROOT = Path(__file__).resolve().parents[2]


def cosim(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "cosim.cli", *map(str, args)], cwd=cwd or ROOT,
                          capture_output=True, text=True, timeout=120)


PAIR = """
system:
  components:
    a: {block: "benchmarks.trivial:Integrator", parameters: {x0: 1.0}}
    b: {block: "benchmarks.trivial:Integrator"}
  connections:
    - {from: a.y, to: b.u}
experiment: {stop_time: 0.1, step_size: 0.01}
"""


def write(tmp_path, text, name="s.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize("patch, key", [
    ({"experiment": {"stop_time": 1.0, "step_size": 0.01, "bogus": 1}}, "experiment.bogus"),
    ({"experiment": {"stop_time": 1.0, "step_size": "fast"}}, "experiment.step_size"),
    ({"experiment": {"stop_time": 1.0}}, "experiment.step_size"),
    ({"plant": {}}, "plant"),
    ({"record": "a.y"}, "record"),
])
def test_strict_loader_names_file_and_key(tmp_path, patch, key):
    data = yaml.safe_load(PAIR)
    data.update(patch)
    p = write(tmp_path, yaml.safe_dump(data))
    with pytest.raises(InputError) as ei:
        load_scenario(p)
    assert str(p) in str(ei.value) and key in str(ei.value)


def test_registered_sections_are_accepted_and_others_fail(tmp_path):
    data = yaml.safe_load(PAIR)
    data["notes"] = {"max_force_N": 30.0}          # a free section
    sc = load_scenario(write(tmp_path, yaml.safe_dump(data)))
    assert sc.sections["notes"] == {"max_force_N": 30.0}
    data["safety"] = {"max_force_N": 30.0}         # typed (cosim.master.safety): strict keys
    with pytest.raises(InputError, match="safety.max_force_N: unknown key"):
        load_scenario(write(tmp_path, yaml.safe_dump(data)))
    data["safety"] = {"max_contact_force_N": 30.0}
    assert load_scenario(write(tmp_path, yaml.safe_dump(data))).sections["safety"].max_contact_force_N == 30.0
    data["my_part"] = {"x": 1}
    with pytest.raises(InputError, match="my_part"):
        load_scenario(write(tmp_path, yaml.safe_dump(data)))
    register_section("my_part")
    try:
        assert load_scenario(write(tmp_path, yaml.safe_dump(data))).sections["my_part"] == {"x": 1}
    finally:
        SECTIONS.pop("my_part")


def test_overrides_reach_dotted_parameter_names_and_are_type_checked(tmp_path):
    sc = load_scenario(TWO_MASS, {"components.spring.parameters.kc": 30,
                                    "experiment.master": "jacobi"})
    assert sc.system.components["spring"].parameters["kc"] == 30
    assert sc.experiment.master == "jacobi"
    sc = load_scenario(TWO_MASS, ["components.mass1.parameters.tissue.stiffness=900"])
    assert sc.system.components["mass1"].parameters["tissue.stiffness"] == 900
    with pytest.raises(InputError, match="no component 'plant'"):
        load_scenario(TWO_MASS, ["components.plant.parameters.tissue.stiffness=900"])
    with pytest.raises(InputError, match="experiment.master"):
        load_scenario(TWO_MASS, ["experiment.master=sideways"])


def test_resolved_scenario_round_trips(tmp_path):
    sc = load_scenario(TWO_MASS)
    p = write(tmp_path, yaml.safe_dump(sc.to_dict()), "resolved.yaml")
    assert load_scenario(p).to_dict() == sc.to_dict()


# -- `cosim run` exit codes ------------------------------------------------------------------------

def _err_case(tmp_path, text):
    p = write(tmp_path, text)
    r = cosim("run", p, "--out", tmp_path / "out", "-q")
    lines = [l for l in r.stderr.splitlines() if l.strip()]
    return r.returncode, lines


def test_algebraic_loop_is_exit_2_naming_the_ports(tmp_path):
    code, err = _err_case(tmp_path, """
system:
  components:
    g1: {block: "tests.support.blocks:Gain"}
    g2: {block: "tests.support.blocks:Gain"}
  connections:
    - {from: g1.y, to: g2.u}
    - {from: g2.y, to: g1.u}
experiment: {stop_time: 1.0, step_size: 0.1}
""")
    assert code == 2 and len(err) == 1
    assert "algebraic loop" in err[0] and "g1.y" in err[0] and "g2.u" in err[0] and "g1.u" in err[0]


def test_unknown_port_is_exit_2(tmp_path):
    code, err = _err_case(tmp_path, PAIR.replace("to: b.u", "to: b.nope"))
    assert code == 2 and len(err) == 1 and "'nope'" in err[0] and "connections[0].to" in err[0]


def test_step_not_a_multiple_of_the_base_is_exit_2(tmp_path):
    code, err = _err_case(tmp_path, PAIR.replace('"benchmarks.trivial:Integrator"}', '"benchmarks.trivial:Integrator", step_size: 0.015}', 1))
    assert code == 2 and len(err) == 1 and "no integer multiple" in err[0] and "components.b.step_size" in err[0]


def test_missing_fmu_is_exit_2(tmp_path):
    code, err = _err_case(tmp_path, PAIR.replace('block: "benchmarks.trivial:Integrator"}', 'fmu: nowhere/Missing.fmu}', 1))
    assert code == 2 and len(err) == 1 and "Missing.fmu" in err[0] and "not found" in err[0]


def test_negative_step_is_exit_2():
    r = cosim("run", TWO_MASS, "--step-size", "-0.01", "-q")
    assert r.returncode == 2 and "step" in r.stderr and "-0.01" in r.stderr
    assert "Traceback" not in r.stderr


def test_unknown_scenario_and_bad_set_are_exit_2():
    r = cosim("run", "no-such-scenario", "-q")
    assert r.returncode == 2 and "no-such-scenario" in r.stderr
    r = cosim("run", TWO_MASS, "--set", "components.mass1.parameters.m=heavy", "-q")
    assert r.returncode == 2 and "components.mass1.parameters.m" in r.stderr


def test_run_writes_the_run_folder(tmp_path):
    out = tmp_path / "run"
    r = cosim("run", TWO_MASS, "--step-size", "0.01", "--stop-time", "0.5", "--master", "jacobi",
              "--set", "components.mass1.parameters.substeps=2", "--out", out, "-q")
    assert r.returncode == 0, r.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "ok" and m["master"] == "jacobi" and m["steps"] == 50
    assert m["step_size_s"] == 0.01 and m["sim_time_s"] == pytest.approx(0.5)
    for k in ("wall_time_s", "realtime_factor", "force_rms_error_N", "max_contact_force_N"):
        assert k in m
    t = pq.read_table(out / "results.parquet")
    assert t.column_names[0] == "time" and "mass1.x" in t.column_names and t.num_rows == 51
    assert t.schema.field("mass1.v").metadata[b"unit"] == b"m/s"
    res = yaml.safe_load((out / "resolved.yaml").read_text())
    assert res["experiment"]["step_size"] == 0.01
    assert res["system"]["components"]["mass1"]["parameters"]["substeps"] == 2
    assert not list(out.glob("*.part"))


def test_failing_block_is_exit_1_and_keeps_results(tmp_path):
    p = write(tmp_path, FAILING_AT_50MS)
    out = tmp_path / "out"
    r = cosim("run", p, "--out", out, "-q")
    assert r.returncode == 1
    assert "f at t=0.05" in r.stderr and "deliberate failure" in r.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "failed" and m["failed_component"] == "f"
    assert pq.read_table(out / "results.parquet").num_rows == 6   # t = 0 .. 0.05


def test_exponent_floats_without_a_dot_are_numbers(tmp_path):
    sc = load_scenario(write(tmp_path, PAIR.replace("step_size: 0.01", "step_size: 1e-2")))
    assert sc.experiment.step_size == 0.01
    assert load_scenario(TWO_MASS, ["experiment.step_size=5e-4"]).experiment.step_size == 5e-4


def test_ctrl_c_stops_cleanly_and_keeps_results(tmp_path):
    import signal
    import time

    out = tmp_path / "out"
    p = subprocess.Popen([sys.executable, "-m", "cosim.cli", "run", TWO_MASS, "--stop-time", "1e4",
                          "--out", str(out)], cwd=ROOT, stderr=subprocess.PIPE, text=True)
    first = first_stderr_line(p)          # printed once built, just before stepping
    assert first.startswith(f"running {TWO_MASS}"), first
    time.sleep(0.5)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 1, err
    assert "interrupted" in err
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "failed" and m["steps"] > 0
    assert pq.read_table(out / "results.parquet").num_rows == m["steps"] + 1


def test_vector_connections_expand_element_by_element(tmp_path):
    from cosim.system import build_system

    p = write(tmp_path, """
system:
  components:
    a: {block: "tests.support.blocks:VectorIntegrator", parameters: {"y0[1]": 1.0, "y0[2]": 2.0, "y0[3]": 3.0}}
    b: {block: "tests.support.blocks:VectorIntegrator"}
  connections:
    - {from: "a.y[*]", to: "b.u[*]"}
experiment: {stop_time: 1.0, step_size: 0.5}
""")
    s = build_system(load_scenario(p))
    assert [c.label for c in s.connections] == [f"a.y[{i}] -> b.u[{i}]" for i in (1, 2, 3)]
    s.terminate()
    bad = write(tmp_path, p.read_text().replace('to: "b.u[*]"', 'to: "b.u[1]"'), "bad.yaml")
    with pytest.raises(InputError, match="vectors"):
        build_system(load_scenario(bad))


def test_documented_example_scenario_loads(tmp_path):
    import cosim.scenario.schema as S

    ex = S.__doc__.split("Example (plant FMU at 1 ms, controller block at 100 Hz)::\n")[1]
    p = write(tmp_path, "\n".join(l[4:] for l in ex.splitlines()), "example.yaml")
    sc = load_scenario(p)
    assert sc.system.components["controller"].step_size == 0.01
    assert sc.system.components["plant"].fmu == "fmus/PlantProbe.fmu"
