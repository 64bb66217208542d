"""Where one step of a co-simulation run goes: an instrumented run of the master with the Exudyn
plant's calls timed one by one (:func:`time_breakdown`), and a compiled-dynamics reference
(:func:`compiled_reference`: pinocchio's forward dynamics on the same Panda data, when installed).

The instrumented run wraps, at class level (an FMU's shell runs the same modules in this process):

* **Exudyn solve**: ``SolveSteps`` less the Python pre-step hook it calls back (which counts as
  plant glue);
* **restart**: ``InitializeSolverInitialConditions`` (the implicit solver's per-step start
  acceleration; none with the explicit one);
* **Exudyn API**: ``GetSystemState``/``SetSystemState`` and the joint-load ``SetObjectParameter``;
* **plant kernels**: the plant's compiled calls (step kernel with the robot's rates, torque law;
  the rate law alone at a step shorter than the robot's cycle, the mid-step contact load alone
  on the general path); inside the plant's C step (:mod:`plant.native_step`) the step times its
  two laws itself, with the clock C reads;
* **plant glue**: the plant block's ``do_step`` less all of the above (with the solver's
  iteration-time sets, each a pybind property set of about a microsecond: three for the implicit
  solver, one or two for the explicit one where its clock is kept, none on the Panda's tree at one
  internal step, which nothing reads the time of);
* **controller kernels**: the controller's compiled calls (inner sample, planner sample; the
  controller's C step, :mod:`controller.native_step`, times its inner samples itself);
* **controller**: the controller block's ``do_step`` less its kernels (its Python);
* **master and FMI**: the run's wall time less everything above (the master's loop, the port
  reads and writes, the FMU shells and the FMI calls).

Each wrapper costs a ``perf_counter`` pair, measured here (``timer_us``) and taken off each share
by its call count, so the shares and the timers add up to the run's wall time; the instrumented
run is itself slower than an untimed one by about the timers' cost.
"""
from __future__ import annotations

import time
from contextlib import contextmanager

__all__ = ["time_breakdown", "compiled_reference", "SHARES", "COMPILED_SHARES"]

_now = time.perf_counter

#: the shares of a step, in the order printed
SHARES = ("exudyn_solve", "restart", "exudyn_api", "plant_glue", "plant_kernels", "controller",
          "controller_kernels", "master_fmi")
#: the shares no Python removes: Exudyn's own calls and the compiled laws
COMPILED_SHARES = ("exudyn_solve", "restart", "exudyn_api", "plant_kernels", "controller_kernels")


def _timer_cost(n: int = 20000) -> float:
    """Seconds one timed wrapper adds around a call (two perf_counter reads and the bookkeeping)."""
    acc = [0.0, 0]

    def f():
        return None

    def w():
        t0 = _now()
        try:
            return f()
        finally:
            acc[0] += _now() - t0
            acc[1] += 1

    t0 = _now()
    for _ in range(n):
        f()
    bare = _now() - t0
    t0 = _now()
    for _ in range(n):
        w()
    return max((_now() - t0 - bare) / n, 0.0)


def _plan(step):
    """A C step's extension module and plan: the step is ``partial(module.step, plan)``, and each
    step module has ``timing(plan, on)`` and ``law_time(plan)`` (cosim/fmi/native/block_step.h)."""
    return step.func.__self__, step.args[0]


class _Acc:
    """Accumulated seconds and calls per key."""

    def __init__(self):
        self.s: dict[str, float] = {}
        self.n: dict[str, int] = {}
        #: (share, step): the blocks' C steps (``Block.native_step``), which time their compiled
        #: laws themselves
        self.native_steps: list = []

    def clear(self) -> None:
        """Every key back to zero (the initialisation's calls are not the steps')."""
        for d in (self.s, self.n):
            for k in d:
                d[k] = 0
        for _, step in self.native_steps:
            mod, plan = _plan(step)
            mod.timing(plan, True)

    def native_laws(self) -> dict[str, tuple[float, int]]:
        """Share -> seconds and calls of the compiled laws inside the C steps since :meth:`clear`."""
        out: dict[str, tuple[float, int]] = {}
        for share, step in self.native_steps:
            mod, plan = _plan(step)
            s, n = mod.law_time(plan)
            s0, n0 = out.get(share, (0.0, 0))
            out[share] = (s0 + s, n0 + n)
        return out

    def wrap(self, key: str, fn):
        s, n = self.s, self.n
        s.setdefault(key, 0.0)
        n.setdefault(key, 0)

        def timed(*a, **k):
            t0 = _now()
            try:
                return fn(*a, **k)
            finally:
                s[key] += _now() - t0
                n[key] += 1

        return timed


