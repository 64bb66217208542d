"""The two ways liver-scan's controller fails patients of its certification set (docs/scenarios.md,
Certification of liver-scan), each on a patient built to show it, and the controller feature a
real system fixes it with:

* a more curved abdomen: a slide of fixed duration covers less than the 15 cm the criteria ask;
  ending the scan when its path is covered (scan.length, as liver-scan ships) slides the whole
  length;
* a probe lighter than the controller is told: the weight's error stays in the reading as force;
  a tare at rest (sensor.tare_time, as liver-scan ships) takes it off.
"""
from __future__ import annotations

import pytest

import cosim

PLANT = "components.plant.parameters."
CTRL = "components.controller.parameters."
#: the fixes off: the scan lifted off at a fixed 12 s, no tare
FIXED_TIME = {CTRL + "scan.length": 0.0, CTRL + "scan.lift_off_time": 12.0}
UNTARED = {CTRL + "sensor.tare_time": 0.0}


def _metrics(stop_time=None, **sets):
    r = cosim.run("liver-scan", set=sets, use="block", prediction=False, check=False,
                  stop_time=stop_time)
    assert r.status == "ok", r.metrics.get("reason")
    return r.metrics


def _failed(m):
    return {c["metric"] for c in m["criteria"] if not c["passed"]}


def test_on_a_more_curved_abdomen_the_scan_ends_when_its_path_is_covered():
    curved = {PLANT + "tissue.abdomen_radius": 0.22}
    fixed = _metrics(**curved, **FIXED_TIME)
    assert _failed(fixed) == {"scan_distance_m"} and fixed["scan_distance_m"] < 0.14
    covered = _metrics(**curved)                    # liver-scan as it ships: scan.length 0.155 m
    assert _failed(covered) == set()
    assert covered["scan_distance_m"] == pytest.approx(0.155, abs=0.002)


def test_a_probe_mass_error_is_tared_off():
    light = {PLANT + "probe.mass": 0.37}            # 30 g lighter than the 0.4 kg the controller carries
    untared = _metrics(**light, **UNTARED)
    assert _failed(untared) == {"scan_force_rms_error_N"} and untared["scan_force_rms_error_N"] > 0.25
    tared = _metrics(**light)                       # liver-scan as it ships: tared for 0.5 s
    assert _failed(tared) == set() and tared["scan_force_rms_error_N"] < 0.1
