"""Passivity with storage at the probe–tissue port: the plant's kinetic, port and tissue energies,
the verdict both ways (negative damping not passive, damping passive; a budget worded as one),
the tissue's balance from its own terms, and the observer's view kept apart."""
from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from cosim.runs import run_scenario
from cosim.results.metrics import energy
from cosim.results.columns import as_columns

DAMPING = """name: damping-probe
description: probe on a flat Hunt-Crossley patch, commanded by a viscous velocity gain
system:
  components:
    plant:
      block: plant.block:ProbePlant
      parameters:
        tissue.environment: flat
        tissue.surface_height: -0.01
        tissue.damping: {c}
        probe.position_start[3]: {z0}
    controller:
      block: tests.support.blocks:DampingServoCommand
      parameters: {{beta: {beta}, v_max: 1.0, "push[3]": {push}}}
  connections:
    - {{from: "plant.probe.position[*]", to: "controller.probe.position[*]"}}
    - {{from: "plant.probe.velocity[*]", to: "controller.probe.velocity[*]"}}
    - {{from: "controller.probe.position_cmd[*]", to: "plant.probe.position_cmd[*]"}}
    - {{from: "controller.probe.velocity_cmd[*]", to: "plant.probe.velocity_cmd[*]"}}
  order: [controller, plant]
  init_order: [plant, controller]
experiment: {{stop_time: {stop}, step_size: 0.001}}
"""


def _run(tmp_path, name, beta, c=5.0, stop=4.0, push=-0.05, z0=-0.005):
    p = tmp_path / f"{name}.yaml"
    p.write_text(DAMPING.format(beta=beta, c=c, stop=stop, push=push, z0=z0))
    out = tmp_path / name
    res = run_scenario(p, out_dir=out, write_report=False)
    assert res.status == "ok"
    return json.loads((out / "metrics.json").read_text()), as_columns(pq.read_table(out / "results.parquet"))


def test_liver_scan_stays_within_its_stated_budget_and_says_so(tmp_path):
    """Table I on the liver scan: the robot has given the abdomen about 0.04 J at the end (up to
    0.09 J during the scan); friction over the slide dissipates 0.08 J, the breathing surface's
    work the rest; with its kinetic energy that is within the 0.5 J budget the scenario states,
    and the verdict says "within an energy budget", not "passive"."""
    out = tmp_path / "liver"
    assert run_scenario("liver-scan", out_dir=out, write_report=True).status == "ok"
    m = json.loads((out / "metrics.json").read_text())
    assert m["passivity_verdict"] == "within an energy budget of 0.5 J"
    assert m["passivity_budget_J"] == 0.5
    assert m["port_energy_delivered_J"] == pytest.approx(0.043, abs=0.01)
    assert m["port_energy_delivered_max_J"] == pytest.approx(0.087, abs=0.01)
    assert 0.0 < m["passivity_margin_min_J"] < 0.5 - m["port_energy_delivered_J"]
    assert 0.0 < m["robot_kinetic_energy_max_J"] < 0.1
    # the balance from its own terms: friction most of it, the residual a small figure
    assert m["environment_friction_J"] > 0.9 * m["port_energy_delivered_J"]
    assert m["environment_damping_J"] > 0.0
    assert m["environment_dissipated_J"] == pytest.approx(
        m["environment_friction_J"] + m["environment_damping_J"], abs=1e-12)
    assert m["energy_balance_residual_J"] != 0.0
    assert abs(m["energy_balance_residual_J"]) < 1e-3 * m["port_energy_delivered_J"] + 1e-5
    # the observer's view is a different number, labelled as the observer's
    assert abs(m["po_energy_J"] - m["port_energy_delivered_J"]) > 0.05
    html = (out / "report.html").read_text()
    # the energy panel: W, S, tank and observer side by side, one line each on what it measures
    assert 'id="plot-energy"' in html
    for words in ("<b>W</b>", "<b>S = T + E_tank</b>", "<b>tank</b>", "<b>observer ∫P_tot</b>",
                  "not the verdict"):
        assert words in html, words


