"""Incremental stepping of one Exudyn system: build once, initialise once, SolveSteps per step.

The implicit solver (``exu.MainSolverImplicitSecondOrder``) runs as the trapezoidal rule
(Newmark beta = 1/4, gamma = 1/2): no numerical dissipation, so the energy test measures the model.

The solver keeps the start-of-step acceleration in its own vector (``GetAAlgorithmic``), which
``GetSystemState``/``SetSystemState`` do not cover and which has no setter. So at the start of every
communication step the current state is copied into Exudyn's *initial* configuration and
``InitializeSolverInitialConditions`` recomputes the consistent acceleration from it (one mass-matrix
solve). Two consequences, both wanted: a step depends on (q, q_t), the inputs
and the parameters only, so a restored system steps bitwise identically; and the acceleration at
the step start already sees the new (zero-order-held) inputs, so the trapezoidal rule integrates
the held input over the whole step instead of averaging it with the previous one. No Jacobian of an
earlier step influences the iterates either (see the Newton iteration matrix below).

The restart is not a mere predictor: the trapezoidal rule uses the start-of-step acceleration in
its update, so without it a step integrates the mean of the previous and the new held input. A
controller that changes its torques every step (the Panda's) would feel that half-step lag in the
positions and, through the stiff contact, far more in the contact forces; so the restart runs at
every step, not only after a restore. It costs one ``SetSystemState`` into the initial
configuration plus ``InitializeSolverInitialConditions``. That call recomputes the step size from
the *settings'* start/end time, so those stay fixed and the iteration's own time fields are set
after it: the internal step must be the communication step over ``substeps`` to the last bit, as
a closed loop carries any difference into its results.

Newton iteration matrix (``newton="mass"``, the Panda): the restart factorises the mass matrix
M(q_n) (for the start acceleration) in the solver's Jacobian storage, and Newton then iterates with
it instead of a freshly differentiated Jacobian: ``SolveSteps`` requests a Jacobian at every call,
and the solver's pre-step hook withdraws that request for the first internal step. In the solver's
scaled acceleration form the full Jacobian is M + gamma h D + beta h^2 K; at h = 1 ms the D and K
terms of the Panda (gravity; no stiff element, the contact enters as an explicit joint load) are
~1e-3 of M, so Newton contracts by ~1e-3 per iteration. Should contraction fall short
(> ``modifiedNewtonContractivity``), Exudyn computes the full Jacobian itself within the same step.
The iteration matrix is thus a function of the step's start state only, so rollback stays bitwise,
and results agree with per-step Jacobians to Newton tolerance (tests/plant/test_plant_kinematics.py).
A step then takes a Newton iteration or so more than with a fresh Jacobian and no Jacobian at all
(a numerical one costs a right-hand side per joint): the cheaper step.
``newton="jacobian"`` (the probe plant, whose 10 kN/m servo makes K matter) keeps Exudyn's Jacobian
at every internal step.

:class:`ExplicitSolver` integrates with Exudyn's classical Runge-Kutta instead (RK44,
``exu.MainSolverExplicit``), the Panda's default (``plant.integrator``). Nothing in the Panda's
tree is stiff: the joint torques and the contact's load are held over the step (the contact enters
as an explicit load, :mod:`plant.robot`). So an explicit step at 1 ms is far more accurate than
the implicit one (fourth order, no Newton tolerance; docs/design.md, The plant's integrator), and
it needs neither a restart nor Newton. Its four stages read (q, q_t), the inputs and the parameters
only, so a restored system steps bitwise identically without a copy of the state per step. With
one internal step and nothing in the system that reads Exudyn's time (:func:`reads_time`), a step
is the same bits at any time, and Exudyn's clock is left where it is.

No solution, sensor or solver-information files are written and nothing is printed.
"""
from __future__ import annotations

import math

import exudyn as exu

__all__ = ["IncrementalSolver", "ExplicitSolver", "INTEGRATORS", "make_solver", "reads_time",
           "simulation_settings", "explicit_settings", "NEWTON_RELATIVE_TOLERANCE", "NEWTON_ABSOLUTE_TOLERANCE"]

_INITIAL = exu.ConfigurationType.Initial

