"""Smooth switching of the planner (docs/design.md, Smooth switching at the start, at contact and
at lift-off): the nominal DS's speed bound ramped, the planner's output slew-limited where its law
switches. Both act on the controller's held state (:class:`controller.state.ControllerState`).
"""
from __future__ import annotations

import math

__all__ = ["NO_SPEED_LIMIT", "speed_bound", "acceleration_bounded", "in_contact_transition", "in_sliding_segment",
           "lift_off_due", "lift_off_speed"]

#: v_max of the planner when no speed bound is set (m/s): the bound never acts
NO_SPEED_LIMIT = 1e9


def speed_bound(st, target: float, a_max: float, T: float) -> float:
    """The nominal DS's speed bound (m/s) for a planner sample of ``T`` (s), kept in the held state
    ``st``: ``target`` (0: none), reached from
    the last sample's bound (0 at the first) at ``a_max`` (m/s^2, ``ds.accel_max``) (docs/design.md, Smooth
    switching). A step of the nominal velocity becomes a ramp, so the barrier controller's
    velocity error ``e_2``, and with it the robust term ``delta_r tanh(e_2 / eps)``, stays small
    at the start and at contact instead of stepping the joint torques at their rate limit."""
    if target <= 0:
        st.speed_bound = NO_SPEED_LIMIT
    elif a_max <= 0 or st.speed_bound >= NO_SPEED_LIMIT:
        st.speed_bound = target
    else:
        step = a_max * T
        st.speed_bound = min(target, st.speed_bound + step) if target > st.speed_bound \
            else max(target, st.speed_bound - step)
    return st.speed_bound


def acceleration_bounded(st, xdl, a_max: float, normal_accel_max: float, T: float, normal=None):
    """``xi_a_dot`` (m/s) moved from the last sample's (held in ``st``) by at most ``a_max T``
    (``ds.accel_max``, a planner sample of ``T`` s), where
    the planner switches laws: over the contact transition (free-space to contact modulation,
    the force ramp) and in the lift-off (the scan's velocity to the withdrawal's), and after
    either until the bounded output has caught up with the law's. In contact (``normal`` the
    unit direction of F_d, W) only the part across the normal is bounded: along it the force
    loop acts, and a rate limit inside that loop is a lag that sustains a slow oscillation
    (a light press, a stiff tissue). Only at the first contact, while the approach's velocity
    along the normal turns into the force loop's, does that part move at most at
    ``ds.normal_accel_max`` (0: a step), until it has caught up: a bumpless entry, after which
    the force loop is unbounded. A safety retract is not bounded either."""
    prev = st.xa_dot
    if a_max <= 0:
        return xdl
    d = [xdl[i] - prev[i] for i in range(3)]
    along = 0.0
    if normal is not None:
        along = d[0] * normal[0] + d[1] * normal[1] + d[2] * normal[2]
        d = [d[i] - along * normal[i] for i in range(3)]
        if st.entering:
            a_step = normal_accel_max * T
            st.entering = abs(along) > a_step
            along = math.copysign(a_step, along) if st.entering else along
    n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    step = a_max * T
    st.slewing = n > step      # bounded until it has caught up with the law: no step at the end
    s = step / n if st.slewing else 1.0
    if normal is None:
        return [prev[i] + s * d[i] for i in range(3)]
    return [prev[i] + s * d[i] + along * normal[i] for i in range(3)]


def in_contact_transition(st, P, T: float, tk: float) -> bool:
    """From the first contact to the end of the force ramp (``force.ramp_time``), at the planner
    sample ``tk`` (s) of period ``T`` (s)."""
    return st.t_contact is not None and tk < st.t_contact + P["force.ramp_time"] - 1e-9 * T


def in_sliding_segment(st, P, T: float, tk: float, lifting: bool) -> bool:
    """In the sliding segment at ``tk``: in contact, ``scan.settle_time`` after the F_d ramp,
    before the lift-off."""
    if lifting or not st.contact or st.t_contact is None:
        return False
    return tk >= st.t_contact + P["force.ramp_time"] + P["scan.settle_time"] - 1e-9 * T


def lift_off_due(st, P, t0: float, T: float, tk: float, tip) -> bool:
    """Whether the scan lifts off at the planner sample ``tk`` (s): from ``scan.lift_off_time``
    (after t0, 0 = never), or once the tip (``tip``, m, W, as measured) is ``scan.length`` (m,
    0 = no such end) in a straight line from where the sliding segment began. A scan that ends
    when its path is covered takes as long as the patient needs; the time stays its latest end.
    Once due it stays due (``st.lifted``)."""
    if st.lifted:
        return True
    lift, length = P["scan.lift_off_time"], P["scan.length"]
    if lift > 0 and tk >= t0 + lift - 1e-9 * T:
        st.lifted = True
    elif length > 0 and in_sliding_segment(st, P, T, tk, False):
        if st.slide_start is None:
            st.slide_start = tuple(tip)
        st.lifted = _distance(tip, st.slide_start) >= length
    return st.lifted


def lift_off_speed(st, P, tip) -> float:
    """The scan's lift-off speed (m/s) along the outward normal at a planner sample with the tip at
    ``tip`` (m, W, as measured): ``scan.lift_off_speed`` until the tip is ``scan.lift_off_distance``
    (m, 0 = no such end) from where the lift-off began, then 0: the probe is held clear of the skin
    instead of going on along a tilted normal towards the end of the arm's reach."""
    if st.lift_start is None:
        st.lift_start = tuple(tip)
    limit = P["scan.lift_off_distance"]
    if limit > 0 and _distance(tip, st.lift_start) >= limit:
        return 0.0
    return P["scan.lift_off_speed"]


def _distance(a, b) -> float:
    """The straight-line distance (m) between the points ``a`` and ``b`` (m, W)."""
    return ((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2) ** 0.5