@pytest.mark.parametrize("beta", [0.3, 0.5])
def test_negative_damping_is_not_passive(tmp_path, beta):
    """Velocity feedback gains +0.3 and +0.5 (negative damping d_s beta on the servo): the probe
    bounces off the patch and is thrown; the energy went into its motion as much as into the
    tissue, so a check of the delivered energy alone would pass it. With storage it fails."""
    active, _ = _run(tmp_path, f"active-{beta}", beta=beta, stop=3.0)
    assert active["passivity_verdict"] == "not passive"
    assert active["passivity_margin_min_J"] < -0.1
    assert active["robot_kinetic_energy_max_J"] > 0.05


def test_damping_is_passive_and_the_port_energy_matches_the_recorded_signals(tmp_path):
    """A damper alone (no push) on a probe that starts 5 mm into the tissue: the tissue pushes it
    out and gives it energy, which the damper and the probe's motion take: passive."""
    passive, cols = _run(tmp_path, "passive", beta=-1.0, stop=3.0, push=0.0, z0=-0.015)
    assert passive["port_energy_delivered_J"] < 0.0           # the tissue gave energy back
    assert passive["passivity_verdict"] == "passive"
    assert passive["passivity_margin_min_J"] >= -1e-9
    # the plant's integrated port energy equals the trapezoid of the recorded true signals
    s_plant = energy.margin_series(cols)
    s_rec = energy.margin_series({k: v for k, v in cols.items() if k != "plant.contact.port_energy"})
    assert np.allclose(s_plant["delivered"], s_rec["delivered"], atol=1e-9)
    assert s_plant["margin"][-1] == pytest.approx(
        s_plant["storage"][0] - s_plant["storage"][-1] - s_plant["delivered"][-1])


def test_a_budget_is_worded_as_one(tmp_path):
    """The same negative damping under a budget large enough reads "within an energy budget",
    never "passive"; under a small one "beyond"."""
    m, cols = _run(tmp_path, "active", beta=0.3, stop=3.0)
    need = -m["passivity_margin_min_J"]
    for budget, words in ((2 * need, "within"), (0.5 * need, "beyond")):
        s = energy.margin_series(cols, {"budget_J": budget})
        got = energy.verdict_words(float(np.min(s["margin"])), budget, 1e-9)
        assert got == f"{words} an energy budget of {budget:g} J"


def test_undamped_flat_tissue_stores_what_it_receives(tmp_path):
    """c = 0 on a flat patch: the contact force is a gradient field with no damping, so the energy
    delivered is the elastic energy stored and what friction takes (none here), and the damping
    term reads zero from its own power."""
    m, _ = _run(tmp_path, "elastic", beta=-1.0, c=0.0, stop=1.0)          # a damped constant push
    assert m["environment_stored_energy_J"] > 0.03
    assert m["environment_damping_J"] == pytest.approx(0.0, abs=1e-12)
    assert abs(m["energy_balance_residual_J"]) < 0.02 * m["environment_stored_energy_J"]


def test_margin_series_counts_the_kinetic_energy_and_the_tank():
    t = np.arange(5) * 0.1
    cols = {"time": t, "plant.contact.port_energy": np.array([0.0, -0.2, -0.6, -1.1, -1.0]),
            "plant.energy.kinetic": np.array([0.0, 0.1, 0.1, 0.0, 0.0]),
            "controller.tank.energy": np.array([1.0, 0.7, 0.4, 0.0, 0.0])}
    s = energy.margin_series(cols, {"budget_J": 0.2})
    # S = T + tank: [1.0, 0.8, 0.5, 0.0, 0.0]; margin = S(0) + B - S - W
    assert np.allclose(s["storage"], [1.0, 0.8, 0.5, 0.0, 0.0])
    assert np.allclose(s["margin"], [0.2, 0.2, 0.1, 0.1, 0.2])
    assert energy.margin_series({"time": t}) is None                 # no port signals
    no_kinetic = energy.margin_series({k: v for k, v in cols.items() if k != "plant.energy.kinetic"})
    assert no_kinetic["margin"] is None                              # no verdict without it
