"""When the scan lifts off (controller.switching.lift_off_due): at scan.lift_off_time, or once the
measured tip is scan.length from where the sliding segment began, whichever comes first; once
due it stays due; the lift-off then goes on at scan.lift_off_speed for scan.lift_off_distance."""
from __future__ import annotations

from controller.state import ControllerState
from controller.switching import lift_off_due, lift_off_speed

T = 0.01
#: contact at 1 s, sliding from 1.5 s (ramp 0.3 s, settle 0.2 s)
P = {"scan.lift_off_time": 20.0, "scan.length": 0.1, "force.ramp_time": 0.3, "scan.settle_time": 0.2}


def _state():
    st = ControllerState.start(0.0, 4, 0.0)
    st.contact, st.t_contact = True, 1.0
    return st


def _first_due(params, speed=0.02):
    """The first planner sample (s) at which the lift-off is due, the tip sliding along x at
    ``speed`` (m/s) from t = 0."""
    st = _state()
    for k in range(3000):
        tk = k * T
        if lift_off_due(st, params, 0.0, T, tk, (speed * tk, 0.05, 0.1)):
            return tk, st
    return None, st


def test_the_scan_lifts_off_once_its_path_is_covered():
    tk, st = _first_due(P)
    # 0.1 m at 0.02 m/s from the sliding segment's start at 1.5 s
    assert abs(tk - 6.5) < 1.5 * T
    assert st.slide_start[0] == 0.02 * 1.5
    assert lift_off_due(st, P, 0.0, T, tk + T, (0.0, 0.0, 0.0))      # it stays due


def test_a_slower_slide_lifts_off_later_and_the_time_is_the_latest_end():
    slow, _ = _first_due(P, speed=0.01)
    assert abs(slow - 11.5) < 1.5 * T
    capped, _ = _first_due({**P, "scan.lift_off_time": 8.0}, speed=0.01)
    assert capped == 8.0


def test_without_a_length_only_the_time_ends_the_scan():
    tk, st = _first_due({**P, "scan.length": 0.0})
    assert tk == 20.0 and st.slide_start is None


def test_the_lift_off_stops_once_the_probe_is_its_distance_from_the_skin():
    params = {"scan.lift_off_speed": 0.01, "scan.lift_off_distance": 0.03}
    st = _state()
    speeds = [lift_off_speed(st, params, (0.6, 0.05, 0.1 + 0.01 * k * T)) for k in range(400)]
    assert st.lift_start == (0.6, 0.05, 0.1)
    moving = [s for s in speeds if s > 0]
    assert set(speeds) == {0.01, 0.0} and len(moving) == 300          # 3 cm at 1 cm/s
    assert speeds[:300] == moving                                     # then held
    # without a distance it goes on to the run's end
    st = _state()
    assert {lift_off_speed(st, {**params, "scan.lift_off_distance": 0.0}, (0.6, 0.05, 0.1 + k * 1e-3))
            for k in range(400)} == {0.01}
