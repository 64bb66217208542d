"""The working point a scenario is analysed at lies on the path its run takes."""
import re

from analysis import config, maps, workpoint


def _x(cfg):
    return float(re.search(r"abdomen surface at x = ([0-9.]+) m", " ".join(cfg.working_point)).group(1))


def test_abdomen_scans_are_analysed_where_the_probe_slides():
    # liver scan: first contact at x = 0.48 m, the slide towards the goal beyond x = 0.7 m; the
    # stiffest point of k(x) = k0 (1 + 0.3 sin(2 pi (x - 0.5) / 0.3)) on it is x = 0.575 m
    ls = config.load("liver-scan")
    assert 0.56 < _x(ls) < 0.59 and abs(ls.stiffness - 7800.0) < 5.0
    assert 15.0 < abs(ls.tilt) * 180 / 3.14159 < 20.0
    # the paper's Sec. V set-up: the same stretch; its run is stable and so is its prediction
    p5 = config.load("paper-sec5")
    assert 0.5 < _x(p5) < 0.66
    assert maps.radius(p5, "gauss-seidel") < 1.0


def test_the_first_contact_is_where_the_path_from_the_start_tip_enters_the_body():
    import yaml

    from cosim.scenario.schema import SCENARIO_DIR

    data = yaml.safe_load((SCENARIO_DIR / "liver-scan.yaml").read_text())
    C = data["system"]["components"]["controller"]["parameters"]
    P = data["system"]["components"]["plant"]["parameters"]
    goal = workpoint.np.array([C["ds.goal[1]"], C["ds.goal[2]"], C["ds.goal[3]"]])
    x = workpoint._first_contact_x(P, C, goal, (0.5, -0.1), 0.25)
    assert abs(x - 0.48) < 0.01            # the scenario's header: the probe meets the skin at x = 0.48 m
    assert workpoint._first_contact_x(P, C, goal, (0.5, -0.1), 0.01) is None   # a body it never meets
