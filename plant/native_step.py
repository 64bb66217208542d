"""The Panda plant's per-step path in one C call (``cosim/fmi/native/plant_step.c``).

:meth:`plant.block.PandaPlant.step` on the compiled laws is a fixed sequence: the torque law, the
joint load into Exudyn, one ``SolveSteps``, ``GetSystemState``, the step kernel and what one step
hands the next. The C call runs the same sequence on the same objects, reading and writing them
as the Python step does; where a step is not the plain one (the first, one after a restore or a
change of step size, a clip or breach of the torques, a new breath or a new block of the sensor's
random numbers) it changes nothing and returns False, and the Python step runs. A plan exists for
the plant it can take over: the explicit solver at one internal step with nothing reading
Exudyn's clock, the compiled step kernel and torque law, and the sensor's sample published by the
kernel. Without the compiled module (no C compiler, an FMU's own copy of the packages) there is
none, and every step is the Python's.
"""
from __future__ import annotations

import functools

from plant.kernel_layout import (KERNEL_READ_BACK, READ_BACK_BREACH, READ_BACK_COM_VELOCITY,
                                 READ_BACK_CONTACT_LOAD, READ_BACK_FLANGE_OMEGA,
                                 READ_BACK_SENSOR_FILTERED, READ_BACK_SENSOR_OFFSET)
from plant.solver import ExplicitSolver
from plant.step_kernel import _INPUT, torque_law_function

__all__ = ["native_step", "steps_taken", "C_STEP_INPUTS"]

#: the step kernel's inputs the C step writes, in order, from the input's start (plant_step.c's
#: KERNEL_STEP_INPUTS); the rest of the input is what the kernel carries
C_STEP_INPUTS = (("q", 7), ("qd", 7), ("surface_mid", 2), ("hh", 1), ("h", 1), ("surface", 2),
                 ("w", 12), ("dr", 1), ("ns", 2), ("alpha", 1), ("first", 1), ("tau", 7),
                 ("rates_dt", 1))
#: the read-back parts the C step takes apart, with their lengths
_READ_BACK = ((READ_BACK_CONTACT_LOAD, 7), (READ_BACK_SENSOR_OFFSET, 6), (READ_BACK_FLANGE_OMEGA, 3),
              (READ_BACK_COM_VELOCITY, 3), (READ_BACK_SENSOR_FILTERED, 6))


def _module():
    try:
        from cosim.fmi.runtime import plant_step_module
    except ImportError:      # an FMU's own copy of the package, without the native pieces
        return None
    return plant_step_module()


def native_step(block, runs):
    """``step(block, t, h) -> bool`` for an initialised :class:`plant.block.PandaPlant` whose
    step kernel writes ``runs`` (``(to, y_from, y_to)``) into its values, or None where the
    plant's step stays Python (module docstring)."""
    mod = _module()
    kernel = block.model.step_kernel
    solver = block.solver
    if (mod is None or not kernel.compiled or block._kernel_carried is None or block.guard.law is None
            or block._publish_here or block.substeps != 1 or type(solver) is not ExplicitSolver
            or solver.substeps != 1 or solver.clocked or tuple(_INPUT[:len(C_STEP_INPUTS)]) != C_STEP_INPUTS
            or any(s.stop - s.start != n for s, n in _READ_BACK)):
        return None
    # the C step reads and writes these objects' attributes in their instance dicts
    objects = (block, block.guard, block.rates, block.model, solver, block.breathing, block.sensor)
    if any(hasattr(type(o), name) for o in objects for name in mod.INSTANCE_ATTRIBUTES):
        return None
    torque = torque_law_function(block.guard.mode == "saturate")
    ff = kernel._ff
    if torque is None or torque.native_buffers is None or ff.native_buffers is None:
        return None
    carry = tuple((int(a), int(b), int(c)) for a, b, c in kernel._carry)
    runs = tuple((int(d), int(a), int(b)) for d, a, b in runs)
    lim = block._i_lim
    if block._i_tau != list(range(block._i_tau[0], block._i_tau[0] + 7)):
        return None
    indices = (block._i_tau[0], block._s_ta.start, block._s_tu.start, lim[0], lim[1], len(block.values))
    read_back = (READ_BACK_CONTACT_LOAD.start, READ_BACK_BREACH, READ_BACK_SENSOR_OFFSET.start,
                 READ_BACK_FLANGE_OMEGA.start, READ_BACK_COM_VELOCITY.start,
                 READ_BACK_SENSOR_FILTERED.start)
    plan = mod.plan((torque, ff), torque.native_buffers, ff.native_buffers, carry, runs,
                    KERNEL_READ_BACK.start, indices, read_back)
    return functools.partial(mod.step, plan)


def steps_taken(step) -> int:
    """How many steps the C call of :func:`native_step` has done."""
    return _module().taken(step.args[0])
