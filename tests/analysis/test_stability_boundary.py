"""Plus/minus-epsilon tests: the linear boundary vs nonlinear simulation of the same loop."""
import pytest

from analysis import config

from analysis import nonlinear
from analysis.maps import critical_value
from tests.support.stability import EPS, assert_kr_boundary

# the unfiltered reduced loop (cutoff = 0); the scenario's F/T low-pass: tests/analysis/test_stability_filter.py
SERVO = config.BUILTIN["liver-scan"].with_(exponent=1.5, damping=0.0, cutoff=0.0)
CASES = [(k, H, m) for k in (2.0e4, 5.0e4) for H in (0.002, 0.005) for m in ("gauss-seidel", "jacobi")]


@pytest.mark.parametrize("k,H,master", CASES)
def test_servo_boundary_matches_nonlinear(k, H, master):
    assert_kr_boundary(SERVO.with_(stiffness=k, step_size=H), master)


@pytest.mark.parametrize("master", ["gauss-seidel", "jacobi"])
def test_damped_tissue_boundary_matches_nonlinear(master):
    """Hunt-Crossley damping: the sampled force carries c_eff * velocity (a delayed velocity loop)."""
    cfg = SERVO.with_(stiffness=2.0e4, damping=2.0, step_size=0.005)
    kc = critical_value(cfg, "K_r", master, hi=100)
    assert kc is not None and kc > 0
    assert nonlinear.simulate(cfg.with_(K_r=kc * (1 - EPS)), master=master, steps=800).verdict == "stable"
    assert nonlinear.simulate(cfg.with_(K_r=kc * (1 + EPS)), master=master, steps=800).verdict == "unstable"


@pytest.mark.parametrize("H", [0.01, 0.05])
@pytest.mark.parametrize("master", ["gauss-seidel", "jacobi"])
def test_case1_step_boundary_matches_nonlinear(H, master):
    """Ideal tracking (case 1 field, k = 8 N/m^2, n = 2): critical K_r and critical H."""
    cfg = config.BUILTIN["case1"].with_(step_size=H)
    kc = critical_value(cfg, "K_r", master)
    assert nonlinear.simulate(cfg.with_(K_r=kc * (1 - EPS)), master=master).verdict == "stable"
    assert nonlinear.simulate(cfg.with_(K_r=kc * (1 + EPS)), master=master).verdict == "unstable"
    hc = critical_value(config.BUILTIN["case1"], "H", master, hi=10)
    c1 = config.BUILTIN["case1"]
    assert nonlinear.simulate(c1.with_(step_size=hc * (1 - EPS)), master=master).verdict == "stable"
    assert nonlinear.simulate(c1.with_(step_size=hc * (1 + EPS)), master=master).verdict == "unstable"


TORQUE = [config.BUILTIN["case1"].with_(plant="torque"),
          config.BUILTIN["case2"].with_(plant="torque", mass=3.0)]


@pytest.mark.parametrize("cfg", TORQUE, ids=["case1-torque", "case2-torque-3kg"])
@pytest.mark.parametrize("master", ["gauss-seidel", "jacobi"])
def test_torque_mode_step_boundary_matches_nonlinear(cfg, master):
    """tan-BLF torque mode (Table I gains) on a force-driven probe: critical H, +-eps."""
    hc = critical_value(cfg, "H", master, hi=1.0)
    assert hc is not None and hc > 0
    assert nonlinear.simulate(cfg.with_(step_size=hc * (1 - EPS)), master=master, steps=800,
                              perturbation=1e-6).verdict == "stable"
    assert nonlinear.simulate(cfg.with_(step_size=hc * (1 + EPS)), master=master, steps=800,
                              perturbation=1e-6).verdict == "unstable"
    assert critical_value(cfg, "H", "jacobi", hi=1.0) <= critical_value(cfg, "H", "gauss-seidel", hi=1.0)
