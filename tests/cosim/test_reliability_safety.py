"""The scenario's safety section: strict schema, stop and retract actions, metrics and report."""
from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from cosim.cli import main
from cosim.errors import InputError
from cosim.runs import run_scenario
from cosim.master.safety import SafetySpec, resolved_limits
from cosim.scenario.schema import load_scenario
from tests.support import TWO_MASS


def test_named_scenarios_carry_a_typed_safety_section():
    for name in ("case1", "case2", "liver-scan"):
        sf = load_scenario(name).sections["safety"]
        assert isinstance(sf, SafetySpec) and sf.max_contact_force_N == 30.0
        assert sf.barrier_margin_min_m == 0.0
        lims = resolved_limits(sf)
        assert [(l.signal, l.min, l.max) for l in lims] == [
            ("plant.contact.force_normal", None, 30.0), ("controller.blf.margin", 0.0, None)]


@pytest.mark.parametrize("override,word", [
    ("safety.max_force=3", "safety.max_force: unknown key"),
    ("safety.action=explode", "safety.action"),
    ("safety.max_contact_force_N=-1", "safety.max_contact_force_N: must be positive"),
    ("safety.max_contact_force_N=.nan", "safety.max_contact_force_N: must be a finite"),
    ("safety.limits=[{signal: plant.x}]", "safety.limits[0]: needs 'min' or 'max'"),
    ("safety.limits=[{signal: nodot, max: 1}]", "safety.limits[0].signal"),
    ("safety.limits=[{signal: mass1.x, min: 2, max: 1}]", "min 2.0 exceeds max"),
    ("safety.retract_time_s=-1", "safety.retract_time_s"),
])
def test_bad_safety_sections_are_input_errors(override, word):
    with pytest.raises(InputError, match=word.replace("[", r"\[").replace("]", r"\]")):
        load_scenario(TWO_MASS, [override])


@pytest.mark.parametrize("override,word", [
    ("safety.limits=[{signal: nope.x, max: 1}]", "unknown component 'nope'"),
    ("safety.limits=[{signal: mass1.nothing, max: 1}]", "has no variable 'nothing'"),
    ("safety.limits=[{signal: mass1.substeps, max: 1}]", "only Real signals"),
    ("safety.limits=[{signal: mass1.x, max: 1}]\nsafety.action=retract", "retract_input"),
])
def test_unknown_signals_exit_2_with_one_line(tmp_path, capsys, override, word):
    argv = ["run", TWO_MASS, "--stop-time", "0.01", "--out", str(tmp_path / "o"), "-q"]
    for o in override.split("\n"):
        argv += ["--set", o]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and word in err


def test_stop_on_breach(tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["run", TWO_MASS, "--stop-time", "2", "--out", str(out), "-q",
               "--set", "safety.limits=[{signal: mass1.x, min: -0.05}]"])
    assert rc == 1
    assert "safety: mass1.x" in capsys.readouterr().err
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "failed" and m["failed_component"] == "mass1"
    assert m["reason"].startswith("safety: mass1.x = ")
    [ev] = m["safety_events"]
    assert ev["signal"] == "mass1.x" and ev["limit"] == "min" and ev["bound"] == -0.05
    assert ev["value"] < -0.05 and ev["action"] == "stop" and ev["time_s"] == m["failed_time_s"]
    t = pq.read_table(out / "results.parquet").to_pydict()
    assert t["time"][-1] == pytest.approx(ev["time_s"]) and t["mass1.x"][-1] == ev["value"]
    assert min(t["mass1.x"][:-1]) >= -0.05                     # the breaching row is the last one
    html = (out / "report.html").read_text()
    assert "SAFETY STOP at t = " in html and "mass1.x" in html and "FAILED" in html


def test_disabled_section_watches_nothing():
    r = run_scenario(TWO_MASS, ["safety.limits=[{signal: mass1.x, min: -0.05}]",
                                  "safety.enabled=false"], stop_time=0.5)
    assert r.status == "ok" and r.safety_events == []


def test_retract_withdraws_the_probe_then_stops(tmp_path):
    """case 2, force limit 4 N during the first contact: the controller's safety.retract input is
    set, the planner commands motion along the outward normal with F_d = 0, the contact opens."""
    out = tmp_path / "out"
    r = run_scenario("case2", ["safety.max_contact_force_N=4", "safety.action=retract",
                               "safety.retract_time_s=0.5",
                               "components.controller.parameters.safety.retract_speed=0.2"],
                     out_dir=out, stop_time=10, write_report=True)
    assert r.status == "failed" and r.reason.startswith("safety: plant.contact.force_normal")
    assert "retracted (controller.safety.retract = 1) for 0.5 s" in r.reason
    [ev] = r.safety_events
    assert ev["action"] == "retract" and ev["value"] > 4.0
    assert r.failed_time_s == pytest.approx(ev["time_s"] + 0.5, abs=1.5e-3)
    d = r.data()
    after = d["time"] > ev["time_s"] + 0.02            # the next controller sample and later
    assert np.all(d["controller.force.desired_normal"][after] == 0.0)
    v = np.stack([d[f"controller.ds.xi_a_dot[{i}]"] for i in (1, 2, 3)], axis=1)[after]
    assert np.allclose(np.linalg.norm(v, axis=1), 0.2)
    assert d["plant.contact.force_normal"][-1] < 0.5       # out of contact
    m = json.loads((out / "metrics.json").read_text())
    assert m["safety_events"][0]["action"] == "retract"
    assert "SAFETY RETRACT" in (out / "report.html").read_text()


def test_retract_in_torque_mode_lifts_the_panda_probe_off_the_abdomen(tmp_path):
    """liver-scan (Panda, joint torques at 1 kHz) at F_d = 7 N, force limit 6 N during the F_d ramp
    after first contact (3.86 s): the retract reference along the measured normal is tracked by the
    BLF torque law, the contact opens and the tip ends outside the abdomen (cylinder axis x = 0.5,
    z = -0.1 m, R = 0.25 m)."""
    r = run_scenario("liver-scan", ["safety.max_contact_force_N=6",
                                    "components.controller.parameters.force.setpoints=7",
                                    "components.controller.parameters.safety.retract_speed=0.1"],
                     out_dir=tmp_path / "out", stop_time=5.5, write_report=False)
    assert r.status == "failed" and "retracted (controller.safety.retract = 1) for 0.5 s" in r.reason
    [ev] = r.safety_events
    assert ev["action"] == "retract" and 6.0 < ev["value"] < 7.0
    assert r.failed_time_s == pytest.approx(ev["time_s"] + 0.5, abs=1.5e-3)
    d = r.data()
    after = d["time"] > ev["time_s"] + 0.02
    assert np.all(d["controller.force.desired_normal"][after] == 0.0)
    radius = np.hypot(d["plant.probe.position[1]"] - 0.5, d["plant.probe.position[3]"] + 0.1)
    i0 = np.searchsorted(d["time"], ev["time_s"])
    assert radius[i0] < 0.25 and radius[i0:].min() > 0.23    # overshoot after the event < 2 cm
    assert radius[-1] > 0.28                                  # 3 cm clear of the surface at the stop
    assert np.all(d["plant.contact.force_normal"][-100:] == 0.0)
    assert d["controller.blf.margin"].min() > 0.0
