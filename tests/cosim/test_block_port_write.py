"""The in-process component's port write: a port of Real inputs is written without the per-value
reference check, and what set_real refuses is still refused with its message."""
import math

import pytest

from cosim.block import BlockError
from cosim.components import BlockComponent

BLOCK = "plant.block:ProbePlant"


@pytest.fixture
def comp():
    c = BlockComponent("plant", BLOCK)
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
