"""FMU state and FMI handles: a saved state is data (version header, no pickle: crafted bytes run
nothing), a foreign or freed state handle is refused instead of dereferenced, and fmi2SetReal on an
output or a non-Real slot is refused with nothing stored."""
from __future__ import annotations

import math
import pickle
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cosim.fmi import runtime as fmu_runtime
from cosim.fmi.state_codec import VERSION, decode_state, encode_state

needs_runtime = pytest.mark.skipif(fmu_runtime.runtime_library() is None, reason="no native runtime")


def test_codec_round_trips_block_states_bit_for_bit():
    rng = np.random.default_rng(3)
    state = {"block": ([1.0, -0.0, float("nan"), float("inf"), 10 ** 40, "s", None, True],
                       0.125, {"w": rng.normal(size=(3, 4)), "k": np.int64(7), "e": np.zeros(0),
                               "rng": rng.bit_generator.state, (1, "t"): [b"\x00\xff"]})}
    back = decode_state(encode_state(state))
    vals, t, internal = back["block"]
    assert vals[:2] == [1.0, -0.0] and math.copysign(1, vals[1]) == -1 and math.isnan(vals[2])
    assert vals[3:] == [float("inf"), 10 ** 40, "s", None, True] and t == 0.125
    assert internal["w"].tobytes() == state["block"][2]["w"].tobytes()
    assert internal["w"].dtype == np.float64 and internal["w"].shape == (3, 4)
    assert internal["k"] == 7 and type(internal["k"]) is np.int64
    assert internal["rng"] == state["block"][2]["rng"] and internal[(1, "t")] == [b"\x00\xff"]


def test_codec_refuses_what_is_not_data():
    with pytest.raises(TypeError, match="not data"):
        encode_state({"f": object()})
    with pytest.raises(TypeError, match="not data"):
        encode_state(np.array([object()]))
    for bad in (pickle.dumps({"a": 1}), b"cosim-fmu-state 99\n{}", b"cosim-fmu-state 1\n{\"x\": 1}",
                b"cosim-fmu-state 1\n" + b"[" * 100000,
                b'cosim-fmu-state 1\n{"a": ["|O8", [1], "AAAAAAAAAAA="]}',
                b'cosim-fmu-state 1\n{"a": ["<f8", [1000000], "AAAAAAAAAAA="]}'):
        with pytest.raises(ValueError):
            decode_state(bad)


