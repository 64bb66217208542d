"""The Panda plant's per-step path (``PandaPlant.step`` with the compiled laws written out) against
its general path (``apply_inputs`` and ``_outputs``): the same values, bit for bit, every step,
in contact with a noisy filtered sensor, in reflex and in saturate mode with clips, across a change
of step size and a restore."""
import numpy as np
import pytest

from cosim.block import BlockError
from plant.block import PandaPlant
from plant.checks import make
from plant.robot import DEFAULT_Q_START, gravity_torques, make_robot

H = 1e-3
G = gravity_torques(make_robot(), DEFAULT_Q_START)
# the tip starts 0.2 mm inside a flat tissue and a sensor with noise, drift and low-pass measures it
CONTACT = {"tissue.environment": "flat", "tissue.surface_height": 0.3002, "sensor.noise_std": 0.1,
           "sensor.drift_rate": 0.05, "sensor.cutoff": 50.0, "sensor.seed": 3}


def _torques(k):
    """Press down on joint 2, wiggle joint 6 (N m): a few hundred steps of contact."""
    tau = G.copy()
    tau[1] -= 1.5 * min(1.0, k / 100)
    tau[5] += 0.2 * np.sin(k / 30)
    return tau


def _general(b):
    """Every step through the general path; returns the list its calls are counted in."""
    calls = []
    b.native_step = None     # the C step (plant.native_step) would take the plain steps

    def step(t, h):
        calls.append(t)
        b._t_end = t + h          # as step sets it: the breathing surface is read at the step's end
        b.model.substep = h / b.substeps
        b._step_general(t, h, b._get_tau(b.values))

    b.step = step
    return calls


def _count_general(b):
    calls = []
    general = b._step_general

    def counted(t, h, tau):
        calls.append(t)
        general(t, h, tau)

    b._step_general = counted
    return calls


def _run(b, steps, torques=_torques, t0=0.0, h=H):
    rows = []
    for k in range(steps):
        b.set_real(b.vrs("robot.tau[*]"), list(torques(k)))
        b.do_step(t0 + k * h, h)
        rows.append(list(b.values))
    return rows


def _pair(**params):
    fast, general = (make(PandaPlant, {"robot.tau[*]": list(G)}, **{**CONTACT, **params})
                     for _ in range(2))
    if not fast.model.step_kernel.compiled or fast.guard.law is None:
        pytest.skip("no C compiler: the per-step path needs the compiled laws")
    return fast, general


def test_the_per_step_path_writes_what_the_general_path_writes_in_contact():
    fast, general = _pair()
    taken = _count_general(fast)
    _general(general)
    a, b = _run(fast, 300), _run(general, 300)
    assert a == b                                              # every value, bit for bit
    fn = fast.vr["contact.force_normal"]
    assert sum(1 for r in a if r[fn] > 0.0) > 150              # pressed on the tissue
    assert taken == []            # the first step's rate is taken from the start: per-step too
    assert fast.rates.in_kernel(301 * H)      # the robot rates came from the step kernel
    assert fast.rates.get_state() == general.rates.get_state()
    assert fast.guard.get_state() == general.guard.get_state()
    assert fast.sensor.get_state() == general.sensor.get_state()


def test_the_per_step_path_clips_and_counts_as_the_general_path_in_saturate_mode():
    def jumps(k):      # beyond the torque limit and its rate on joint 6, then back
        tau = _torques(k)
        tau[5] = 20.0 if 20 <= k < 40 else tau[5]
        return tau

    fast, general = _pair(**{"limits.mode": "saturate"})
    _general(general)
    a, b = _run(fast, 120, jumps), _run(general, 120, jumps)
    assert a == b
    sat = fast.vr["limits.time_saturated"]
    assert a[-1][sat] > 20 * H and a[-1][fast.vr["limits.saturated"]] == 0.0   # clipped, then not


def test_the_per_step_path_after_a_restore_and_another_step_size():
    fast, general = _pair()
    taken = _count_general(fast)
    _general(general)
    assert _run(fast, 50) == _run(general, 50)
    saved = fast.get_state(), general.get_state()
    first = _run(fast, 30, t0=50 * H), _run(general, 30, t0=50 * H)
    fast.set_state(saved[0])
    general.set_state(saved[1])
    again = _run(fast, 30, t0=50 * H), _run(general, 30, t0=50 * H)
    assert first[0] == first[1] == again[0] == again[1]        # restored: the same steps again
    assert fast.rates.get_state() == general.rates.get_state()  # the kernel's history, as listed
    halves = _run(fast, 40, t0=80 * H, h=H / 2), _run(general, 40, t0=80 * H, h=H / 2)
    assert halves[0] == halves[1]
    assert not fast.rates.in_kernel(100 * H + H / 2)   # half a cycle: the rates are Python's
    # back at the robot's cycle: the step kernel takes the rates from the list's history again
    whole = _run(fast, 30, t0=100 * H), _run(general, 30, t0=100 * H)
    assert whole[0] == whole[1]
    assert fast.rates.in_kernel(131 * H) and fast.rates.get_state() == general.rates.get_state()
    # general: the step after the restore and the first at each new step size
    assert taken == [50 * H, 80 * H, 100 * H]


def test_the_per_step_path_raises_the_reflex_as_the_general_path():
    def beyond(k):
        tau = _torques(k)
        tau[5] = 13.0 if k == 10 else tau[5]
        return tau

    messages = []
    fast, general = _pair()
    _general(general)
    for b in (fast, general):
        with pytest.raises(BlockError) as err:
            _run(b, 20, beyond)
        messages.append(str(err.value))
    assert messages[0] == messages[1] and "robot.tau[6] = 13 > max 12 at t=0.01 s" in messages[0]
