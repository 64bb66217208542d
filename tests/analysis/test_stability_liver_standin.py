"""The liver scan's predicted critical K_r against bisected nonlinear runs of the scan with a
stand-in for the arm (tests/support/arm_standin.py: a point mass with the Panda's task inertia
driven by the controller block's own task force, on the scenario's tissue and sensor).

The stand-in keeps what the small-signal model describes and leaves out the torque-rate limit; the
Panda's own runs, which meet it at first contact, are checked against the first-contact prediction
in tests/analysis/test_stability_liver_runs.py (docs/design.md, Stability analysis of a scenario).
"""
import pytest
import yaml

import numpy as np

from analysis import maps, reduction, workpoint
from cosim.scenario.schema import SCENARIO_DIR
from tests.support.arm_standin import Q_START, liver_scan_standin
from tests.support.boundary import bisect_K_r

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("master", ["gauss-seidel", "jacobi"])
def test_predicted_critical_K_r_is_where_the_standin_runs_turn_unstable(tmp_path, master):
    data = yaml.safe_load((SCENARIO_DIR / "liver-scan.yaml").read_text())
    cfg = reduction.load("liver-scan")
    point = [float(s) for s in cfg.working_point[1].split("x = ")[1].split(" m")[:1]]
    wp = next(w for w in workpoint.working_points(data, "liver-scan", cfg.F_d) if abs(w.point[0] - point[0]) < 3e-3)
    Lam = np.array(workpoint._panda_inertia(tuple(wp.point), Q_START, (0.0, 0.0, 0.2))).reshape(3, 3)
    path = tmp_path / "liver-scan-standin.yaml"
    path.write_text(yaml.safe_dump(liver_scan_standin(data, Lam)))
    predicted = maps.critical_value(cfg, "K_r", master, hi=100)
    lo, hi = bisect_K_r(str(path), master, 0.85 * predicted, 1.15 * predicted, 7.5, {}, halvings=4)
    found = 0.5 * (lo + hi)
    assert abs(found - predicted) <= 0.10 * found, (master, predicted, lo, hi)