@settings(max_examples=300, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
@given(blob=st.binary(max_size=300), header=st.booleans())
def test_codec_random_bytes_are_value_errors(blob, header):
    data = (f"cosim-fmu-state {VERSION}\n".encode() if header else b"") + blob
    try:
        decode_state(data)
    except ValueError:
        pass


SCRIPT = textwrap.dedent("""
    import ctypes, os, pickle, sys
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    fmu, marker = sys.argv[1], sys.argv[2]
    md = read_model_description(fmu)
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="t")
    s.instantiate()
    s.setupExperiment(startTime=0.0); s.enterInitializationMode(); s.exitInitializationMode()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    out = []
    def refused(fn, *a):
        try:
            fn(*a)
        except Exception as e:
            return "failed" in str(e) or "status" in str(e)
        return False
    s.doStep(0.0, 0.01)
    st = s.getFMUstate()
    y0 = s.getReal([vr["y"]])[0]
    data = s.serializeFMUstate(st)
    out.append(data.startswith(b"cosim-fmu-state 1\\n"))
    s.setReal([vr["u"]], [3.0]); s.doStep(0.01, 0.01); s.doStep(0.02, 0.01)
    st2 = s.deSerializeFMUstate(data)
    s.setFMUstate(st2)
    out.append(s.getReal([vr["y"]])[0] == y0)
    class Evil:
        def __reduce__(self):
            return (open, (marker, "w"))
    out.append(refused(s.deSerializeFMUstate, pickle.dumps(Evil())))
    out.append(not os.path.exists(marker))
    out.append(refused(s.setFMUstate, ctypes.c_void_p(0x12345678)))
    out.append(refused(s.serializeFMUstate, ctypes.c_void_p(0x12345678)))
    s.freeFMUstate(st)
    out.append(refused(s.setFMUstate, st))               # freed: stale handle
    out.append(refused(s.setReal, [vr["y"]], [5.0]))     # an output
    out.append(refused(s.setReal, [vr["fault"]], [1.0])) # a String slot
    out.append(s.getReal([vr["y"]])[0] == y0)            # nothing stored
    out.append(s.getString([vr["fault"]])[0] == b"none")
    s.setReal([vr["u"]], [2.0])                          # an input still is
    s.doStep(0.01, 0.01)
    y1 = s.getReal([vr["y"]])[0]
    out.append(refused(s.setInteger, [vr["y"]], [5]))    # another type's setter on a Real output
    out.append(s.getReal([vr["y"]])[0] == y1)            # nothing stored
    print(out)
""")


@needs_runtime
def test_fmi_state_and_handles(tmp_path):
    from cosim.fmi.export import build_fmu

    fmu = build_fmu("Faulty", "tests.support.blocks:Faulty", {}, tmp_path)
    marker = tmp_path / "pwned"
    p = subprocess.run([sys.executable, "-c", SCRIPT, str(fmu), str(marker)], capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 0, (p.returncode, p.stderr[-2000:])     # no signal 11
    flags = eval(p.stdout.strip().splitlines()[-1])
    assert flags == [True] * len(flags) and len(flags) == 13, flags
    assert not marker.exists()


def test_in_process_block_refuses_outputs_and_non_reals():
    from cosim.block import BlockError
    from tests.support.blocks import Faulty

    b = Faulty()
    with pytest.raises(BlockError, match="'y' is a Real output"):
        b.set_real([b.vr["y"]], [1.0])
    with pytest.raises(BlockError, match="'fault' is a String parameter"):
        b.set_real([b.vr["fault"]], [1.0])
    with pytest.raises(BlockError, match="no variable with value reference 99"):
        b.set_real([99], [1.0])
    b.set_real([b.vr["u"]], [2.0])
    assert b.values[b.vr["u"]] == 2.0


@pytest.mark.parametrize("setter, value", [("set_integer", 1), ("set_boolean", True),
                                           ("set_string", "x")])
def test_in_process_block_refuses_what_the_other_typed_setters_may_not_write(setter, value):
    """set_integer, set_boolean and set_string check as set_real does: the type, the causality,
    the reference and the count; a refused call writes nothing."""
    from cosim.block import BlockError
    from tests.support.blocks import Faulty

    b = Faulty()
    typ = setter.split("_")[1].capitalize()
    before = list(b.values)
    with pytest.raises(BlockError, match=f"'y' is a Real output; set{typ} writes"):
        getattr(b, setter)([b.vr["y"]], [value])
    with pytest.raises(BlockError, match=f"'u' is a Real input; set{typ} writes"):
        getattr(b, setter)([b.vr["u"]], [value])
    for vr in (99, -1):
        with pytest.raises(BlockError, match=f"no variable with value reference {vr}"):
            getattr(b, setter)([vr], [value])
    with pytest.raises(BlockError, match=f"2 {typ} values for 1 references"):
        getattr(b, setter)([b.vr["u"]], [value, value])
    assert b.values == before


def test_in_process_block_sets_a_string_parameter_and_refuses_a_mixed_call():
    from cosim.block import BlockError
    from tests.support.blocks import Faulty

    b = Faulty()
    b.set_string([b.vr["fault"]], ["none"])
    assert b.values[b.vr["fault"]] == "none"
    with pytest.raises(BlockError, match="'y' is a Real output"):
        b.set_string([b.vr["fault"], b.vr["y"]], ["nan", "x"])
    assert b.values[b.vr["fault"]] == "none"          # the good reference before the bad one too


def test_a_value_the_typed_setter_cannot_convert_leaves_every_reference_as_it_was():
    from plant.block import PandaPlant

    b = PandaPlant()
    seed = b.vr["sensor.seed"]
    b.set_integer([seed], [7])
    with pytest.raises(ValueError):
        b.set_integer([seed, seed], [5, "five"])
    assert b.values[seed] == 7