#: Newton's tolerance relative to a step's initial residual (~ M times the acceleration change
#: over the step): loose enough to spare Newton iterations against a tight tolerance, tight enough
#: that the iterates' error stays orders of magnitude below the internal step's discretisation
#: error; the closed loop stays within 1e-6 rad of a tight-tolerance reference over the
#: liver-scan's contact phase (tests/plant/test_newton_tolerance.py)
NEWTON_RELATIVE_TOLERANCE = 1e-5
#: Newton's absolute tolerance (of the scaled residual)
NEWTON_ABSOLUTE_TOLERANCE = 1e-10


def simulation_settings(substeps: int, h: float, jacobian_per_step: bool = False) -> "exu.SimulationSettings":
    """The plant's Exudyn settings: ``substeps`` implicit trapezoidal steps over [0, h], modified
    Newton (a Jacobian per step if ``jacobian_per_step``), no files, no console output."""
    sim = exu.SimulationSettings()
    ti = sim.timeIntegration
    ti.numberOfSteps = int(substeps)
    ti.startTime = 0.0
    ti.endTime = h
    ti.verboseMode = 0
    ti.verboseModeFile = 0
    ti.generalizedAlpha.useNewmark = True
    ti.generalizedAlpha.newmarkBeta = 0.25
    ti.generalizedAlpha.newmarkGamma = 0.5
    ti.generalizedAlpha.computeInitialAccelerations = True
    ti.newton.useModifiedNewton = True
    ti.newton.modifiedNewtonJacUpdatePerStep = bool(jacobian_per_step)  # see the module docstring
    ti.newton.relativeTolerance = NEWTON_RELATIVE_TOLERANCE
    ti.newton.absoluteTolerance = NEWTON_ABSOLUTE_TOLERANCE
    ti.adaptiveStep = False
    ti.automaticStepSize = False
    ti.stepInformation = 0
    sol = sim.solution
    sol.file.write = False
    sol.sensors.active = False
    sol.sensors.writePeriod = 1e30
    sol.restart.write = False
    sol.solverInformationFileName = ""
    sol.file.writePeriod = 1e30
    sim.show.computationTime = False
    sim.show.statistics = False
    sim.show.globalTimers = False
    sim.linearSolver.solverType = exu.LinearSolverType.EigenDense
    return sim


def explicit_settings(substeps: int, h: float, method: str = "RK44") -> "exu.SimulationSettings":
    """The plant's settings for Exudyn's explicit ``method`` (a ``exu.DynamicSolverType`` name):
    ``substeps`` steps over [0, h], no end-of-step accelerations (no output reads them: they would
    cost a fifth right-hand side), no files, no console output."""
    sim = simulation_settings(substeps, h)
    ti = sim.timeIntegration
    ti.solverType = getattr(exu.DynamicSolverType, method)
    ti.explicit.computeEndOfStepAccelerations = False
    return sim


