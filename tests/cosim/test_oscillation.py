"""Sustained oscillation of the force error: visible in unstable case 2 runs, absent in the nominal."""
from __future__ import annotations

import json

import numpy as np
import pytest

from cosim.runs import run_scenario
from cosim.results.metrics.oscillation import SIGN_HYSTERESIS_N, oscillation_of, sign_changes

CTRL = "components.controller.parameters."


def test_spectral_peak_and_sign_changes_of_a_sine():
    t = np.arange(0, 4.0, 0.001)
    e = 0.8 * np.sin(2 * np.pi * 12.5 * t) + 0.02 * np.cos(2 * np.pi * 200 * t)
    m = oscillation_of(t, e)
    assert m["force_error_dominant_frequency_Hz"] == pytest.approx(12.5, abs=0.3)
    assert m["force_error_oscillation_amplitude_N"] == pytest.approx(0.8, rel=0.05)
    assert m["force_error_sign_change_rate_Hz"] == pytest.approx(25.0, rel=0.02)
    # noise within the hysteresis does not count as sign changes
    rng = np.random.default_rng(0)
    quiet = oscillation_of(t, 0.02 * rng.standard_normal(t.size))     # 5 sigma inside the hysteresis
    assert quiet["force_error_sign_change_rate_Hz"] == 0.0
    assert quiet["force_error_oscillation_amplitude_N"] < 0.01
    assert oscillation_of(t[:4], e[:4])["force_error_dominant_frequency_Hz"] is None


@pytest.fixture(scope="module")
def case2_runs(tmp_path_factory):
    """Case 2 as shipped (1 kHz planner, exact tracking) and at the paper's 100 Hz with K_r = 0.3,
    which the planner's sampling delay destabilises (a sustained ~15 Hz force cycle)."""
    d = tmp_path_factory.mktemp("osc")

    def run(name, stop=None, **kw):
        res = run_scenario("case2", kw.pop("sets", {}), d / name, write_report=False, stop_time=stop, **kw)
        assert res.status == "ok"
        return json.loads((d / name / "metrics.json").read_text())

    return {
        "nominal": run("nominal"),
        "unstable": run("unstable", stop=12.0, sets={CTRL + "adapt.K_r": 0.3, CTRL + "controller.rate": 100,
                                                     "components.controller.step_multiple": 10}),
    }


@pytest.mark.slow
def test_unstable_case2_oscillates_and_nominal_does_not(case2_runs):
    nom, bad = case2_runs["nominal"], case2_runs["unstable"]
    # nominal: the error follows the slow limit cycle around the object (~0.6 Hz, < 0.2 N)
    assert nom["force_error_oscillation_amplitude_N"] < 0.2
    assert nom["force_error_sign_change_rate_Hz"] < 2.0
    assert nom["verdict"] == "pass"
    # unstable: a force cycle well above the limit cycle's frequency, the error alternating
    assert bad["force_error_oscillation_amplitude_N"] > 0.5
    assert bad["force_error_sign_change_rate_Hz"] > 10.0
    assert 5.0 < bad["force_error_dominant_frequency_Hz"] < 50.0
    assert bad["verdict"] == "fail"
    failed = {r["metric"] for r in bad["criteria"] if not r["passed"]}
    assert "force_error_oscillation_amplitude_N" in failed


def test_noise_is_not_read_as_a_limit_cycle():
    """A sensor's white noise through the loop's resonance shows a peak too; the hysteresis scaled
    to the noise left besides it keeps the sign changes near zero, where a sine's count stays."""
    t = np.arange(0, 8.0, 0.001)
    rng = np.random.default_rng(3)
    b, a = np.array([0.02]), np.array([1.0, -1.9, 0.92])        # a lightly damped resonance
    from scipy.signal import lfilter
    noise = lfilter(b, a, rng.standard_normal(t.size))
    noise *= 0.12 / noise.std()
    m = oscillation_of(t, noise)
    assert m["force_error_noise_N"] == pytest.approx(0.12, rel=0.3)
    assert m["force_error_sign_change_rate_Hz"] < 3.0
    assert m["force_error_peak_to_floor"] < 30
    cycle = oscillation_of(t, noise + 0.6 * np.sin(2 * np.pi * 12.0 * t))
    assert cycle["force_error_sign_change_rate_Hz"] == pytest.approx(24.0, rel=0.1)
    assert cycle["force_error_peak_to_floor"] > 50


@pytest.mark.slow
def test_liver_scan_with_franka_level_noise_does_not_oscillate_and_beyond_the_boundary_does():
    """liver-scan with a 0.5 N force estimate's noise tracks the force (its error is noise); with
    K_r beyond the stability boundary (critical about 0.23 m/(N s)) it rings on a limit cycle."""
    import cosim

    def metrics(stop_time=None, **sets):
        r = cosim.run("liver-scan", set=sets, use="block", criteria=False, prediction=False,
                      stop_time=stop_time)
        return r.metrics

    noisy = metrics(**{"components.plant.parameters.sensor.noise_std": 0.5})
    assert noisy["force_error_sign_change_rate_Hz"] < 5.0
    assert noisy["force_error_oscillation_amplitude_N"] < 0.5
    # up to 10 s: the limit cycle grows until joint 4 reaches its velocity limit and the reflex
    # stops the arm (at 10.8 s)
    ringing = metrics(stop_time=10.0, **{CTRL + "adapt.K_r": 0.3})
    assert ringing["force_error_sign_change_rate_Hz"] > 10.0
    assert ringing["force_error_oscillation_amplitude_N"] > 0.5
    assert ringing["force_error_peak_to_floor"] > 10 * noisy["force_error_peak_to_floor"]
