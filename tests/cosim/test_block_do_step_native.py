"""Block.do_step run in C (cosim/fmi/native/block_do_step.h) against the Python method: the same
calls, the same time, the same errors, and a class or instance that rebinds do_step keeps its own."""
from __future__ import annotations

import math

import pytest

from cosim.block import Block, BlockError, Variable
from cosim.fmi.runtime import call_module

mod = call_module()
pytestmark = pytest.mark.skipif(mod is None or not hasattr(mod, "block_step"),
                                reason="the compiled FMI call module is not built")


class Counting(Block):
    """Logs every call of its step and of its C step (``native``: what the C step returns, or
    None for no C step; an exception instance is raised)."""

    model_name = "Counting"

    def __init__(self, native=None):
        super().__init__([Variable("y", "output", start=0.0, depends_on=())])
        self.log = []
        if native is not None:
            def c_step(blk, t, h, answer=native):
                blk.log.append(("native", t, h))
                if isinstance(answer, Exception):
                    raise answer
                return answer
            self.native_step = c_step

    def initialize(self, t0):
        pass

    def step(self, t, h):
        self.log.append(("step", t, h))
        self.values[0] += h


class OwnDoStep(Counting):
    def do_step(self, current_time, step_size):
        self.log.append(("own", current_time, step_size))
        return "own"


def _ready(blk):
    blk.setup_experiment(0.0)
    blk.enter_initialization_mode()
    blk.exit_initialization_mode()
    return blk


def _outcome(call, blk, t, h):
    try:
        r = call(blk, t, h)
    except Exception as exc:  # noqa: BLE001 - the outcome compared
        r = (type(exc), str(exc))
    return r, blk.log, blk.time, list(blk.values)


def _python(blk, t, h):
    return blk.do_step(t, h)


@pytest.mark.parametrize("entry", ["block_step", "block_do_step"])
@pytest.mark.parametrize("native", [None, True, False, 0, 1.0, ValueError("in the C step")])
@pytest.mark.parametrize("t,h", [(0.0, 1e-3), (0.25, 0.5), (1.0, 0.0), (1.0, -1e-3), (2.0, math.nan)])
def test_the_c_body_makes_the_python_methods_calls_and_raises_its_errors(entry, native, t, h):
    c = _outcome(getattr(mod, entry), _ready(Counting(native)), t, h)
    py = _outcome(_python, _ready(Counting(native)), t, h)
    assert c == py
    if h > 0 and native is not None:
        assert c[1][0][0] == "native"
    if h > 0 and not isinstance(native, Exception):
        assert c[2] == t + h
        assert [e[0] for e in c[1]].count("step") == (0 if native else 1)


def test_an_uninitialised_block_raises_the_methods_error():
    c = _outcome(mod.block_step, Counting(True), 0.0, 1e-3)
    assert c[0][0] is BlockError and "before initialization" in c[0][1]
    assert c == _outcome(_python, Counting(True), 0.0, 1e-3)


def test_a_class_that_overrides_do_step_has_its_own_called():
    blk = _ready(OwnDoStep(True))
    assert mod.block_step(blk, 0.0, 1e-3) == "own"
    assert blk.log == [("own", 0.0, 1e-3)]


def test_an_instance_that_rebinds_do_step_has_its_own_called():
    blk = _ready(Counting(True))
    blk.do_step = lambda t, h: blk.log.append(("instance", t, h)) or "instance"
    assert mod.block_step(blk, 0.0, 1e-3) == "instance"
    assert blk.log == [("instance", 0.0, 1e-3)]


def test_a_class_without_plain_do_step_has_its_do_step_called():
    class Plain:
        def do_step(self, t, h):
            return ("called", t, h)

    assert mod.block_step(Plain(), 0.5, 1e-3) == ("called", 0.5, 1e-3)
