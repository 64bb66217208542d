"""The Panda plant's per-step path in C (``plant.native_step``, ``cosim/fmi/native/plant_step.c``)
against the same path in Python and the general path: the C step takes the plain steps, leaves
the others to the Python, and every value and every piece of state is the Python's bit for bit,
on a breathing patient with a noisy sensor, through clips, a breached state, a restore, a change
of step size and a failed Exudyn step."""
import pickle

import pytest

from cosim.block import BlockError
from plant import native_step as native
from plant import sensor
from plant.block import PandaPlant
from plant.checks import make
from tests.plant.test_plant_step_paths import CONTACT, G, H, _general, _run, _torques

# short breaths, so that several start within a few hundred steps
BREATHING = {"tissue.breathing_amplitude": 0.004, "tissue.breathing_rate": 4.0,
             "tissue.breathing_rate_jitter": 0.1}


@pytest.fixture(autouse=True)
def _short_random_blocks(monkeypatch):
    """Blocks of the sensor's random numbers 64 steps long, so that new ones start within a run."""
    monkeypatch.setattr(sensor, "_BLOCK_STEPS", 64)


def _three(**params):
    """(C, Python per-step, general) plants with the same parameters."""
    p = {**CONTACT, **BREATHING, **params}
    c, py, general = (make(PandaPlant, {"robot.tau[*]": list(G)}, **p) for _ in range(3))
    if c.native_step is None:
        pytest.skip("no compiled plant step (no C compiler)")
    py.native_step = None
    _general(general)
    return c, py, general


def _state(b):
    """Everything a plant carries from one step to the next, besides its values, as bytes (the
    same bytes: the same numbers bit for bit, in the same types)."""
    return pickle.dumps((b.get_state()[2], b.guard.get_state(), b.rates.get_state(), b.sensor.get_state(),
                         b.model._tau, b.model._tau_c, b.model._fresh, b.model._dirty, b._mid,
                         b._omega, b._com_velocity, b._end_state))


def _taken(b):
    return native.steps_taken(b.native_step)


def test_the_c_step_takes_the_plain_steps_bit_for_bit_with_the_python_step():
    c, py, general = _three()
    rows = [_run(b, 400) for b in (c, py, general)]
    assert rows[0] == rows[1] == rows[2]                        # every value, every step
    assert _state(c) == _state(py)
    taken = _taken(c)
    # the first step, each breath's start and each new block of the sensor's normals are Python's
    assert 370 <= taken < 400, taken
    fn = c.vr["contact.force_normal"]
    assert sum(1 for r in rows[0] if r[fn] > 0.0) > 150       # pressed on the breathing tissue
    assert len({r[c.vr["sensor.force[3]"]] for r in rows[0]}) > 350   # a noisy reading


def test_a_list_the_c_step_hands_on_is_rewritten_in_place_only_where_nothing_else_holds_it():
    c, py, _ = _three()
    _run(c, 10)
    _run(py, 10)
    kept = (c._omega, c._com_velocity, c.sensor.offset, c.sensor.out)   # held here too
    before = [list(x) for x in kept]
    ids = [id(x) for x in kept]
    c.set_real(c.vrs("robot.tau[*]"), list(_torques(10)))
    taken = _taken(c)
    c.do_step(10 * H, H)
    assert _taken(c) == taken + 1
    assert [list(x) for x in kept] == before                  # what is held elsewhere stays
    now = (c._omega, c._com_velocity, c.sensor.offset, c.sensor.out)
    assert all(id(x) != i for x, i in zip(now, ids))          # the step handed on new lists
    assert [list(x) for x in now] != before
    py.set_real(py.vrs("robot.tau[*]"), list(_torques(10)))
    py.do_step(10 * H, H)
    del kept, now
    ids = [id(x) for x in (c._omega, c._com_velocity, c.sensor.offset, c.sensor.out)]
    rows = [_run(b, 30, t0=11 * H) for b in (c, py)]
    assert rows[0] == rows[1] and _state(c) == _state(py)
    # held by the block alone, the same lists carry every step's values
    assert ids == [id(x) for x in (c._omega, c._com_velocity, c.sensor.offset, c.sensor.out)]


