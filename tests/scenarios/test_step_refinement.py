"""liver-scan under step refinement: at co-simulation steps of 2, 1, 0.5 and 0.25 ms, noise-free
and unquantised (the sensor's noise is drawn per plant step, so a noisy run is another realisation
at each step; a quantised reading switches at thresholds the step moves, so its runs part by whole
resolution steps),
with the torque loop at the robot's 1 kHz or, where the step is longer, at the step's rate
(docs/design.md, Results under step refinement): the same verdict on every criterion, and the
force, the path and the scan distance within stated tolerances of the finest step."""
from __future__ import annotations

import numpy as np
import pytest

import cosim

pytestmark = pytest.mark.slow

CTRL = "components.controller.parameters."
PLANT = "components.plant.parameters."
STEPS_S = (0.002, 0.001, 0.0005, 0.00025)
#: tolerances against the finest step: sliding force error RMS and max (N), scan distance (m),
#: the tip's path on the 2 ms grid (m); the max is one sample's, first order in the step
RMS_TOL_N, MAX_TOL_N, DISTANCE_TOL_M, PATH_TOL_M = 1e-3, 1e-2, 5e-4, 5e-4


def inner_rate(h: float) -> float:
    """The torque loop's rate (Hz) at the step ``h`` (s): the robot's 1 kHz, or the step's own."""
    return min(1000.0, 1.0 / h)


@pytest.fixture(scope="module")
def runs():
    out = {}
    for h in STEPS_S:
        r = cosim.run("liver-scan", step_size=h, prediction=False, check=False,
                      set={PLANT + "sensor.noise_std": 0.0, PLANT + "sensor.drift_rate": 0.0,
                           PLANT + "sensor.torque_noise_std": 0.0, PLANT + "sensor.force_resolution": 0.0,
                           PLANT + "sensor.torque_resolution": 0.0,
                           CTRL + "controller.inner_rate": inner_rate(h)})
        assert r.status == "ok", (h, r.metrics.get("reason"))
        out[h] = r
    return out


def test_every_step_gives_the_same_verdict_on_every_criterion(runs):
    verdicts = {h: {c["metric"]: c["passed"] for c in r.metrics["criteria"]} for h, r in runs.items()}
    fine = verdicts[STEPS_S[-1]]
    assert all(fine.values())
    for h, v in verdicts.items():
        assert v == fine, h


def test_force_path_and_distance_converge_to_the_finest_step(runs):
    fine = runs[STEPS_S[-1]]
    grid = runs[STEPS_S[0]].columns["time"]
    for h, r in runs.items():
        m, mf = r.metrics, fine.metrics
        assert abs(m["scan_force_rms_error_N"] - mf["scan_force_rms_error_N"]) <= RMS_TOL_N, h
        assert abs(m["scan_force_max_error_N"] - mf["scan_force_max_error_N"]) <= MAX_TOL_N, h
        assert abs(m["scan_distance_m"] - mf["scan_distance_m"]) <= DISTANCE_TOL_M, h
        for i in (1, 3):
            col = f"plant.probe.position[{i}]"
            a = np.interp(grid, r.columns["time"], r.columns[col])
            b = np.interp(grid, fine.columns["time"], fine.columns[col])
            assert np.max(np.abs(a - b)) <= PATH_TOL_M, (h, col, np.max(np.abs(a - b)))


def test_the_sliding_force_peak_converges_as_the_step_halves(runs):
    fine = runs[STEPS_S[-1]].metrics["scan_force_max_error_N"]
    gaps = [abs(runs[h].metrics["scan_force_max_error_N"] - fine) for h in STEPS_S[:-1]]
    assert all(b < 0.75 * a for a, b in zip(gaps, gaps[1:])), gaps


def test_the_robots_limits_are_read_on_its_own_cycle_at_every_step(runs):
    """The torque rate sits at the controller's clip (0.75 of the limit over the robot's 1 ms
    cycle) whatever the step: a step of 0.25 ms does not read four times the rate."""
    for h, r in runs.items():
        assert max(r.metrics["joint_torque_rate_utilisation_max"]) == pytest.approx(0.75, abs=0.01), h
