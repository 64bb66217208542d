"""A compiled law evaluated from C (cosim_law_call) gives what the ctypes call and CasADi give."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from cosim.codegen import FastFunction
from cosim.fmi import runtime


def _law():
    x = ca.SX.sym("x", 6)
    y = ca.vertcat(ca.sin(x[0]) * x[1], x[2] ** 1.5 + x[3] / x[4], ca.exp(-x[5]), x[0] + x[5])
    return ca.Function("law_call_test", [x], [y])


@pytest.fixture
def fast():
    ff = FastFunction(_law())
    if ff.backend != "c":
        pytest.skip("no C compiler for the generated law")
    return ff


def test_the_native_call_is_used_and_agrees_bitwise_with_ctypes_and_casadi(fast):
    if runtime.law_call_module() is None:
        pytest.skip(f"native law caller not built: {runtime.last_reason}")
    assert isinstance(fast.fill_call, __import__("functools").partial)
    xs = np.array([0.3, -2.0, 0.7, 1.5, 3.0, 0.25])
    y = fast.fill_call(0, 4, xs[0:2], [0.7, 1.5], 3.0, 0.25)
    assert y == _law()(xs).full().ravel().tolist()
    fast.x[:] = 0.0
    fast.x[:] = xs
    fast._fn(fast._arg, fast._res, fast._iw, fast._w, 0)     # the same library through ctypes
    assert fast.y.tolist() == y


def test_inputs_fill_from_the_start_and_keep_the_rest(fast):
    fast.x[:] = [9.0, 9.0, 0.7, 1.5, 3.0, 0.25]
    y = fast.fill_call(1, 3, np.array([0.3, -2.0]))       # only x[0:2] written
    assert fast.x.tolist() == [0.3, -2.0, 0.7, 1.5, 3.0, 0.25]
    assert y == _law()(fast.x).full().ravel().tolist()[1:3]


def test_bad_inputs_raise_and_name_the_problem(fast):
    if runtime.law_call_module() is None:
        pytest.skip(f"native law caller not built: {runtime.last_reason}")
    with pytest.raises(ValueError, match="more values"):
        fast.fill_call(0, 4, np.zeros(7))
    with pytest.raises(ValueError, match="more values"):
        fast.fill_call(0, 4, [0.0] * 5, 1.0, 2.0)
    with pytest.raises(TypeError, match="float64"):
        fast.fill_call(0, 4, np.zeros(3, dtype=np.float32))
    with pytest.raises(TypeError):
        fast.fill_call(0, 4, ["a"])
    with pytest.raises(ValueError, match="range"):
        fast.fill_call(0, 5, 1.0)
    with pytest.raises(ValueError, match="range"):
        fast.fill_call(3, 2, 1.0)


def test_a_kept_call_keeps_its_buffers():
    """A bound fill_call outlives every other reference to its law (the buffers stay valid)."""
    import gc

    ff = FastFunction(_law())
    call = ff.fill_call
    del ff
    gc.collect()
    xs = [0.3, -2.0, 0.7, 1.5, 3.0, 0.25]
    for _ in range(3):
        assert call(0, 4, xs) == _law()(xs).full().ravel().tolist()


def test_without_the_native_caller_the_same_values_come_from_python(monkeypatch):
    monkeypatch.setattr("cosim.codegen._law_call_module", lambda: None)
    ff = FastFunction(_law())
    xs = [0.3, -2.0, 0.7, 1.5, 3.0, 0.25]
    assert not isinstance(ff.fill_call, __import__("functools").partial)
    assert ff.fill_call(0, 4, np.array(xs[0:2]), xs[2:4], 3.0, 0.25) == _law()(xs).full().ravel().tolist()


@pytest.mark.parametrize("native", [True, False])
def test_a_carrying_call_copies_outputs_into_the_next_input(monkeypatch, native):
    """carrying: after each evaluation y[a:b] lands in x[c:], so the next call starts from it
    (the controller's learned weights); with and without the native caller."""
    if not native:
        monkeypatch.setattr("cosim.codegen._law_call_module", lambda: None)
    elif runtime.law_call_module() is None:
        pytest.skip(f"native law caller not built: {runtime.last_reason}")
    x = ca.SX.sym("x", 4)
    f = ca.Function("law_carry_test", [x], [ca.vertcat(x[0] + x[2], x[1] * x[3], x[2] * 0.5)])
    ff = FastFunction(f)
    ff.x[:] = [0.0, 0.0, 8.0, 3.0]
    step = ff.carrying([(2, 3, 2), (1, 2, 3)])     # y[2] -> x[2], y[1] -> x[3]
    outs = [step(0, 1, 1.0, 2.0) for _ in range(3)]
    # x[2]: 8 -> 4 -> 2 -> 1; x[3]: 3 -> 6 -> 12 -> 24; y[0] = 1 + x[2] before each call
    assert outs == [[9.0], [5.0], [3.0]]
    assert ff.x.tolist() == [1.0, 2.0, 1.0, 24.0]


def test_a_carry_outside_the_buffers_is_refused(fast):
    if runtime.law_call_module() is None:
        pytest.skip(f"native law caller not built: {runtime.last_reason}")
    with pytest.raises(ValueError, match="outside"):
        fast.carrying([(0, 4, 5)])(0, 1, 1.0)
    with pytest.raises(ValueError, match="outside"):
        fast.carrying([(2, 5, 0)])(0, 1, 1.0)


@pytest.mark.parametrize("native", [True, False])
def test_an_into_call_writes_outputs_into_a_list(monkeypatch, native):
    """into: y[a:b] lands in target[d:], the rest of target untouched, y[lo:hi] returned, the
    carry as in carrying; the same with and without the native caller."""
    if not native:
        monkeypatch.setattr("cosim.codegen._law_call_module", lambda: None)
    elif runtime.law_call_module() is None:
        pytest.skip(f"native law caller not built: {runtime.last_reason}")
    ff = FastFunction(_law())
    if ff.backend != "c":
        pytest.skip("no C compiler for the generated law")
    xs = [0.3, -2.0, 0.7, 1.5, 3.0, 0.25]
    want = _law()(xs).full().ravel().tolist()
    call = ff.into([(3, 4, 5)], [(1, 0, 2), (5, 3, 4)])    # y[0:2] -> t[1:3], y[3] -> t[5]
    target = ["keep"] * 7
    out = call(target, 2, 3, xs[0:5])                      # x[5] stays 0.0, then y[3] -> x[5]
    want = _law()(xs[0:5] + [0.0]).full().ravel().tolist()
    assert out == want[2:3]
    assert target == ["keep", want[0], want[1], "keep", "keep", want[3], "keep"]
    assert ff.x[5] == want[3]


def test_an_into_call_leaves_a_float_held_elsewhere_unchanged(fast):
    """into sets a float in place where the list alone holds it, and replaces one that is also
    held elsewhere: a snapshot of the list keeps its values."""
    if runtime.law_call_module() is None:
        pytest.skip(f"native law caller not built: {runtime.last_reason}")
    call = fast.into([], [(0, 0, 4)])
    x1, x2 = [0.3, -2.0, 0.7, 1.5, 3.0, 0.25], [0.1, -1.0, 0.2, 1.0, 2.0, 0.5]
    target = [float(i) + 0.5 for i in range(4)]
    snapshot = list(target)
    call(target, 0, 0, x1)
    assert target == _law()(x1).full().ravel().tolist()
    assert snapshot == [0.5, 1.5, 2.5, 3.5]                  # its floats were replaced, not set
    ids = [id(x) for x in target]
    call(target, 0, 0, x2)                                   # the list alone holds them now
    assert target == _law()(x2).full().ravel().tolist()
    assert [id(x) for x in target] == ids                    # set in place


def test_an_into_range_outside_the_list_or_output_is_refused(fast):
    if runtime.law_call_module() is None:
        pytest.skip(f"native law caller not built: {runtime.last_reason}")
    with pytest.raises(ValueError, match="outside"):
        fast.into((), [(2, 0, 2)])([0.0] * 3, 0, 1, 1.0)     # t[2:4] of a 3-list
    with pytest.raises(ValueError, match="outside"):
        fast.into((), [(0, 3, 5)])([0.0] * 9, 0, 1, 1.0)     # y has 4 values
    with pytest.raises(TypeError, match="list"):
        fast.into((), [(0, 0, 1)])((0.0,), 0, 1, 1.0)