class IncrementalSolver:
    """Owns the solver of an assembled ``mbs``; :meth:`advance` integrates [t, t + h].

    Parameters
    ----------
    mbs : an assembled Exudyn MainSystem.
    substeps : internal integration steps per communication step.
    h : the expected communication step (s); another h is accepted (re-sets the step count).
    pre_step : the model's own ``PreStepUserFunction`` ``(mbs, t) -> bool``, if any: the solver owns
        the hook (it withdraws the Jacobian request of each call's first internal step) and calls it.
    newton : ``"mass"`` - iterate with the restart's mass matrix (module docstring); ``"jacobian"``
        - Exudyn's Jacobian at every internal step (for stiff models: against the probe's 10 kN/m
        servo the mass matrix is a poor iteration matrix, and the Jacobian converges in far fewer).
    """

    def __init__(self, mbs, substeps: int, h: float = 1e-3, pre_step=None, newton: str = "mass"):
        if newton not in ("mass", "jacobian"):
            raise ValueError(f"newton must be 'mass' or 'jacobian', got {newton!r}")
        self.mbs = mbs
        self.substeps = int(substeps)
        self.newton = newton
        self.sim = simulation_settings(self.substeps, h, jacobian_per_step=newton == "jacobian")
        self.solver = exu.MainSolverImplicitSecondOrder()
        self.solver.InitializeSolver(mbs, self.sim)
        self._h = h
        # bound once: pybind attribute lookups are dear on the per-step path
        self._sd = mbs.systemData
        self._it = self.solver.it          # a reference to the solver's own iteration data
        self._conv = self.solver.conv      # and to its convergence flags
        self._init_ic = self.solver.InitializeSolverInitialConditions
        self._solve = self.solver.SolveSteps
        self._get_sys = self._sd.GetSystemState
        self._set_sys = self._sd.SetSystemState
        self._first = False
        # the system state the last step ended in (GetSystemState's arrays, which nothing
        # writes), or None: read live, the system built or set by someone else since
        self._state = None
        def hook(mbs_, t):
            if self._first:  # SolveSteps has just requested a Jacobian: iterate with M(q_n) instead
                self._first = False
                self._conv.jacobianUpdateRequested = False
            return True if pre_step is None else pre_step(mbs_, t)

        self._hook = hook  # keep the Python function alive
        mbs.SetPreStepUserFunction(hook)

    def advance(self, t: float, h: float, before=None, load_set: bool = False):
        """Integrate [t, t + h]; ``before()`` (if given) runs after the restart, before the steps.
        Returns the system state at t + h (``GetSystemState``: ``[q, q_t, ...]``, NumPy arrays,
        which the caller reads and does not write: the next step starts from them). ``load_set``
        (the caller has set the first internal step's load) changes nothing here: Exudyn calls the
        pre-step hook, which also withdraws the Jacobian's request."""
        # current -> initial configuration in one call (coordinates, velocities, empty ODE1/AE/data):
        # the state the last step returned, as only this solver steps or sets the system
        st = self._state
        self._set_sys(self._get_sys() if st is None else st, _INITIAL)
        if before is not None:
            before()
        if h != self._h:
            self._use_step(h)
        self._init_ic(self.mbs, self.sim)
        it = self._it
        it.startTime = t
        it.endTime = t + h
        it.currentTime = t
        self._first = self.newton == "mass"
        self._state = None    # a step that fails leaves the system where it stopped
        if not self._solve(self.mbs, self.sim):
            raise RuntimeError(f"Exudyn step [{t}, {t + h}] did not converge: "
                               f"{self.solver.GetErrorString()}")
        st = self._state = self._get_sys()
        return st

    def _use_step(self, h: float) -> None:
        """Settings and solver for another communication step ``h`` (s). The solver is initialised
        anew for it: the Newmark update takes its step from the settings, so only setting the
        iteration's step sizes would integrate positions over ``h`` with velocities and
        accelerations for the settings' step (half the velocity at half the step)."""
        self._h = h
        self.sim = simulation_settings(self.substeps, h, jacobian_per_step=self.newton == "jacobian")
        self.solver.InitializeSolver(self.mbs, self.sim)
        self._it = self.solver.it
        self._conv = self.solver.conv
        self._init_ic = self.solver.InitializeSolverInitialConditions
        self._solve = self.solver.SolveSteps

    def get_state(self):
        """A snapshot (copies) of the system state (``GetSystemState``: coordinates, velocities and
        the ODE1/algebraic/data parts, empty here); with the restart in :meth:`advance` this is
        everything the next step depends on besides inputs and parameters."""
        return [a.copy() for a in self.mbs.systemData.GetSystemState()]

    def set_state(self, state) -> None:
        self._state = [a.copy() for a in state]
        self.mbs.systemData.SetSystemState([a.copy() for a in self._state])


