"""The liver scan on the Panda itself: the predicted critical K_r (the first-contact transient
through the torque-rate limit, analysis/transient.py) against bisected nonlinear runs of the
scenario (Exudyn arm, controller block, the controller's own torque-rate clip), for both masters,
under Gauss-Seidel for a force step and a slower ramp than the scenario's 0.5 s, and on variants
that are no named scenario: the tissue half and twice as stiff, a 0.5 ms step.

The runs (a still patient, a massless probe: what the reduced loop describes) turn unstable where
the first of the noise seeds 1-3 rings. On liver-scan's approach along the planned normal the
prediction is not conservative: the runs ring from 0.66-0.86 of it, except for the force step and
the stiff tissue (1.05-1.10); the reduced loop has one field, while the scan's approach hands over
to its own field at first contact (docs/design.md, Stability analysis of a scenario). The test
holds the runs' boundary within 0.6-1.15 of the prediction."""
import pytest

from analysis import predict
from cosim.scenario.schema import load_scenario
from tests.support.boundary import any_seed_unstable, bisect_K_r

pytestmark = pytest.mark.slow

CTRL = "components.controller.parameters."
PLANT = "components.plant.parameters."
RAMP = CTRL + "force.ramp_time"
SEEDS = (1, 2, 3)
#: what the reduced loop describes: a still patient (breathing is a disturbance it leaves out) and
#: a massless probe (the F/T sensor's reading of the probe's inertia is no part of it)
STILL = {PLANT + "tissue.breathing_amplitude": 0.0, PLANT + "probe.mass": 0.0,
         CTRL + "sensor.load_mass": 0.0, CTRL + "robot.load_mass": 0.0}

CASES = {
    "gauss-seidel": ("gauss-seidel", {}, 8.0),
    "jacobi": ("jacobi", {}, 8.0),
    "force step": ("gauss-seidel", {RAMP: 0.0}, 8.0),
    "ramp 2 s": ("gauss-seidel", {RAMP: 2.0}, 9.5),
    "soft tissue": ("gauss-seidel", {PLANT + "tissue.stiffness": 3000.0}, 8.0),
    "stiff tissue": ("gauss-seidel", {PLANT + "tissue.stiffness": 12000.0}, 8.0),
    "0.5 ms step": ("gauss-seidel", {"experiment.step_size": 0.0005, CTRL + "controller.inner_rate": 2000.0}, 8.0),
}


#: the runs' boundary against the prediction (found / predicted), the band measured on the scan
WITHIN = (0.6, 1.15)


@pytest.mark.parametrize("case", list(CASES))
def test_predicted_critical_K_r_is_close_to_the_runs(case):
    master, sets, stop = CASES[case][:3]
    sets = {**STILL, **sets}
    sc = load_scenario("liver-scan", {"experiment.master": master, **sets})
    p = predict.predict(sc.to_dict(), str(sc.path))
    predicted = p["critical_K_r_m_per_Ns"]
    widened = 1.0 - (p.get("critical_K_r_widened_by") or 0.0)      # a long ramp (analysis/predict.py)
    assert (widened < 1.0) == (case == "ramp 2 s")
    assert predicted == pytest.approx(widened * p["first_contact_critical_K_r_m_per_Ns"], rel=1e-12)
    assert predicted < 0.85 * p["small_signal_critical_K_r_m_per_Ns"]
    # bisect_K_r asserts the bracket: stable at half the prediction, ringing at 1.3 times it
    lo, hi = bisect_K_r("liver-scan", master, 0.5 * predicted, 1.3 * predicted, stop, sets,
                        halvings=4, seeds=SEEDS)
    found = 0.5 * (lo + hi)
    print(f"{case}: predicted {predicted:.4f}, runs turn unstable between {lo:.4f} and {hi:.4f}"
          f" ({found / predicted:.2f} of it)")
    assert WITHIN[0] * predicted <= found <= WITHIN[1] * predicted, (case, predicted, lo, hi)


def test_with_the_breathing_patient_and_the_probe_the_scenarios_gain_settles_well_inside():
    """The named scenario as it is: its K_r = 0.1 is below half the prediction, and every seed's
    run settles at 0.6 of the prediction (the band's lower end)."""
    sc = load_scenario("liver-scan", {"experiment.master": "gauss-seidel"})
    p = predict.predict(sc.to_dict(), str(sc.path))
    assert p["stable"] and 0.1 < 0.5 * p["critical_K_r_m_per_Ns"]
    assert not any_seed_unstable("liver-scan", WITHIN[0] * p["critical_K_r_m_per_Ns"], "gauss-seidel",
                                 8.0, {}, SEEDS)