def test_the_c_step_leaves_clips_to_the_python_and_counts_a_breached_state_as_it():
    def jumps(k):      # beyond the torque limit and its rate on joint 6, then joint 7 driven hard
        tau = _torques(k)
        tau[5] = 20.0 if 20 <= k < 40 else tau[5]
        tau[6] = G[6] + (12.0 if k >= 60 else 0.0)
        return tau

    c, py, general = _three(**{"limits.mode": "saturate"})
    rows = [_run(b, 160, jumps) for b in (c, py, general)]
    assert rows[0] == rows[1] == rows[2]
    assert _state(c) == _state(py)
    last = rows[0][-1]
    assert last[c.vr["limits.time_saturated"]] > 20 * H
    assert last[c.vr["limits.time_beyond"]] > 0.0              # the state went beyond a limit
    assert c._end_state is not None
    assert 0 < _taken(c) < 160


def test_the_c_step_raises_the_python_steps_reflex_for_a_breached_state():
    def ramp(k):       # joint 7's torque up within its rate limit until its speed is beyond
        tau = _torques(k)
        tau[6] = G[6] + min(11.0, 0.5 * k)
        return tau

    messages, taken = [], []
    for b in _three()[:2]:
        with pytest.raises(BlockError) as err:
            _run(b, 400, ramp)
        messages.append(str(err.value))
        taken.append(b.native_step and _taken(b))
    assert messages[0] == messages[1] and "beyond" in messages[0], messages
    # joint 7 is beyond its speed within a few steps, all but the first of them the C's
    assert taken[0] >= 5, taken


def test_the_c_step_after_a_restore_and_another_step_size():
    c, py, _ = _three()
    assert _run(c, 50) == _run(py, 50)
    saved = c.get_state(), py.get_state()
    first = _run(c, 30, t0=50 * H), _run(py, 30, t0=50 * H)
    before = _taken(c)
    c.set_state(saved[0])
    py.set_state(saved[1])
    again = _run(c, 30, t0=50 * H), _run(py, 30, t0=50 * H)
    assert first[0] == first[1] == again[0] == again[1]
    assert _taken(c) - before >= 25       # the C takes over again after the restore's first step
    halves = _run(c, 40, t0=80 * H, h=H / 2), _run(py, 40, t0=80 * H, h=H / 2)
    assert halves[0] == halves[1]
    whole = _run(c, 30, t0=100 * H), _run(py, 30, t0=100 * H)
    assert whole[0] == whole[1] and _state(c) == _state(py)


def test_a_failed_exudyn_step_raises_the_python_steps_error():
    messages = []
    for b in _three()[:2]:
        _run(b, 5)
        b.solver._solve = lambda mbs, sim: False
        with pytest.raises(RuntimeError) as err:
            b.do_step(5 * H, H)
        messages.append(str(err.value))
    assert messages[0] == messages[1] and messages[0].startswith("Exudyn step [0.005, 0.006")


class _ClassHeldGuardState(PandaPlant):
    """A plant whose block class holds one of the attributes the C step reads as its own."""
    _carried = False


def test_no_c_step_where_an_attribute_is_not_the_instances_or_without_the_module(monkeypatch):
    if make(PandaPlant, {"robot.tau[*]": list(G)}, **CONTACT).native_step is None:
        pytest.skip("no compiled plant step (no C compiler)")
    b = make(_ClassHeldGuardState, {"robot.tau[*]": list(G)}, **CONTACT)
    assert b.native_step is None
    monkeypatch.setattr(native, "_module", lambda: None)
    b = make(PandaPlant, {"robot.tau[*]": list(G)}, **CONTACT)
    assert b.native_step is None
    _run(b, 3)       # the Python steps


def test_a_plan_with_a_range_outside_its_buffers_is_refused():
    b = make(PandaPlant, {"robot.tau[*]": list(G)}, **CONTACT)
    if b.native_step is None:
        pytest.skip("no compiled plant step (no C compiler)")
    mod = native._module()
    ff = b.model.step_kernel._ff
    torque = native.torque_law_function(False)
    ny = ff.y.size
    with pytest.raises(ValueError, match="outside"):
        mod.plan((torque, ff), torque.native_buffers, ff.native_buffers, (), ((0, ny - 2, ny + 1),),
                 0, (0, 0, 0, 0, 0, len(b.values)), (0, 0, 0, 0, 0, 0))
    with pytest.raises(ValueError, match="outside"):
        mod.plan((torque, ff), torque.native_buffers, ff.native_buffers, (), (), 0,
                 (len(b.values) - 3, 0, 0, 0, 0, len(b.values)), (0, 0, 0, 0, 0, 0))
