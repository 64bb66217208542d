"""The controller's step in C (``controller.native_step``, ``cosim/fmi/native/controller_step.c``)
against its Python step on the recorded liver-scan inputs (free space to first contact): the C
takes every step, calls the block's own planner sample where one is due, and every value and the
held state are the Python's bit for bit, at the inner rate's step, at two inner samples a step, at
half of one, across a restore and when a planner sample raises."""
import pickle

import pytest

from benchmarks.controller import IN_PORTS, load_recording
from controller import native_step as native
from controller.block import ControllerBlock


def _block(rec, params, with_c: bool, t0: float):
    b = ControllerBlock()
    for k, v in params.items():
        b.values[b.vr[k]] = v
    b.values[b.vr["controller.compiled"]] = True
    b.set_real(b.vrs(*IN_PORTS), rec[0, 1:])
    b.setup_experiment(t0)
    b.enter_initialization_mode()
    b.exit_initialization_mode()
    if b.native_step is None:
        pytest.skip("no compiled controller step (no C compiler)")
    if not with_c:
        b.native_step = None
    return b


def _pair(steps=None):
    rec, params = load_recording()
    rec = rec[:steps] if steps else rec
    t0 = float(rec[0, 0])
    return rec, _block(rec, params, True, t0), _block(rec, params, False, t0)


def _run(b, rec, h, rows=None, start=0):
    """Step ``b`` over the recording at step ``h`` (s), the inputs of the row each step starts in;
    returns the values after each step."""
    vin = b.vrs(*IN_PORTS)
    out = []
    t0, dt = float(rec[0, 0]), float(rec[1, 0] - rec[0, 0])
    n = int(round((rec[-1, 0] - t0) / h)) if rows is None else rows
    for k in range(start, start + n):
        t = t0 + k * h
        b.set_real(vin, rec[min(int(k * h / dt + 1e-9), len(rec) - 1), 1:])
        b.do_step(t, h)
        out.append(list(b.values))
    return out


def _same(a, b):
    assert len(a) == len(b)
    for ra, rb in zip(a, b):
        assert pickle.dumps(ra) == pickle.dumps(rb)       # bit for bit, NaN and types included


def _state(b):
    return pickle.dumps(b.get_internal_state())


def _logged(b, log):
    """The block's planner sample, logging the time of each call, bound on the instance."""
    sample = b._planner_sample

    def planner_sample(tk):
        log.append(tk)
        return sample(tk)

    b._planner_sample = planner_sample


def test_the_c_takes_every_step_bit_for_bit_and_calls_the_blocks_planner_sample():
    rec, c, py = _pair()
    calls = {"c": [], "py": []}
    _logged(c, calls["c"])
    _logged(py, calls["py"])
    _same(_run(c, rec, 1e-3), _run(py, rec, 1e-3))
    assert _state(c) == _state(py)
    n = len(rec) - 1
    assert native.samples_taken(c.native_step) == n                  # every inner sample in C
    assert calls["c"] == calls["py"] and len(calls["c"]) == len(range(0, n, c._N)) == c._st.kp
    assert c.values[c.vr["force.contact"]] == 1.0                      # into contact


def test_a_planner_sample_that_raises_leaves_the_c_where_it_leaves_the_python():
    rec, c, py = _pair(200)
    for b in (c, py):
        sample = b._planner_sample

        def failing(tk, sample=sample, b=b):
            if b._st.kp == 7:
                raise ValueError("planner sample failed")
            return sample(tk)

        b._planner_sample = failing
    errors = []
    for b in (c, py):
        with pytest.raises(ValueError, match="planner sample failed"):
            _run(b, rec, 1e-3)
        errors.append((b.time, b._st.k, b._st.kp))
    assert errors[0] == errors[1] and errors[0][2] == 7
    _same([c.values], [py.values])
    assert _state(c) == _state(py)


@pytest.mark.parametrize("h", [2e-3, 0.5e-3])
def test_the_c_takes_several_inner_samples_a_step_or_none(h):
    rec, c, py = _pair()
    _same(_run(c, rec, h), _run(py, rec, h))
    assert _state(c) == _state(py)
    assert native.samples_taken(c.native_step) == c._st.k > 0    # every sample, in C


def test_the_c_after_a_restore():
    rec, c, py = _pair(400)
    _same(_run(c, rec, 1e-3, rows=150), _run(py, rec, 1e-3, rows=150))
    saved = c.get_state(), py.get_state()
    first = _run(c, rec, 1e-3, rows=100, start=150), _run(py, rec, 1e-3, rows=100, start=150)
    c.set_state(saved[0])
    py.set_state(saved[1])
    taken = native.samples_taken(c.native_step)
    again = _run(c, rec, 1e-3, rows=100, start=150), _run(py, rec, 1e-3, rows=100, start=150)
    for x in (first[1], again[0], again[1]):
        _same(first[0], x)
    assert native.samples_taken(c.native_step) - taken == 100   # the restored state's steps, in C
    assert _state(c) == _state(py)


class _Stored:
    """A data descriptor that keeps the value in the instance dict (as a plain attribute would)."""

    def __get__(self, obj, cls=None):
        return self if obj is None else obj.__dict__["margin_min"]

    def __set__(self, obj, value):
        obj.__dict__["margin_min"] = value


def test_no_c_step_where_a_state_attribute_is_a_descriptor(monkeypatch):
    from controller.state import ControllerState

    monkeypatch.setattr(ControllerState, "margin_min", _Stored())
    rec, params = load_recording()
    rec = rec[:30]
    b = ControllerBlock()
    for k, v in params.items():
        b.values[b.vr[k]] = v
    b.values[b.vr["controller.compiled"]] = True
    b.set_real(b.vrs(*IN_PORTS), rec[0, 1:])
    b.setup_experiment(float(rec[0, 0]))
    b.enter_initialization_mode()
    b.exit_initialization_mode()
    assert b._inner_compiled is not None and b.native_step is None    # its steps are the Python's
    _run(b, rec, 1e-3)
    assert b._st.margin_min < float("inf")


def test_a_plan_with_a_range_outside_its_buffers_is_refused():
    rec, c, _ = _pair(10)
    mod, ff = native._module(), c._inner_compiled.fast
    with pytest.raises(ValueError, match="outside"):
        mod.plan(ff, ff.native_buffers, (), ((0, 0, ff.y.size + 1),), (), c._vr_margin, len(c.values))
    with pytest.raises(ValueError, match="outside"):
        mod.plan(ff, ff.native_buffers, (), (), (len(c.values),), c._vr_margin, len(c.values))