@contextmanager
def _instrumented(acc: _Acc):
    """The plant's and the controller's classes with their calls timed into ``acc``."""
    from controller.block import ControllerBlock
    from plant import block as plant_block
    from plant import solver as plant_solver

    patched = []

    def patch(cls, name, new):
        patched.append((cls, name, cls.__dict__.get(name)))
        setattr(cls, name, new)

    Solver = plant_solver.IncrementalSolver
    init0, use0 = Solver.__init__, Solver._use_step

    def wrap_solver(self):
        self._init_ic = acc.wrap("restart", self._init_ic)
        self._solve = acc.wrap("solve", self._solve)
        self._get_sys = acc.wrap("api", self._get_sys)
        self._set_sys = acc.wrap("api", self._set_sys)

    def init(self, mbs, substeps, h=1e-3, pre_step=None, newton="mass"):
        init0(self, mbs, substeps, h, pre_step, newton)
        wrap_solver(self)
        self._hook = acc.wrap("hook", self._hook)
        mbs.SetPreStepUserFunction(self._hook)

    def use_step(self, h):
        use0(self, h)
        wrap_solver(self)

    patch(Solver, "__init__", init)
    patch(Solver, "_use_step", use_step)
    Explicit = plant_solver.ExplicitSolver
    xinit0, xstart0 = Explicit.__init__, Explicit._start

    def xstart(self, h):
        xstart0(self, h)
        self._solve = acc.wrap("solve", self._solve)

    def xinit(self, mbs, substeps, h=1e-3, pre_step=None):
        xinit0(self, mbs, substeps, h, pre_step)
        self._get_sys = acc.wrap("api", self._get_sys)
        self._set_sys = acc.wrap("api", self._set_sys)
        if pre_step is not None and self._pre is None:   # Exudyn calls it back, inside the solve
            mbs.SetPreStepUserFunction(acc.wrap("hook", pre_step))

    patch(Explicit, "__init__", xinit)
    patch(Explicit, "_start", xstart)
    Panda = plant_block.PandaPlant
    pinit0 = Panda.initialize

    def pinit(self, t0):
        pinit0(self, t0)
        self.model.set_joint_load = acc.wrap("api", self.model.set_joint_load)
        self._kernel_full = acc.wrap("kernels", self._kernel_full)
        if self._kernel_carried is not None:
            self._kernel_carried = acc.wrap("kernels", self._kernel_carried)
        if self.guard.law is not None:
            self.guard.law = acc.wrap("kernels", self.guard.law)
        if self.rates._law is not None:
            self.rates._law = acc.wrap("kernels", self.rates._law)
        k = self.model.step_kernel
        k.contact_load = acc.wrap("kernels", k.contact_load)
        if self.native_step is not None:
            acc.native_steps.append(("kernels", self.native_step))

    patch(Panda, "initialize", pinit)
    claws0 = ControllerBlock._build_laws

    def claws(self, P, nf):
        claws0(self, P, nf)
        if self._inner_call is not None:
            self._inner_call = acc.wrap("controller_kernels", self._inner_call)
        if self._planner_compiled is not None:
            fast = self._planner_compiled.fast
            fast.fill_call = acc.wrap("controller_kernels", fast.fill_call)

    cinit0 = ControllerBlock.initialize

    def cinit(self, t0):
        cinit0(self, t0)
        if self.native_step is not None:
            acc.native_steps.append(("controller_kernels", self.native_step))

    patch(ControllerBlock, "_build_laws", claws)
    patch(ControllerBlock, "initialize", cinit)
    from cosim.block import Block
    from cosim.fmi.runtime import call_module

    # the do_step the run calls: Block's body in C where the master's loop and the FMU runtime
    # run it (cosim/fmi/native/block_do_step.h), which a class-level wrapper would turn off
    mod = call_module()
    body = getattr(mod, "block_do_step", None) or Block.do_step
    patch(Panda, "do_step", acc.wrap("plant", body))
    patch(ControllerBlock, "do_step", acc.wrap("controller", body))
    try:
        yield
    finally:
        for cls, name, old in reversed(patched):
            if old is None:
                delattr(cls, name)
            else:
                setattr(cls, name, old)


