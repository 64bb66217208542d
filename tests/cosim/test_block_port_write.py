"""The in-process component's port write: a port of Real inputs is written without the per-value
reference check, and what set_real refuses is still refused with its message. Each case runs on
the write in C (``cosim_fmi2_call.put_inputs``) and on the same write in Python."""
import math

import numpy as np
import pytest

from cosim.block import BlockError
from cosim.components import BlockComponent
from cosim.fmi.runtime import call_module

BLOCK = "plant.block:ProbePlant"
PATHS = ["c", "python"] if call_module() is not None else ["python"]


@pytest.fixture(params=PATHS)
def comp(request):
    c = BlockComponent("plant", BLOCK)
    real_port = c.real_port

    def port(vrs):
        p = real_port(vrs)
        if request.param == "python":
            p.put = None
        else:
            assert p.put is not None or not p.real_inputs
        return p

    c.real_port = port
    c.setup(0.0, 1.0)
    c.enter_initialization()
    c.exit_initialization()
    yield c
    c.terminate()


def test_an_input_port_writes_floats_and_infinities_as_set_real_does(comp):
    vrs = [comp.var(f"probe.position_cmd[{i}]").vr for i in (1, 2, 3)]
    port = comp.real_port(vrs)
    assert port.real_inputs
    comp.write(port, [1, 0.5, math.inf])
    assert comp.block.get_real(vrs) == [1.0, 0.5, math.inf] and type(comp.block.values[vrs[0]]) is float
    comp.write(port, [math.inf, -math.inf, 0.0])        # they sum to NaN: set_real's path accepts them
    assert comp.block.get_real(vrs) == [math.inf, -math.inf, 0.0]


def test_a_nan_or_a_non_input_is_refused_with_set_reals_message(comp):
    vr = comp.var("probe.position_cmd[3]").vr
    port = comp.real_port([vr])
    with pytest.raises(BlockError, match=r"NaN given for 'probe.position_cmd\[3\]'"):
        comp.write(port, [math.nan])
    out = comp.real_port([comp.var("contact.force_normal").vr])
    assert not out.real_inputs
    with pytest.raises(BlockError, match="set"):
        comp.write(out, [1.0])


def test_a_port_in_any_order_writes_each_value_to_its_reference(comp):
    names = ["probe.velocity_cmd[2]", "probe.position_cmd[3]", "probe.position_cmd[1]",
             "probe.position_cmd[2]", "probe.force_cmd[1]", "probe.velocity_cmd[1]"]
    vrs = [comp.var(n).vr for n in names]
    port = comp.real_port(vrs)
    assert port.real_inputs and len(port.runs) > 1
    vals = [0.25, 3.0, 1.0, 2.0, -4.0, 0.5]
    comp.write(port, vals)
    for n, x in zip(names, vals):
        assert comp.block.get_real([comp.var(n).vr]) == [x]


@pytest.mark.parametrize("vals,expect", [
    ([1, True, np.float64(0.25)], [1.0, 1.0, 0.25]),             # as float() converts them
    (["1.5", 2, -0.0], [1.5, 2.0, -0.0]),
    ([1e308, 1e308, -1.0], [1e308, 1e308, -1.0]),                  # the sum overflows to inf: no NaN
])
def test_values_are_converted_as_float_does(comp, vals, expect):
    vrs = [comp.var(f"probe.position_cmd[{i}]").vr for i in (1, 2, 3)]
    port = comp.real_port(vrs)
    comp.write(port, vals)
    got = comp.block.get_real(vrs)
    assert got == expect and [math.copysign(1, x) for x in got] == [math.copysign(1, x) for x in expect]
    assert all(type(x) is float for x in got)


def test_what_float_refuses_or_a_wrong_count_writes_nothing(comp):
    vrs = [comp.var(f"probe.position_cmd[{i}]").vr for i in (1, 2, 3)]
    port = comp.real_port(vrs)
    comp.write(port, [0.1, 0.2, 0.3])
    with pytest.raises(ValueError):
        comp.write(port, [9.0, "nine", 9.0])
    with pytest.raises(TypeError):
        comp.write(port, [9.0, None, 9.0])
    with pytest.raises(BlockError, match="2 Real values for 3 references"):
        comp.write(port, [9.0, 9.0])
    assert comp.block.get_real(vrs) == [0.1, 0.2, 0.3]
