"""Physical passivity at the probe–tissue port: the plant's port and stored energy, the verdict
both ways (Table I passive, negative damping not), and the observer's view kept apart."""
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
        probe.position_start[3]: -0.005
    controller:
      block: tests.support.blocks:DampingServoCommand
      parameters: {{beta: {beta}, v_max: 1.0, "push[3]": -0.05}}
  connections:
    - {{from: "plant.probe.position[*]", to: "controller.probe.position[*]"}}
    - {{from: "plant.probe.velocity[*]", to: "controller.probe.velocity[*]"}}
    - {{from: "controller.probe.position_cmd[*]", to: "plant.probe.position_cmd[*]"}}
    - {{from: "controller.probe.velocity_cmd[*]", to: "plant.probe.velocity_cmd[*]"}}
  order: [controller, plant]
  init_order: [plant, controller]
experiment: {{stop_time: {stop}, step_size: 0.001}}
passivity: {{tank_J: 1.0}}
"""


def _run(tmp_path, name, beta, c=5.0, stop=4.0):
    p = tmp_path / f"{name}.yaml"
    p.write_text(DAMPING.format(beta=beta, c=c, stop=stop))
    out = tmp_path / name
    res = run_scenario(p, out_dir=out, write_report=False)
    assert res.status == "ok"
    return json.loads((out / "metrics.json").read_text()), as_columns(pq.read_table(out / "results.parquet"))


def test_table_i_liver_scan_is_passive_at_the_port(tmp_path):
    """Table I (liver scan, Panda, full run): the probe delivers about 0.09 J to the abdomen, all
    of it dissipated by the Hunt–Crossley damping once the probe has lifted off (the tissue gives
    its stored energy back on the way out), well within the 1 J tank budget."""
    out = tmp_path / "liver"
    assert run_scenario("liver-scan", out_dir=out, write_report=True).status == "ok"
    m = json.loads((out / "metrics.json").read_text())
    assert m["passivity_verdict"] == "passive"
    assert m["passivity_budget_J"] == pytest.approx(1.0)
    assert m["port_energy_delivered_J"] == pytest.approx(0.091, abs=0.01)
    assert m["passivity_margin_min_J"] == pytest.approx(1.0 - m["port_energy_delivered_max_J"])
    assert m["passivity_margin_min_J"] > 0.8
    assert m["environment_stored_energy_J"] == 0.0                 # lifted off: nothing stored
    assert m["port_energy_delivered_max_J"] > m["port_energy_delivered_J"]   # returned at lift-off
    assert m["environment_dissipated_J"] == pytest.approx(
        m["port_energy_delivered_J"] - m["environment_stored_energy_J"], abs=1e-9)
    assert m["environment_dissipated_J"] > 0.05          # damping c = 5 s/m dissipates
    # the observer's view is a different number, labelled as the observer's
    assert abs(m["po_energy_J"] - m["port_energy_delivered_J"]) > 0.05
    html = (out / "report.html").read_text()
    assert 'id="passivity-margin"' in html and "the observer" in html


def test_negative_damping_is_not_passive_and_damping_is(tmp_path):
    # d_s beta = +150 N s/m: the probe pumps energy into the tissue bounce after bounce (about
    # 1.35 J within 3 s) until the clipped command throws it off the patch
    active, cols = _run(tmp_path, "active", beta=1.0, stop=3.0)
    assert active["passivity_verdict"] == "not passive"
    assert active["passivity_margin_min_J"] < -0.3
    assert active["port_energy_delivered_max_J"] > 1.3
    passive, _ = _run(tmp_path, "passive", beta=-1.0, stop=3.0)  # a damped constant push
    assert passive["passivity_verdict"] == "passive"
    assert passive["port_energy_delivered_J"] == pytest.approx(0.0376, rel=0.05)
    # the plant's integrated port energy equals the trapezoid of the recorded true signals
    s_plant = energy.margin_series(cols, {"tank_J": 1.0})
    s_rec = energy.margin_series({k: v for k, v in cols.items() if k != "plant.contact.port_energy"},
                            {"tank_J": 1.0})
    assert np.allclose(s_plant["delivered"], s_rec["delivered"], atol=1e-9)
    assert s_plant["margin"][-1] == pytest.approx(1.0 - s_plant["delivered"][-1])


def test_undamped_flat_tissue_stores_what_it_receives(tmp_path):
    """c = 0 on a flat patch: the contact force is a gradient field, so the energy delivered equals
    the elastic energy stored (dissipation ~ 0, up to the trapezoid's error)."""
    m, _ = _run(tmp_path, "elastic", beta=-1.0, c=0.0, stop=1.0)
    assert m["environment_stored_energy_J"] > 0.03
    assert abs(m["environment_dissipated_J"]) < 0.02 * m["environment_stored_energy_J"]


def test_margin_series_budget_from_tank_column_and_initial_storage():
    t = np.arange(5) * 0.1
    cols = {"time": t, "plant.contact.port_energy": np.array([0.0, -0.2, -0.6, -1.1, -1.0]),
            "controller.tank.energy": np.array([0.8, 0.7, 0.6, 0.5, 0.4])}
    s = energy.margin_series(cols, {"initial_storage_J": 0.25})
    assert s["budget"] == pytest.approx(1.05)                   # kinetic + first tank value
    assert np.allclose(s["margin"], [1.05, 0.85, 0.45, -0.05, 0.05])
    assert energy.margin_series({"time": t}) is None                 # no port signals
