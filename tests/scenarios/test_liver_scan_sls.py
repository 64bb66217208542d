"""liver-scan on a viscoelastic liver: ``--set ...tissue.law=sls`` with the abdomen's equilibrium
stiffness (850 N/m) and the law's liver defaults. The run completes and its energy balance closes
(the arm's springs in the stored energy, its dashpot in the damping); the prediction says it does
not model the law and names a stand-in (Kelvin-Voigt with the instantaneous stiffness and no
damper), whose predicted boundary is conservative against the runs: the scan holds its force below
it and rings above it, as it rings at the scenario's own K_r = 0.1 (docs/design.md, The liver's
standard linear solid)."""
from __future__ import annotations

import numpy as np
import pytest

from analysis import predict
from cosim.scenario.schema import load_scenario
from tests.support.runs import run_cli

PP, CP = "components.plant.parameters", "components.controller.parameters"
#: a still patient: breathing moves the ringing contact off its limit cycle (the runs then read
#: 0.18 N of oscillation at K_r = 0.1), and these tests hold the law's own boundary
SLS = (f"{PP}.tissue.law=sls", f"{PP}.tissue.stiffness=850", f"{PP}.tissue.breathing_amplitude=0")
#: what the prediction's note names: the SLS's instantaneous stiffness (1 + r) k, no damper
STAND_IN = {f"{PP}.tissue.law": "kelvin-voigt", f"{PP}.tissue.stiffness": 1700.0,
            f"{PP}.tissue.viscous_damping": 0.0}
RINGS = ("force_error_oscillation_amplitude_N", 0.5)      # the scenario's oscillation criterion


@pytest.fixture(scope="module")
def stand_in_critical_K_r():
    sc = load_scenario("liver-scan", STAND_IN)
    p = predict.predict(sc.to_dict(), str(sc.path))
    assert p["applicable"] and p["stable"] is False        # unstable at the scenario's K_r = 0.1
    return p["critical_K_r_m_per_Ns"]


def _balance(m):
    return abs(m["energy_balance_residual_J"]) / m["port_energy_delivered_J"]


def test_the_scan_on_sls_completes_within_its_criteria_at_a_lower_gain_and_its_energy_balances(tmp_path):
    m, c = run_cli("liver-scan", tmp_path, None, *SLS, f"{CP}.adapt.K_r=0.03")   # exit 0: all criteria
    assert m["status"] == "ok" and m["verdict"] == "pass"
    assert m["scan_distance_m"] >= 0.15 and m["scan_force_rms_error_N"] < 0.2
    assert _balance(m) < 1e-5, m["energy_balance_residual_J"]
    assert c["plant.contact.damping_energy"][-1] > 0.0                    # the dashpot dissipated
    # lifted off, the surface is still recovering a second later: its springs hold energy, which
    # the Maxwell arm's dashpot then dissipates
    t, stored = c["time"], c["plant.contact.stored_energy"]
    last = int(np.flatnonzero(c["plant.contact.force_normal"] > 0.0)[-1])
    later = int(np.searchsorted(t, t[last] + 1.0))
    assert c["plant.contact.force_normal"][-1] == 0.0 and stored[later] > 1e-3
    assert m["environment_stored_energy_J"] < 0.5 * stored[later]
    assert m["prediction"]["applicable"] is False
    reason = m["prediction"]["reason"]
    assert "tissue.law" in reason and "'sls'" in reason and "kelvin-voigt" in reason


def test_at_the_scenarios_gain_the_scan_on_sls_rings_and_its_energy_still_balances(tmp_path):
    m, _ = run_cli("liver-scan", tmp_path, None, *SLS, criteria=False)
    assert m["status"] == "ok"
    assert m[RINGS[0]] > RINGS[1] and m["force_error_sign_change_rate_Hz"] > 5.0
    assert _balance(m) < 1e-5, m["energy_balance_residual_J"]


@pytest.mark.parametrize("factor, rings", [(0.9, False), (1.7, False)])
def test_the_stand_ins_boundary_is_conservative_on_the_runs(tmp_path, stand_in_critical_K_r, factor, rings):
    """The stand-in predicts the scan to ring from K_r = 0.040 m/(N s); the scan on SLS with the
    0.4 kg probe holds its force up to 0.07 and rings from 0.08 and at the scenario's 0.1 (the test
    above): the prediction is conservative, by more than 1.7 times."""
    assert 0.03 < stand_in_critical_K_r < 0.05
    K_r = factor * stand_in_critical_K_r
    m, _ = run_cli("liver-scan", tmp_path, None, *SLS, f"{CP}.adapt.K_r={K_r:.6g}", criteria=False)
    assert (m[RINGS[0]] > RINGS[1]) is rings, (K_r, m[RINGS[0]])
