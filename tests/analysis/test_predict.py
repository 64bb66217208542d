"""analysis.predict and analysis.margins: the prediction before a run, the gain margin at the force
measurement. Only sides of 1 are asserted for the model's numbers (the reduced model is refined
elsewhere); the margin's definition is checked exactly on the model itself."""
from __future__ import annotations

import numpy as np
import pytest

from analysis import predict
from analysis.reduction import from_scenario
from analysis.maps import critical_value
from analysis.margins import force_gain_loop, force_gain_radius, gain_margin
from analysis.discretisation import discrete_loop, spectral_radius
from analysis.model import linearise
from cosim.scenario.schema import load_scenario
from tests.support import TWO_MASS

UNSTABLE_KR = {"components.controller.parameters.adapt.K_r": 5}


def _data(name, ov=None):
    sc = load_scenario(name, dict(ov or {}))
    return sc.to_dict(), str(sc.path)


def _cfg(name, ov=None):
    return from_scenario(*_data(name, ov))


@pytest.mark.parametrize("name", ["case2", "liver-scan"])
def test_the_named_scenarios_are_predicted_stable_with_margins_above_one(name):
    p = predict.predict(*_data(name))
    assert p["applicable"] is True and p["stable"] is True
    assert 0 < p["spectral_radius"] < 1
    assert p["gain_margin"] is None or p["gain_margin"] > 1
    assert p["critical_K_r_m_per_Ns"] is None or p["K_r_margin"] > 1
    assert p["master"] == "gauss-seidel" and p["K_r_m_per_Ns"] == _cfg(name).K_r
    assert "stable" in p["summary"] and "m/(N s)" in p["summary"]


def test_a_gain_far_beyond_the_boundary_is_predicted_unstable_with_margins_below_one():
    p = predict.predict(*_data("case2", UNSTABLE_KR))
    assert p["stable"] is False and p["spectral_radius"] >= 1
    assert 0 <= p["gain_margin"] < 1
    assert p["critical_K_r_m_per_Ns"] < 5 and p["K_r_margin"] < 1
    assert "UNSTABLE" in p["summary"]


def test_the_run_configuration_is_what_is_predicted():
    """--master and --set reach the prediction through the resolved scenario."""
    p = predict.predict(*_data("case2", {"experiment.master": "jacobi"}))
    assert p["master"] == "jacobi"
    lin = linearise(_cfg("case2", {"experiment.master": "jacobi"}))
    assert p["spectral_radius"] == pytest.approx(spectral_radius(discrete_loop(lin, master="jacobi")))
    q = predict.predict(*_data("case2", {"components.controller.parameters.controller.rate": 500.0}))
    assert q["step_size_s"] == pytest.approx(0.002)


def test_systems_the_analysis_does_not_model_are_not_applicable():
    p = predict.predict(*_data(TWO_MASS))
    assert p["applicable"] is False and "mass1, spring" in p["reason"]
    d, f = _data("case2")
    d["system"]["components"]["plant"]["block"] = "tests.support.blocks:Other"
    d["system"]["components"]["plant"]["fmu"] = None
    assert predict.predict(d, f)["applicable"] is False


def test_the_sensor_is_reduced_as_it_runs_and_a_delay_is_not_predicted():
    """The reduced loop takes the F/T low-pass of the sensor's class where the scenario sets none,
    and the prediction refuses a sensor delay the reduced loop does not have."""
    P = "components.plant.parameters."
    assert _cfg("liver-scan").cutoff == 4.0
    unset = {P + "sensor.cutoff": float("nan")}
    assert _cfg("liver-scan", {**unset, P + "sensor.model": "franka-estimate"}).cutoff == 4.0
    assert _cfg("liver-scan", {**unset, P + "sensor.model": "ati-mini45"}).cutoff == 0.0
    late = predict.predict(*_data("case2", {P + "sensor.delay": 2}))
    assert late["applicable"] is False and "sensor.delay = 2" in late["reason"]
    on_time = predict.predict(*_data("case2", {P + "sensor.delay": 0}))
    assert on_time["applicable"] is True


