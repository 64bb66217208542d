"""The working point a scenario is analysed at lies on the path its run takes."""
import re

from analysis import maps, reduction, workpoint


def _x(cfg):
    return float(re.search(r"abdomen surface at x = ([0-9.]+) m", " ".join(cfg.working_point)).group(1))


def test_abdomen_scans_are_analysed_where_the_probe_slides():
    import yaml

    from cosim.scenario.schema import SCENARIO_DIR

    # liver scan: the path runs from first contact (x = 0.460 m, where the approach along the
    # planned landing's normal meets the body, the normal 9.2 degrees from the vertical) towards
    # the goal; of its points the torque loop is closest to its boundary at first contact, not at
    # the stiffest point (x = 0.575 m, where the normal is tilted 17 degrees against the BLF's axes)
    ls = reduction.load("liver-scan")
    assert abs(_x(ls) - 0.460) < 0.003 and 0.14 < abs(ls.tilt) < 0.18
    data = yaml.safe_load((SCENARIO_DIR / "liver-scan.yaml").read_text())
    pts = workpoint.working_points(data, "liver-scan", 5.0)
    xs = [p.point[0] for p in pts]
    assert 0.46 < min(xs) and max(xs) < 0.71
    stiffest = max(pts, key=lambda p: p.stiffness)
    C = data["system"]["components"]["controller"]["parameters"]
    P = data["system"]["components"]["plant"]["parameters"]
    at_stiffest = ls.with_(stiffness=stiffest.stiffness, Q=stiffest.Q, target_depth=stiffest.target_depth,
                           **reduction._torque_frame(C, P, stiffest))
    k_chosen = maps.critical_value(ls, "K_r", "gauss-seidel", hi=10)
    assert maps.critical_value(at_stiffest, "K_r", "gauss-seidel", hi=10) > 1.2 * k_chosen
    # the paper's Sec. V set-up: the same body; its run is stable and so is its prediction
    p5 = reduction.load("paper-sec5")
    assert 0.48 < _x(p5) < 0.71
    assert maps.radius(p5, "gauss-seidel") < 1.0


def test_the_first_contact_is_where_the_path_from_the_start_tip_enters_the_body():
    import yaml

    from cosim.scenario.schema import SCENARIO_DIR

    data = yaml.safe_load((SCENARIO_DIR / "liver-scan.yaml").read_text())
    C = data["system"]["components"]["controller"]["parameters"]
    P = data["system"]["components"]["plant"]["parameters"]
    goal = workpoint.np.array([C["ds.goal[1]"], C["ds.goal[2]"], C["ds.goal[3]"]])
    x = workpoint._first_contact_x(P, C, goal, (0.5, -0.1), 0.25)
    shift = workpoint.np.array([C["ds.approach_shift[1]"], C["ds.approach_shift[2]"], C["ds.approach_shift[3]"]])
    # the approach towards its own target meets the skin at the planned landing (the header)
    assert abs(workpoint._first_contact_x(P, C, goal + shift, (0.5, -0.1), 0.25) - 0.460) < 0.002
    assert abs(x - 0.516) < 0.005          # the line from the start tip to ds.goal itself, without the approach's target
    assert workpoint._first_contact_x(P, C, goal, (0.5, -0.1), 0.01) is None   # a body it never meets


def test_the_reduction_is_remembered_per_scenario_content(tmp_path, monkeypatch):
    import copy

    import yaml

    from cosim.scenario.schema import SCENARIO_DIR

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    data = yaml.safe_load((SCENARIO_DIR / "case2.yaml").read_text())
    first = reduction.from_scenario(data, "case2")
    files = list((tmp_path / "cosim-tissue" / "stability").glob("*.json"))
    assert len(files) == 1
    assert reduction.from_scenario(data, "case2") == first == reduction.reduce_scenario(data, "case2")
    other = copy.deepcopy(data)
    other["system"]["components"]["plant"]["parameters"]["tissue.stiffness"] = 1700.0
    assert reduction.from_scenario(other, "case2").stiffness == 1700.0
    assert len(list((tmp_path / "cosim-tissue" / "stability").glob("*.json"))) == 2
    files[0].write_text("{not json")                 # a damaged entry is computed again
    assert reduction.from_scenario(data, "case2") == first
