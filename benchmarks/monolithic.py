"""The monolithic reference: the same plant and controller in one Exudyn solve, no master, no FMU.

The plant's own Exudyn system (built by the plant block's model builder), one ``SolveDynamic`` over
the whole run, and a ``PreStepUserFunction`` that at each communication point evaluates the
plant's own output code (tissue contact + F/T sensor model), at each controller sample calls the
controller block's ``do_step`` and applies its torques, and before every internal step the plant's
contact pre-step. Physics and laws are the project's own code; only the glue differs from the
co-simulation. Exudyn plants only (other scenarios compare with the hand-written loop of
:func:`benchmarks.overhead.time_direct_loop`).
"""
from __future__ import annotations

import gc
import time

from cosim.errors import InputError
from cosim.master.schemes import GAUSS_SEIDEL

from benchmarks.variants import plant_name

__all__ = ["time_monolithic"]

_now = time.perf_counter


def time_monolithic(sc, with_controller: bool = True) -> dict:
    """One Exudyn solve: plant model + controller block's step in a PreStepUserFunction.

    ``with_controller=False``: the plant's outputs and contact only, inputs held at their initial
    values (the one-solve floor of the plant).
    """
    import exudyn as exu

    from cosim.master import Master
    from cosim.system import build_system

    system = build_system(sc)
    try:
        pn = plant_name(sc)
        others = [n for n in system.components if n != pn]
        comps = system.components
        if len(others) != 1 or comps[pn].kind != "block" or comps[others[0]].kind != "block":
            raise InputError("monolithic: needs one plant block and one controller block")
        cn = others[0]
        plant, ctrl = comps[pn].block, comps[cn].block
        # the same initialisation handshake as the co-simulation (not in the timed part)
        ex = sc.experiment
        m = Master(system, start_time=ex.start_time, stop_time=ex.stop_time, step_size=ex.step_size,
                   scheme=ex.master, record=[])
        m.initialize()
        if not hasattr(getattr(plant, "model", None), "mbs"):
            raise InputError(f"monolithic: component {pn!r} has no Exudyn model")
        h = sc.experiment.step_size
        n = m.n_steps()
        mult = system.multiples[cn]
        if system.multiples[pn] != 1:
            raise InputError("monolithic: the plant must step on the base grid")
        to_ctrl = [(comps[c.src].var(c.src_var).vr, comps[c.dst].var(c.dst_var).vr)
                   for c in system.connections if c.src == pn and c.dst == cn]
        to_plant = [(comps[c.src].var(c.src_var).vr, comps[c.dst].var(c.dst_var).vr)
                    for c in system.connections if c.src == cn and c.dst == pn]
        pv, cv = plant.values, ctrl.values
        model = plant.model
        mbs = model.mbs
        sub = int(plant.substeps)
        dt = h / sub
        model.substep = dt
        contact_pre = model.pre_step
        apply_inputs = plant.apply_inputs     # what the plant's step does first
        outputs = plant.write_outputs         # the plant's own outputs (tip, contact law, F/T sensor)
        gs = sc.experiment.master == GAUSS_SEIDEL and system.order.index(cn) < system.order.index(pn)
        t0s = sc.experiment.start_time
        state = {"i": 0}
        ctrl_step = ctrl.do_step

        def controller_sample(k):
            for s, d in to_ctrl:
                cv[d] = pv[s]
            ctrl_step(t0s + k * h, mult * h)
            for s, d in to_plant:
                pv[d] = cv[s]
            apply_inputs()

        def pre_step(mbs_, t):
            i = state["i"]
            state["i"] = i + 1
            if i % sub == 0:                  # a communication point t_k
                k = i // sub
                if k > 0:
                    outputs(h)                # plant outputs at t_k (tip, contact, sensor)
                if with_controller and k % mult == 0:
                    if gs:                    # controller first: the plant sees u(t_k) from y(t_k)
                        controller_sample(k)
                    else:                     # Jacobi: the plant gets the previous sample's u
                        for s, d in to_plant:
                            pv[d] = cv[s]
                        apply_inputs()
                        for s, d in to_ctrl:
                            cv[d] = pv[s]
                        ctrl_step(t0s + k * h, mult * h)
            if contact_pre is not None:
                contact_pre(mbs_, t)
            return True

        mbs.SetPreStepUserFunction(pre_step)
        from plant.solver import ExplicitSolver, explicit_settings, simulation_settings

        explicit = isinstance(plant.solver, ExplicitSolver)   # the plant's own integrator
        sim = (explicit_settings(n * sub, n * h, ExplicitSolver.method) if explicit
               else simulation_settings(n * sub, n * h))
        sim.timeIntegration.startTime = t0s
        sim.timeIntegration.endTime = t0s + n * h
        if not explicit:
            # a Jacobian per step saves more Newton iterations than it costs against one reused
            # across steps, so it is Exudyn's faster setting for this one solve (the co-simulated
            # plant's restart gives Newton the current mass matrix instead, see plant.solver)
            sim.timeIntegration.newton.modifiedNewtonJacUpdatePerStep = True
        gc.collect()
        t0 = _now()
        exu.SolveDynamic(mbs, sim, solverType=sim.timeIntegration.solverType, updateInitialValues=True)
        wall = _now() - t0
        outputs(h)
        tip = list(model.tip()[0])
    finally:
        system.terminate()
    return {"wall_s": wall, "steps": n, "pre_steps": state["i"], "tip_end": tip}