def test_the_prediction_is_cached_per_reduced_configuration(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    predict.predict_config.cache_clear()
    first = predict.predict(*_data("liver-scan"))
    again = predict.predict(*_data("liver-scan", {"experiment.stop_time": 1.0}))   # same loop, other run length
    info = predict.predict_config.cache_info()
    assert (info.misses, info.hits) == (1, 0)        # the second answer came from the disk cache
    assert again == first and len(list((tmp_path / "cosim-tissue" / "stability").glob("prediction-*.json"))) == 1
    predict.predict_config.cache_clear()
    other = predict.predict(*_data("liver-scan", {"components.controller.parameters.adapt.K_r": 0.15}))
    assert predict.predict_config.cache_info().misses == 1 and other["K_r_m_per_Ns"] == 0.15
    predict.predict_config.cache_clear()
    fresh = predict.predict_config(_cfg("liver-scan"))    # computed again: what the cache returned
    assert {k: v for k, v in fresh.items()} == {k: v for k, v in first.items() if k in fresh}


# -- the gain margin ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def case2_lin():
    return linearise(_cfg("case2"))


def test_kappa_one_is_the_loop_itself_and_only_the_force_rows_are_scaled(case2_lin):
    for master in ("gauss-seidel", "jacobi"):
        assert np.array_equal(force_gain_loop(case2_lin, 1.0, master=master),
                              discrete_loop(case2_lin, master=master))
    # case 2 runs single-rate: the loop as scheduled (analysis/schedule.py, the force scaled where
    # the controller samples it) and the single-step model (the force rows of C scaled) are the
    # same loop, so their eigenvalues agree at any force gain
    flat = linearise(case2_lin.cfg.with_(base_step=0.0))
    for master in ("gauss-seidel", "jacobi"):
        for kappa in (2.0, 8.0):
            ev = np.sort_complex(np.linalg.eigvals(force_gain_loop(case2_lin, kappa, master=master)))
            ev0 = np.linalg.eigvals(force_gain_loop(flat, kappa, master=master))
            ev0 = np.sort_complex(ev0[np.abs(ev0) > 1e-6])     # zero modes (split by rounding) left out
            ev = ev[np.abs(ev) > 1e-6]
            assert np.allclose(ev, ev0, atol=1e-9), (master, kappa, ev, ev0)
    assert np.array_equal(case2_lin.C, linearise(_cfg("case2")).C)     # the model is not modified


@pytest.mark.parametrize("name, master", [("case2", "gauss-seidel"), ("case2", "jacobi"),
                                          ("liver-scan", "gauss-seidel")])
def test_the_spectral_radius_is_one_at_the_gain_margin(name, master):
    lin = linearise(_cfg(name))
    gm = gain_margin(lin, master=master)
    assert gm is not None and gm > 1
    assert force_gain_radius(lin, gm, master=master) == pytest.approx(1.0, abs=5e-3)
    assert force_gain_radius(lin, gm * 0.99, master=master) < 1 <= force_gain_radius(lin, gm * 1.01, master=master)


def test_the_gain_margin_is_below_one_when_unstable_and_one_at_the_critical_gain():
    cfg = _cfg("case2", UNSTABLE_KR)
    lin = linearise(cfg)
    gm = gain_margin(lin)
    assert 0 < gm < 1
    assert force_gain_radius(lin, gm) == pytest.approx(1.0, abs=5e-3)
    kc = critical_value(cfg, "K_r", cfg.master, hi=1e3 * cfg.K_r)
    assert kc is not None and kc > 0
    at_kc = gain_margin(linearise(cfg.with_(K_r=kc)))
    assert at_kc == pytest.approx(1.0, abs=1e-2)


def test_a_loop_stable_for_every_force_gain_has_no_finite_margin_and_one_never_stable_has_zero():
    class Lin:             # duck-typed: gain_margin only needs force_gain_radius
        pass
    from analysis import margins
    orig = margins.force_gain_radius
    try:
        margins.force_gain_radius = lambda lin, k, H=None, master=None: 0.5
        assert gain_margin(Lin()) is None
        margins.force_gain_radius = lambda lin, k, H=None, master=None: 2.0
        assert gain_margin(Lin()) == 0.0
    finally:
        margins.force_gain_radius = orig
