"""Sustained oscillation of the force error: visible in unstable case 2 runs, absent in the nominal."""
from __future__ import annotations

import json

import numpy as np
import pytest

from cosim.master import run_scenario
from cosim.results import oscillation as O

CTRL = "components.controller.parameters."


def test_spectral_peak_and_sign_changes_of_a_sine():
    t = np.arange(0, 4.0, 0.001)
    e = 0.8 * np.sin(2 * np.pi * 12.5 * t) + 0.02 * np.cos(2 * np.pi * 200 * t)
    m = O.compute(t, e)
    assert m["force_error_dominant_frequency_Hz"] == pytest.approx(12.5, abs=0.3)
    assert m["force_error_oscillation_amplitude_N"] == pytest.approx(0.8, rel=0.05)
    assert m["force_error_sign_change_rate_Hz"] == pytest.approx(25.0, rel=0.02)
    # noise within the hysteresis does not count as sign changes
    rng = np.random.default_rng(0)
    quiet = O.compute(t, 0.02 * rng.standard_normal(t.size))     # 5 sigma inside the hysteresis
    assert quiet["force_error_sign_change_rate_Hz"] == 0.0
    assert quiet["force_error_oscillation_amplitude_N"] < 0.01
    assert O.compute(t[:4], e[:4])["force_error_dominant_frequency_Hz"] is None


@pytest.fixture(scope="module")
def case2_runs(tmp_path_factory):
    """Full case 2 runs (nominal, K_r = 0.5) and the bouncing variant (k = 2000 N/m, 2 ms, Jacobi)."""
    d = tmp_path_factory.mktemp("osc")

    def run(name, stop=None, **kw):
        res = run_scenario("case2", kw.pop("sets", {}), d / name, write_report=False, stop_time=stop, **kw)
        assert res.status == "ok"
        return json.loads((d / name / "metrics.json").read_text())

    return {
        "nominal": run("nominal"),
        "kr05": run("kr05", sets={CTRL + "adapt.K_r": 0.5}),
        "bounce": run("bounce", stop=10.0, master="jacobi", step_size=0.002,
                      sets={"components.plant.parameters.tissue.stiffness": 2000.0,
                            "components.controller.step_multiple": 5}),
    }


@pytest.mark.slow
def test_unstable_case2_oscillates_and_nominal_does_not(case2_runs):
    nom, kr, bounce = case2_runs["nominal"], case2_runs["kr05"], case2_runs["bounce"]
    # nominal: the error follows the slow limit cycle around the object (~0.6 Hz, < 0.2 N)
    assert nom["force_error_oscillation_amplitude_N"] < 0.2
    assert nom["force_error_sign_change_rate_Hz"] < 2.0
    assert nom["verdict"] == "pass"
    # K_r = 0.5 bounces off the object after each F_d step: a > 1 N cycle
    assert kr["force_error_oscillation_amplitude_N"] > 1.0
    # the variant bounces at ~11 Hz: the error alternates ~38 times a second
    assert bounce["force_error_oscillation_amplitude_N"] > 1.0
    assert bounce["force_error_sign_change_rate_Hz"] > 30.0
    assert 10.0 < bounce["force_error_dominant_frequency_Hz"] < 25.0
    for m in (kr, bounce):
        assert m["verdict"] == "fail"
        failed = {r["metric"] for r in m["criteria"] if not r["passed"]}
        assert "force_error_oscillation_amplitude_N" in failed
