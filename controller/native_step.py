"""The controller's step in one C call (``cosim/fmi/native/controller_step.c``).

:meth:`controller.block.ControllerBlock.step` on its compiled inner sample is, for each inner
sample within a step, a fixed sequence: the planner sample where one is due (the block's
``_planner_sample``, which the C calls), the port inputs and the time since the planner sample
into the law, the law (its weights and torques carried into its next input, its outputs into the
block's values), the barrier margin's minimum and the sample count. The C call runs the same
sequence on the same objects; a step whose inputs are not floats changes nothing and returns
False, and the Python step runs. A plan exists for a controller in torque mode with its inner
sample compiled; without the compiled module (no C compiler, an FMU's own copy of the packages)
there is none, and every step is the Python's.
"""
from __future__ import annotations

import functools

from controller.state import ControllerState

__all__ = ["native_step", "samples_taken"]


def _module():
    try:
        from cosim.fmi.runtime import controller_step_module
    except ImportError:      # an FMU's own copy of the package, without the native pieces
        return None
    return controller_step_module()


def _data_descriptor(cls, name: str) -> bool:
    return hasattr(type(getattr(cls, name, None)), "__set__")


def native_step(block, inputs):
    """``step(block, t, h) -> bool`` for an initialised controller block whose compiled inner
    sample reads the values at ``inputs`` (then ``dt``), or None where its step stays Python
    (module docstring)."""
    mod = _module()
    compiled = block._inner_compiled
    if mod is None or compiled is None or block._inner_call is None:
        return None
    ff = compiled.fast
    if ff.native_buffers is None:
        return None
    # the C step reads and writes these attributes in the instance dicts of the block and its state
    if any(_data_descriptor(cls, name) for cls in (type(block), ControllerState)
           for name in mod.INSTANCE_ATTRIBUTES):
        return None
    plan = mod.plan(ff, ff.native_buffers, tuple(compiled.carry), tuple(compiled.runs),
                    tuple(int(i) for i in inputs), block._vr_margin, len(block.values))
    return functools.partial(mod.step, plan)


def samples_taken(step) -> int:
    """How many inner samples the C call of :func:`native_step` has taken."""
    return _module().taken(step.args[0])