class ExplicitSolver:
    """Owns the explicit solver (RK44, module docstring) of an assembled ``mbs``; the interface of
    :class:`IncrementalSolver`. ``pre_step`` runs at the start of every internal step: with one
    internal step it is called here, before ``SolveSteps`` (Exudyn calling it back costs more and
    does the same), with several Exudyn calls it."""

    #: Exudyn's explicit method (``exu.DynamicSolverType``)
    method = "RK44"

    def __init__(self, mbs, substeps: int, h: float = 1e-3, pre_step=None):
        self.mbs = mbs
        self.substeps = int(substeps)
        self._pre = pre_step if self.substeps == 1 else None
        mbs.SetPreStepUserFunction(pre_step if pre_step is not None and self.substeps > 1 else 0)
        #: whether Exudyn's clock follows the steps: several internal steps end at its end time,
        #: and a user function may read it; one step of a system that nothing in Exudyn reads the
        #: time of is the same bits at any time, and its clock is not set (a pybind property set
        #: per step)
        self.clocked = self.substeps > 1 or reads_time(mbs)
        self.solver = exu.MainSolverExplicit()
        self._start(h)
        sd = mbs.systemData
        self._get_sys = sd.GetSystemState
        self._set_sys = sd.SetSystemState

    def _start(self, h: float) -> None:
        """Settings and solver for the communication step ``h`` (s): the internal step is taken
        from the settings, so a new ``h`` initialises the solver anew."""
        self._h = h
        self.sim = explicit_settings(self.substeps, h, self.method)
        self.solver.InitializeSolver(self.mbs, self.sim)
        self._it = self.solver.it
        self._solve = self.solver.SolveSteps
        if self.substeps == 1:
            # Exudyn's fixed-step loop ends after the step whose end reaches the end time
            # (SolveSteps); an end time before every step makes each call one step, whatever t
            self._it.endTime = -math.inf

    def advance(self, t: float, h: float, before=None, load_set: bool = False):
        """Integrate [t, t + h] from the current state; ``before()`` (if given) runs first. Returns
        the system state at t + h (``GetSystemState``, read and not written by the caller).
        ``load_set``: the caller has set the first internal step's load, so at one internal step
        the model's pre-step hook, which would set it, is not called."""
        if before is not None:
            before()
        if h != self._h:
            self._use_step(h)
        # the explicit fixed-step loop takes its step's time from the start time and the step
        # index (Exudyn's UpdateCurrentTime), so the iteration's current time is not set; with
        # several internal steps the end time says how many
        if self.clocked:
            it = self._it
            it.startTime = t
            if self.substeps > 1:
                it.endTime = t + h
        if self._pre is not None and not load_set:
            self._pre(self.mbs, t)
        if not self._solve(self.mbs, self.sim):
            self.step_failed(t, h)
        return self._get_sys()

    def step_failed(self, t: float, h: float):
        """Raise the error of a step ``[t, t + h]`` that Exudyn did not complete."""
        raise RuntimeError(f"Exudyn step [{t}, {t + h}] failed: {self.solver.GetErrorString()}")

    def _use_step(self, h: float) -> None:
        """Another communication step ``h``: InitializeSolver resets the system to its initial
        configuration, so the current state is carried over it."""
        st = [a.copy() for a in self._get_sys()]
        self._start(h)
        self._set_sys(st)

    def get_state(self):
        """A snapshot (copies) of the system state: everything the next step depends on besides
        inputs and parameters."""
        return [a.copy() for a in self._get_sys()]

    def set_state(self, state) -> None:
        self._set_sys([a.copy() for a in state])


#: the system-wide user functions of an Exudyn ``MainSystem``, by their getters
_SYSTEM_USER_FUNCTIONS = ("GetPreStepUserFunction", "GetPostStepUserFunction", "GetPostNewtonUserFunction",
                          "GetPreNewtonResidualUserFunction", "GetSystemJacobianUserFunction")


def reads_time(mbs) -> bool:
    """Whether anything Exudyn evaluates in a step of ``mbs`` may read the system's time: a user
    function of an object, a load or a sensor (any ``...UserFunction`` parameter that is set), or
    a system-wide one. Without any, a step's result depends on the state and the parameters only."""
    sd = mbs.systemData
    items = ([mbs.GetObject(i) for i in range(sd.NumberOfObjects())]
             + [mbs.GetLoad(i) for i in range(sd.NumberOfLoads())]
             + [mbs.GetSensor(i) for i in range(sd.NumberOfSensors())])
    if any(v != 0 for d in items for k, v in d.items() if k.endswith("UserFunction")):
        return True
    return any(getattr(mbs, name)() != 0 for name in _SYSTEM_USER_FUNCTIONS)


#: ``plant.integrator`` -> the solver class
INTEGRATORS = {"rk4": ExplicitSolver, "trapezoidal": IncrementalSolver}


def make_solver(integrator: str, mbs, substeps: int, h: float = 1e-3, pre_step=None):
    """The solver ``integrator`` names (:data:`INTEGRATORS`) for an assembled ``mbs``."""
    return INTEGRATORS[integrator](mbs, substeps, h, pre_step=pre_step)