def time_breakdown(sc, repeat: int = 3) -> dict:
    """The shares of one step (:data:`SHARES`, µs per step) of the best of ``repeat`` instrumented
    runs of scenario ``sc`` (fewest wall seconds), each share net of its timers' cost, the ratio
    of everything outside ``SolveSteps`` to ``SolveSteps``, and what no Python removes: the
    :data:`COMPILED_SHARES` per step and the realtime factor they alone would allow (a ceiling:
    the master's own loop and the solver's iteration-time sets are not in it)."""
    from benchmarks.variants import build_master, timed_advance

    c = _timer_cost()
    best = None
    for _ in range(max(1, repeat)):
        acc = _Acc()
        with _instrumented(acc):
            system, m = build_master(sc)
            try:
                wall, n = timed_advance(m, acc.clear)
                native = acc.native_laws()
            finally:
                system.terminate()
        if best is None or wall < best[0]:
            best = (wall, n, dict(acc.s), dict(acc.n), native)
    wall, steps, s, calls, native = best
    native_s, native_n = native.get("kernels", (0.0, 0))
    cnative_s, cnative_n = native.get("controller_kernels", (0.0, 0))

    # each key's seconds hold the timers of the calls timed inside it (c each), not its own
    def own(key):
        return s.get(key, 0.0)

    def n(*keys):
        return sum(calls.get(k, 0) for k in keys)

    solve = own("solve") - own("hook") - c * n("hook")
    restart, api = own("restart"), own("api")
    # the C step's laws, timed in C (no Python timer in them to take off)
    kernels = own("kernels") + native_s
    plant = (own("plant") - own("solve") - restart - api - kernels + own("hook")
             - c * n("solve", "restart", "api", "kernels"))
    ckernels = own("controller_kernels") + cnative_s
    controller = own("controller") - ckernels - c * n("controller_kernels")
    master = wall - own("plant") - own("controller") - c * n("plant", "controller")
    timers = c * sum(calls.values())
    shares = {"exudyn_solve": solve, "restart": restart, "exudyn_api": api, "plant_glue": plant,
              "plant_kernels": kernels, "controller": controller, "controller_kernels": ckernels,
              "master_fmi": master}
    us = {k: v / steps * 1e6 for k, v in shares.items()}
    outside = sum(v for k, v in us.items() if k != "exudyn_solve")
    compiled = sum(us[k] for k in COMPILED_SHARES)
    step_s = sc.experiment.step_size
    return {"compiled_us_per_step": compiled,
            "realtime_factor_ceiling": step_s / (compiled * 1e-6) if compiled > 0 else float("inf"),
            "steps": steps, "wall_s": wall, "timer_us": c * 1e6, "timers_us_per_step": timers / steps * 1e6,
            "us_per_step": us,
            "ratio_to_solve": {k: v / us["exudyn_solve"] for k, v in us.items()},
            "ratio_outside_solve": outside / us["exudyn_solve"],
            "calls_per_step": {**{k: v / steps for k, v in calls.items()},
                               "native_kernels": native_n / steps,
                               "native_controller_kernels": cnative_n / steps}}


def compiled_reference(steps: int = 20000) -> dict:
    """µs per call of pinocchio's forward dynamics (ABA) on the Panda of robots/ with the probe
    (the 7-DOF chain the plant steps), called from Python with NumPy arrays: the compiled floor of
    the physics. ``{"skipped": why}`` when pinocchio is not installed (the ``benchmark`` extra)."""
    try:
        import pinocchio as pin
    except ImportError:
        return {"skipped": "pinocchio not installed (pip install '.[benchmark]')"}
    import numpy as np

    from plant.robot import DEFAULT_PROBE
    from robots.panda import Q_START, gravity_torque, with_load

    model = _pinocchio_panda(pin)
    data = model.createData()
    q = np.array(Q_START, float)
    v = np.zeros(model.nv)
    tau = pin.rnea(model, data, q, v, np.zeros(model.nv))
    aba = pin.aba
    best = float("inf")
    per = max(1, steps // 5)
    for _ in range(5):
        t0 = _now()
        for _ in range(per):
            aba(model, data, q, v, tau)
        best = min(best, (_now() - t0) / per)
    # the same data: pinocchio's gravity torques against the project's at the start pose
    g = pin.computeGeneralizedGravity(model, data, q)
    own = np.asarray(gravity_torque(Q_START, with_load(*DEFAULT_PROBE)), float).reshape(-1)
    return {"us_per_call": best * 1e6, "nq": model.nq, "version": pin.__version__,
            "gravity_max_abs_diff_Nm": float(np.max(np.abs(g - own)))}


def _pinocchio_panda(pin):
    """The Panda of :func:`robots.panda.with_load` (the plant's default probe merged into the last
    link) as a pinocchio model: revolute z joints, each placed at the previous link's standard-DH
    transform, the link's mass, centre and inertia (about the centre, link frame) in its joint."""
    import numpy as np

    from plant.robot import DEFAULT_PROBE
    from robots.panda import with_load

    mdl = with_load(*DEFAULT_PROBE)
    model = pin.Model()
    model.gravity.linear = np.asarray(mdl["gravity"], float)
    parent, place = 0, pin.SE3.Identity()
    for i in range(7):
        _, d, a, al = mdl["dh"][i]
        ca, sa = np.cos(al), np.sin(al)
        dh = pin.SE3(np.array([[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]]), np.array([a, 0.0, d]))
        j = model.addJoint(parent, pin.JointModelRZ(), place, f"joint{i + 1}")
        # the link frame is the joint frame times its DH transform: the inertia moved there
        inertia = pin.Inertia(float(mdl["mass"][i]), np.asarray(mdl["com"][i], float),
                              np.asarray(mdl["inertia"][i], float))
        model.appendBodyToJoint(j, dh.act(inertia), pin.SE3.Identity())
        parent, place = j, dh
    return model
