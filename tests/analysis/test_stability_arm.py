"""The two-axis torque model of the liver scan (a point mass with the Panda's task inertia) against
the arm in joint space (analysis/arm.py: seven joints under the task torque, the orientation hold,
the null-space PD and the contact load J^T F_e, M(q) of the plant's Exudyn tree)."""
import numpy as np
import pytest
import yaml

from analysis import arm, maps, reduction, workpoint
from cosim.scenario.schema import SCENARIO_DIR


@pytest.fixture(scope="module")
def liver():
    data = yaml.safe_load((SCENARIO_DIR / "liver-scan.yaml").read_text())
    cfg = reduction.load("liver-scan")
    C = data["system"]["components"]["controller"]["parameters"]
    P = data["system"]["components"]["plant"]["parameters"]
    wp = next(w for w in workpoint.working_points(data, "liver-scan", cfg.F_d)
              if np.allclose(w.point[0], float(cfg.working_point[1].split("x = ")[1].split(" m")[0]), atol=3e-3))
    return cfg, arm.ArmPoint(*workpoint.arm_point(C, P, wp))


def _arm_critical(cfg, ap, master):
    def unstable(k):
        return max(abs(np.linalg.eigvals(arm.loop_matrix(ap, cfg.with_(K_r=k), cfg.step_size, master)))) >= 1.0
    return maps.bisect_change(unstable, 0.05, 2.0, False, 1e-3)


@pytest.mark.parametrize("master", ["gauss-seidel", "jacobi"])
def test_the_point_mass_reduction_keeps_the_arms_boundary(liver, master):
    cfg, ap = liver
    k_arm = _arm_critical(cfg, ap, master)
    k_2d = maps.critical_value(cfg, "K_r", master, hi=100)
    assert abs(k_2d - k_arm) <= 0.05 * k_arm, (master, k_2d, k_arm)


def test_the_arm_at_rest_is_a_fixed_point_and_a_large_gain_is_unstable(liver):
    cfg, ap = liver
    assert max(abs(np.linalg.eigvals(arm.loop_matrix(ap, cfg, cfg.step_size, "gauss-seidel")))) < 1.0
    assert max(abs(np.linalg.eigvals(arm.loop_matrix(ap, cfg.with_(K_r=1.0), cfg.step_size, "gauss-seidel")))) > 1.0
