"""The approach's own target (ds.approach_shift): until the first contact the nominal DS is its
field moved by the shift, so a line DS heads for ds.goal + ds.approach_shift (an approach along the
registered skin normal); from the first contact on, for ds.goal itself."""
from __future__ import annotations

import numpy as np

from controller.block import ControllerBlock

START = (0.3, 0.0, 0.25)
GOAL = [0.5, 0.0, 0.25]
SHIFT = [-0.2, 0.0, -0.2]          # the approach's target (0.3, 0, 0.05): straight down


def _direction(b):
    v = np.array(b.get_by_name("ds.xi_a_dot[*]"), dtype=float)
    return v / np.linalg.norm(v)


def _run(shift, contact_at=None, steps=300):
    b = ControllerBlock(**{"ds.goal": GOAL, "ds.approach_shift": shift, "force.contact_threshold": 1.0})
    b.setup_experiment(0.0)
    b.enter_initialization_mode()
    b.set_real(b.vrs("probe.position[*]"), START)
    b.exit_initialization_mode()
    seen = []
    for k in range(steps):
        t = k * 1e-3
        if contact_at is not None and t >= contact_at:
            b.set_real(b.vrs("sensor.force[*]"), (0.0, 0.0, 5.0))    # pressing F_d: outward normal +z
        b.set_real(b.vrs("probe.position[*]"), b.get_by_name("ds.xi_a[*]"))   # an ideal probe
        b.do_step(t, 1e-3)
        seen.append((t, _direction(b)))
    return seen


def test_before_contact_the_approach_heads_for_its_own_target():
    for t, d in _run(SHIFT)[20:]:
        assert np.allclose(d, [0.0, 0.0, -1.0], atol=1e-6), (t, d)
    # without the shift the same start heads for ds.goal, along +x
    for t, d in _run([0.0, 0.0, 0.0])[20:]:
        assert np.allclose(d, [1.0, 0.0, 0.0], atol=1e-6), (t, d)


def test_from_the_first_contact_the_field_is_the_scans_own():
    seen = _run(SHIFT, contact_at=0.1)
    before = [d for t, d in seen if 0.02 <= t < 0.09]
    after = [d for t, d in seen if t >= 0.15]
    assert all(np.allclose(d, [0.0, 0.0, -1.0], atol=1e-6) for d in before)
    # in contact the modulation works on the scan's field: it moves along +x (towards ds.goal),
    # not on towards the approach's target below
    assert all(d[0] > 0.9 for d in after), after[:3]
