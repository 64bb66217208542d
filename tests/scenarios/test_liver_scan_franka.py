"""liver-scan-franka, the scan on the Panda's estimated external wrench: the verdict its header
claims over the noise seeds 1-5 (it passes, the estimate's bias tared at rest), and the other way on
the variants the header names (without the tare it fails on the bias; at Table I's K_r the noise
accelerates the wrist beyond its limit)."""
from __future__ import annotations

import pytest

import cosim

PLANT = "components.plant.parameters."
CTRL = "components.controller.parameters."
SEEDS = (1, 2, 3, 4, 5)
NO_TARE = {CTRL + "sensor.tare_time": 0.0}


def _run(seed, **sets):
    r = cosim.run("liver-scan-franka", set={PLANT + "sensor.seed": seed, **sets}, use="block",
                  prediction=False, check=False)
    assert r.status == "ok", r.metrics.get("reason")
    return r.metrics


def _failed(m):
    return {c["metric"] for c in m["criteria"] if not c["passed"]}


@pytest.mark.parametrize("seed", SEEDS)
def test_tared_at_rest_every_seed_meets_every_criterion(seed):
    m = _run(seed)
    assert m["verdict"] == "pass" and _failed(m) == set()
    assert m["scan_force_rms_error_N"] < 0.17 and m["scan_force_max_error_N"] < 0.5
    assert max(m["joint_acceleration_utilisation_max"]) < 0.8


@pytest.mark.parametrize("seed", SEEDS)
def test_without_the_tare_the_scan_fails_on_its_bias(seed):
    m = _run(seed, **NO_TARE)
    assert m["verdict"] == "fail"
    # the header's criteria: the bias reads as a touch in free space, the slide presses too little
    assert _failed(m) == {"scan_force_rms_error_N", "scan_force_max_error_N",
                          "contact_transition_force_error_max_N", "joint_position_utilisation_max"}
    assert 1.7 < m["scan_force_rms_error_N"] < 2.0
    assert m["contact_transition_force_error_max_N"] == pytest.approx(5.0)   # all of F_d, in the air


def test_at_table_one_gain_the_estimates_noise_is_beyond_the_wrists_acceleration():
    """Why the scenario halves K_r: with the bias tared, the noise alone fails the joint acceleration."""
    m = _run(1, **{CTRL + "adapt.K_r": 0.1})
    assert "joint_acceleration_utilisation_max" in _failed(m)
    assert max(m["joint_acceleration_utilisation_max"]) > 1.0
    assert m["scan_force_rms_error_N"] < 0.2          # the force itself is held
