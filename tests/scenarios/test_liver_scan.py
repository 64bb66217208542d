"""liver-scan scans inside the Panda's limits: approach <= 0.05 m/s, contact, slide at a clinical
speed pressing F_d, lift off. Targets at 3, 5 and 7 N on shortened runs (7.5 s: the tare to 0.5 s,
contact at 3.86 s, sliding segment from 4.63 s), the >= 15 cm slide and the lift-off once the path
is covered on one full run (17 s)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.support.runs import run_cli

CP = "components.controller.parameters"
GAMMA = 0.05          # Table I, m


def _run(out: Path, stop: float | None, *sets: str):
    # a shortened scan is not judged by the criteria of the full one
    return run_cli("liver-scan", out, stop, *sets, criteria=stop is None)


def _contact_index(c) -> int:
    F = np.sqrt(sum(c[f"plant.contact.force[{i}]"] ** 2 for i in (1, 2, 3)))
    idx = np.flatnonzero(F > 0.1)
    assert idx.size, "no contact"
    return int(idx[0])


def _speed(c):
    return np.sqrt(sum(c[f"plant.probe.velocity[{i}]"] ** 2 for i in (1, 2, 3)))


@pytest.mark.parametrize("F_d", [3.0, 5.0, 7.0])
def test_targets_while_sliding(tmp_path, F_d):
    m, c = _run(tmp_path, 7.5, f"{CP}.force.setpoints={F_d:g}")
    assert m["status"] == "ok" and m["safety_events"] == []
    t = c["time"]
    ic = _contact_index(c)
    assert np.max(_speed(c)[:ic + 1]) <= 0.05                     # approach and touch-down
    assert m["scan_start_s"] is not None and m["scan_end_s"] == pytest.approx(t[-1])
    assert m["scan_end_s"] - m["scan_start_s"] > 2.5              # the shortened sliding segment
    seg = c["controller.scan.sliding"] > 0.5
    assert np.all(c["controller.force.desired_normal"][seg] == pytest.approx(F_d))
    assert m["scan_force_rms_error_N"] < 0.2, m["scan_force_rms_error_N"]
    assert m["scan_force_max_error_N"] < 0.6, m["scan_force_max_error_N"]
    assert m["scan_contact_losses"] == 0 and m["scan_contact_loss_time_s"] == 0.0
    assert 0.010 <= m["scan_speed_mean_m_s"] <= 0.030 and m["scan_speed_max_m_s"] <= 0.030
    assert m["tracking_error_max_m"] < GAMMA and m["barrier_margin_min_m"] > 0.0
    assert max(m["joint_torque_utilisation_max"]) <= 0.8
    assert max(m["joint_velocity_utilisation_max"]) <= 0.8
    first = (t >= t[ic]) & (t < t[ic] + 1.5)
    assert np.max(c["plant.contact.force_normal"][first]) <= F_d + 2.0   # first-contact peak


def test_full_scan_slides_15_cm_and_lifts_off(tmp_path):
    m, c = _run(tmp_path, None)
    t = c["time"]
    assert m["status"] == "ok" and t[-1] == pytest.approx(17.0)
    # the scan ends when its 0.155 m path is covered (scan.length), before its latest end at 15 s
    assert m["scan_distance_m"] == pytest.approx(0.155, abs=0.001)
    assert 11.5 < m["scan_end_s"] < 13.0
    assert m["scan_contact_losses"] == 0
    x = c["plant.probe.position[1]"]
    seg = c["controller.scan.sliding"] > 0.5
    assert x[seg][-1] - x[seg][0] > 0.12                          # across the stiffness variation in x
    k = c["plant.tissue.local_stiffness"][seg]
    assert k.max() / k.min() > 1.2
    after = t >= m["scan_end_s"] + 0.011
    assert np.all(c["controller.force.desired_normal"][after] == 0.0)
    assert np.all(c["plant.contact.force_normal"][t >= m["scan_end_s"] + 2.0] == 0.0)  # lifted off (at 10 mm/s, the skin breathing out towards the probe)
    assert max(m["joint_torque_utilisation_max"]) <= 0.8
    assert max(m["joint_velocity_utilisation_max"]) <= 0.8
