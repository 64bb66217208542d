"""The probe follows the skin (orient.follow): the held orientation turns the probe's axis to the
inward normal estimated from the measured force, and the tilt metric reads the angle to the true
normal (docs/design.md, The probe follows the skin)."""
import numpy as np
import pytest

import cosim
from cosim.results.metrics.config import MetricsConfig
from cosim.results.metrics.contact import compute
from cosim.results.metrics.signals import RunSignals

CTRL = "components.controller.parameters."


def _scan(follow: bool):
    """liver-scan's slide over the top of the abdomen (x = 0.46 .. 0.62 m), judged by its criteria;
    not following, the probe keeps its start orientation (along the planned landing's normal)."""
    return cosim.run("liver-scan", set={CTRL + "orient.follow": follow}, use="block",
                     prediction=False, check=False)


@pytest.fixture(scope="module")
def scans():
    return _scan(False), _scan(True)


def _sliding_tilt_deg(run) -> float:
    """The largest angle (deg) between the probe's axis and the inward normal over the sliding segment."""
    c = run.columns
    seg = c["controller.scan.sliding"] > 0.5
    a = np.stack([c[f"plant.probe.axis[{i}]"] for i in (1, 2, 3)], axis=1)[seg]
    n = np.stack([c[f"plant.contact.normal[{i}]"] for i in (1, 2, 3)], axis=1)[seg]
    return float(np.degrees(np.max(np.arccos(np.clip(-np.sum(a * n, axis=1), -1.0, 1.0)))))


def _criterion(run, metric):
    [row] = [c for c in run.metrics["criteria"] if c["metric"] == metric]
    return row


def test_following_the_skin_keeps_the_tilt_within_5_degrees_where_holding_its_start_orientation_does_not(scans):
    held, following = scans
    assert held.status == following.status == "ok"
    assert _sliding_tilt_deg(held) > 25.0
    assert _sliding_tilt_deg(following) <= 5.0
    # over the whole contact: the probe meets the skin along the planned landing's normal
    assert following.metrics["probe_tilt_max_deg"] <= 10.0 < held.metrics["probe_tilt_max_deg"]


def test_the_tilt_criterion_fails_the_probe_held_still_and_passes_it_following(scans):
    held, following = scans
    assert not _criterion(held, "probe_tilt_max_deg")["passed"] and held.verdict == "fail"
    assert _criterion(following, "probe_tilt_max_deg")["passed"] and following.verdict == "pass"


def test_following_the_skin_stays_within_the_robots_limits_and_its_energy_budget(scans):
    _, following = scans
    m = following.metrics
    assert max(m["joint_acceleration_utilisation_max"]) <= 1.0
    assert max(m["joint_torque_rate_utilisation_max"]) <= 0.8
    assert max(m["joint_position_utilisation_max"]) <= 0.8
    assert m["passivity_margin_min_J"] >= 0.0
    assert m["scan_force_rms_error_N"] <= 0.2


def _signals(axis, normal, force):
    n = len(axis)
    cols = {"time": np.arange(n) * 1e-3}
    for name, rows in (("plant.probe.axis", axis), ("plant.contact.normal", normal),
                       ("plant.contact.force", force)):
        for i in range(3):
            cols[f"{name}[{i + 1}]"] = np.array([r[i] for r in rows], dtype=float)
    return RunSignals.of(cols, MetricsConfig(), {}, {})


def test_the_tilt_is_the_angle_between_the_axis_and_the_inward_normal_while_in_contact():
    s, c = np.sin(np.radians(30.0)), np.cos(np.radians(30.0))
    axis = [(0.0, 0.0, -1.0)] * 3
    normal = [(0.0, 0.0, 1.0), (s, 0.0, c), (1.0, 0.0, 0.0)]
    force = [(0.0, 0.0, 5.0), (5 * s, 0.0, 5 * c), (0.0, 0.0, 0.0)]    # out of contact last
    m = compute(_signals(axis, normal, force))
    assert m["probe_tilt_max_deg"] == pytest.approx(30.0)


def test_the_tilt_leaves_out_the_commanded_withdrawal():
    s, c = np.sin(np.radians(40.0)), np.cos(np.radians(40.0))
    axis = [(0.0, 0.0, -1.0)] * 2
    normal = [(0.0, 0.0, 1.0), (s, 0.0, c)]
    force = [(0.0, 0.0, 5.0), (0.0, 0.0, 1.0)]
    sig = _signals(axis, normal, force)
    assert compute(sig)["probe_tilt_max_deg"] == pytest.approx(40.0)
    cols = dict(sig.cols, **{"controller.scan.phase": np.array([2.0, 3.0])})
    assert compute(RunSignals.of(cols, MetricsConfig(), {}, {}))["probe_tilt_max_deg"] == pytest.approx(0.0)
