"""Plant blocks: :class:`ProbePlant` (3-DOF probe body) and :class:`PandaPlant` (7-DOF Panda).

Ports follow docs/interfaces.md. Both blocks build their Exudyn system and initialise its solver
once (``initialize``); every communication step applies the held inputs, integrates
``plant.substeps`` internal steps with ``SolveSteps`` (implicit trapezoidal for the probe, the
Panda's ``plant.integrator``: explicit RK44 by default, :mod:`plant.solver`) and writes the
outputs. Every output depends on the state only (``depends_on=()``): no direct feedthrough.

The contact outputs (``contact.*``, ``tissue.local_stiffness``) are the tissue law of
:mod:`plant.tissue` evaluated at the end-of-step tip state; ``sensor.*`` is the F/T sensor model of
:mod:`plant.sensor` applied to the true wrench at the sensor (the probe tip for the probe variant,
the flange for the Panda). The Panda plant computes all of them, with its limit utilisations and
the next step's contact load, in one compiled call per step (:mod:`plant.step_kernel`; where its
results land, :mod:`plant.kernel_layout`). The blocks' variables are declared in :mod:`plant.ports`,
the tissue's parameters and their set-up, which both blocks share, in :mod:`plant.plant_base`.

State (``get_state``/``set_state``): the Exudyn system state (``GetSystemState``: coordinates and
velocities; a step depends on nothing else of Exudyn's, see :mod:`plant.solver`), the sensor's
random stream, offsets and filter and the contact law's internal state (a law with states,
``sls``: held over a step, updated after it from the penetration at its start and end), beside
the port values (which hold the inputs, so the held commands/torques are restored too); the
sensor's state holds its delay line.

The Panda plant enforces the robot's limits (:mod:`plant.limits`, ``limits.mode``): in ``reflex``
mode a breach fails the step with a BlockError in the master's safety form; ``saturate`` clips the
torques. Its ``limits.*`` outputs report the per-joint utilisation.

Bad parameters raise :class:`~cosim.block.BlockError` from ``initialize`` (the FMU shell turns it
into a failed fmi2ExitInitializationMode / first fmi2DoStep), a NaN or infinite input raises it from
``set_real`` or ``step``; each message names the variable and the value.
"""
from __future__ import annotations

import operator

from cosim.block import BlockError

from plant.kernel_layout import (KERNEL_ENERGIES, KERNEL_JOINT_ANGLES, KERNEL_PROBE_AXIS,
                                 KERNEL_QD_UTILISATION, KERNEL_READ_BACK, KERNEL_SENSOR_PUBLISHED,
                                 KERNEL_SENSOR_READING, KERNEL_TIP_VELOCITY, KERNEL_VALUES,
                                 READ_BACK_BREACH, READ_BACK_CONTACT_LOAD, READ_BACK_COM_VELOCITY,
                                 READ_BACK_FLANGE_OMEGA, READ_BACK_SENSOR_FILTERED,
                                 READ_BACK_SENSOR_OFFSET, TORQUE_ACTED,
                                 TORQUE_APPLIED, TORQUE_JOINT_TOTAL, TORQUE_UTILISATION)
from plant.limits import MODES, LimitGuard, Reflex, RobotRates, rates_law
from plant.native_step import native_step
from plant.plant_base import PlantBlock, tissue_parameters
from plant.ports import panda_variables, probe_variables, span
from plant.solver import INTEGRATORS, IncrementalSolver, make_solver
from plant.step_kernel import NO_TORQUES, torque_law
from plant.tissue import contact, contact_energies, contact_powers, law_state, port_energy, stored_energy

__all__ = ["ProbePlant", "PandaPlant"]


class ProbePlant(PlantBlock):
    """Rigid probe body (3 translational DOF) servoed to commanded position/velocity, on tissue."""

    model_name = "PlantProbe"
    description = ("Robot-tissue plant, probe variant: a 3-DOF rigid probe body (Exudyn mass point) "
                   "servoed to the commanded pose, tissue with its contact law (tissue.law), 6-axis F/T "
                   "sensor model")

    def __init__(self):
        super().__init__([
            *tissue_parameters("flat", -0.01, 2),
            *probe_variables(),
        ])
        self._init_indices()
        self._i_pc = self.vrs("probe.position_cmd[*]")
        self._i_vc = self.vrs("probe.velocity_cmd[*]")
        self._i_fc = self.vrs("probe.force_cmd[*]")

    def _cmds(self):
        v = self.values
        return ([v[i] for i in self._i_pc], [v[i] for i in self._i_vc], [v[i] for i in self._i_fc])

    def apply_inputs(self) -> None:
        """Hand the current commands to the Exudyn model, held over the coming step."""
        self.model.set_inputs(*self._cmds())

    def write_outputs(self, h: float) -> None:
        """All outputs from the current system state, at the end of a step ``h``."""
        p, vel = self.model.tip()
        self._write_outputs(p, vel, h)

    def _write_outputs(self, p, vel, h):
        """Write the tip, contact and sensor outputs for the end-of-step tip state p, vel (the
        sensor sits at the tip: it measures the contact force and no torque), after the contact
        law's state has been updated over the step."""
        v = self.values
        surface = self.breathing.at(self._t_end)
        s = ()
        if self.tissue.contact_law.states:   # from the last outputs' penetration to this one
            s = self.model.law_state = law_state(self.model.law_state, v[self._i_pen], p, h, self.tissue,
                                                 surface=surface)
        f, fn, nrm, pen, k = contact(p, vel, self.tissue, s, surface)
        previous = self._get_previous(v)
        v[self._i_pe] = port_energy(previous, vel, f, h)
        v[self._i_se] = stored_energy(pen, k, self.tissue, s=s)
        powers = contact_powers(p, vel, f, fn, nrm, pen, k, self.tissue, s=s, surface=surface)
        v[self._s_energies] = (0.5 * self._mass * (vel[0] ** 2 + vel[1] ** 2 + vel[2] ** 2),
                               *contact_energies(previous[7:], powers, h), *powers)
        v[self._s_pos] = p
        v[self._s_vel] = vel
        v[self._s_cf] = f
        v[self._s_n] = nrm
        v[self._i_fn] = fn
        v[self._i_pen] = pen
        v[self._i_k] = k
        v[self._s_sensor] = self.sensor.measure((*f, 0.0, 0.0, 0.0), h)

    def _exact_step(self, t, h):
        """Exact tracking: the tip moves along the held command from the time it arrived."""
        pc, vc, _ = self._cmds()
        ex = self._exact
        if ex[0] != (tuple(pc), tuple(vc)):
            ex[0], ex[1] = (tuple(pc), tuple(vc)), t
        dt = t + h - ex[1]
        p = [pc[i] + dt * vc[i] for i in range(3)]
        self._write_outputs(p, list(vc), h)

    def initialize(self, t0):
        from plant.probe import ProbeModel

        self._common_setup(t0)
        mass = self._mass = self._real("probe.mass", 0.0, strict=True)
        ks = self._real("servo.stiffness", 0.0)
        ds = self._real("servo.damping", 0.0)
        g = self._real("probe.gravity")
        p0 = self._vec("probe.position_start", 3)
        v0 = self._vec("probe.velocity_start", 3)
        tracking = self.param("probe.tracking")
        if tracking not in ("servo", "exact"):
            self._bad("probe.tracking", tracking, "must be one of servo, exact")
        self._check_inputs()
        self.model = ProbeModel(self.tissue, mass, ks, ds, p0, v0, g, self.breathing)
        self.apply_inputs()  # before the solver computes initial accelerations
        self.solver = IncrementalSolver(self.model.mbs, self.substeps, newton="jacobian")
        self.write_outputs(0.0)
        # exact tracking: [the command followed, the time it arrived]; starts at the start pose
        self._exact = [None, t0] if tracking == "exact" else None

    def step(self, t, h):
        self._check_inputs()
        self._t_end = t + h
        if self._exact is not None:
            self._exact_step(t, h)
            return
        self.apply_inputs()
        self.solver.advance(t, h)
        self.write_outputs(h)

    def get_internal_state(self):
        s = super().get_internal_state()
        return None if s is None else (s, None if self._exact is None else list(self._exact),
                                       tuple(self.model.law_state))

    def set_internal_state(self, state):
        if state is None:
            return
        super().set_internal_state(state[0])
        if state[1] is not None:
            self._exact = list(state[1])
        self.model.law_state = tuple(state[2])


class PandaPlant(PlantBlock):
    """7-DOF Franka Panda kinematic tree with probe, flange F/T sensor and tissue (torque input)."""

    model_name = "PlantPanda"
    description = ("Robot-tissue plant, Panda variant: Exudyn kinematic tree of the 7-DOF Franka "
                   "Panda (gravity on) driven by joint torques, probe at the flange, flange F/T "
                   "sensor, tissue with its contact law (tissue.law) on a curved abdomen")

    def __init__(self):
        super().__init__([
            *tissue_parameters("abdomen", 0.15, 1),
            *panda_variables(),
        ])
        self._init_indices()
        self._i_tau = self.vrs("robot.tau[*]")
        self._get_tau = operator.itemgetter(*self._i_tau)  # the 7 torques as a tuple
        self._i_q = self.vrs("robot.q[*]")
        self._i_qd = self.vrs("robot.qd[*]")
        self._i_ta = self.vrs("robot.tau_applied[*]")
        self._i_tu = self.vrs("limits.tau_utilisation[*]")
        self._i_qu = self.vrs("limits.qd_utilisation[*]")
        self._i_lim = [self.vr[n] for n in ("limits.saturated", "limits.time_saturated",
                                            "limits.time_beyond")]
        self._s_q, self._s_qd, self._s_ta, self._s_qu, self._s_tu = (
            span(i) for i in (self._i_q, self._i_qd, self._i_ta, self._i_qu, self._i_tu))
        self._s_axis = span(self.vrs("probe.axis[*]"))
        self._s_rates = span(list(range(self.vr["limits.q_utilisation[1]"],
                                        self.vr["limits.rotation_jerk_utilisation"] + 1)))
        if self._i_in != self._i_tau:
            raise BlockError("the Panda plant's inputs must be its 7 joint torques (step checks them so)")
        # the kernel's first block is the outputs from probe.position to robot.qd, in value order
        self._s_values = slice(self._s_pos.start, self._s_qd.stop)
        a = self._s_values.start
        if (self._s_sensor != slice(a + KERNEL_SENSOR_READING.start, a + KERNEL_SENSOR_READING.stop)
                or self._s_vel != slice(a + KERNEL_TIP_VELOCITY.start, a + KERNEL_TIP_VELOCITY.stop)):
            raise BlockError("the sensor's and the tip velocity's outputs are not where the step kernel writes them")
        if self._s_values.stop - self._s_values.start != KERNEL_VALUES.stop or self._s_q.start != (
                self._s_pos.start + KERNEL_JOINT_ANGLES.start):
            raise BlockError("the outputs from probe.position to robot.qd are not the step kernel's first block")
        self._end_state = None   # (q, qd, v_tip) of the last outputs if beyond a limit, else None

    def initialize(self, t0):
        from plant.robot import PandaModel, gravity_torques

        self._common_setup(t0)
        q0 = self._vec("robot.q_start", 7)
        length = self._real("probe.length", 0.0)
        probe = (self._real("probe.mass", 0.0), self._real("probe.com"),
                 tuple(self._real(f"probe.inertia[{i}]", 0.0) for i in (1, 2, 3)))
        self._com_velocity = (0.0, 0.0, 0.0)   # the probe centre's at the last outputs (m/s, W)
        mode = self.param("limits.mode")
        if mode not in MODES:
            self._bad("limits.mode", mode, f"must be one of {', '.join(MODES)}")
        integrator = self.param("plant.integrator")
        if integrator not in INTEGRATORS:
            self._bad("plant.integrator", integrator, f"must be one of {', '.join(INTEGRATORS)}")
        self.guard = LimitGuard(mode, torque_law(mode == "saturate"))
        self._check_inputs()
        self.model = PandaModel(self.tissue, q0, length, sensor=self.sensor.config,
                                breathing=self.breathing, probe=probe,
                                publish=self.sensor.kernel_publish)
        # the kernel's outputs from probe.position to robot.qd and the utilisations written
        # straight into values; what the next step starts from (the port energy's previous
        # outputs, the sensor's offsets and channels) carried in the kernel when compiled
        kernel = self.model.step_kernel
        a = self._s_values.start
        if kernel.publishes:   # the published sample where the filtered one was
            values = [(a, KERNEL_VALUES.start, KERNEL_SENSOR_READING.start),
                      (self._s_sensor.start, KERNEL_SENSOR_PUBLISHED.start, KERNEL_SENSOR_PUBLISHED.stop),
                      (a + KERNEL_SENSOR_READING.stop, KERNEL_SENSOR_READING.stop, KERNEL_VALUES.stop)]
        else:
            values = [(a, KERNEL_VALUES.start, KERNEL_VALUES.stop)]
        rl = kernel.rates_layout["utilisations"]
        # the robot rates straight into values from the compiled kernel; a step that takes them in
        # Python (RobotRates.in_kernel says which) writes its own over them
        rates_run = [(self._s_rates.start, rl.start, rl.stop)] if kernel.compiled else []
        #: the sensor's bias, quantisation or delay is left to the sensor in Python
        self._publish_here = self.sensor.publishes and not kernel.publishes
        runs = [*values,
                (self._s_qu.start, KERNEL_QD_UTILISATION.start, KERNEL_QD_UTILISATION.stop),
                (self._s_energies.start, KERNEL_ENERGIES.start, KERNEL_ENERGIES.stop),
                (self._s_axis.start, KERNEL_PROBE_AXIS.start, KERNEL_PROBE_AXIS.stop),
                *rates_run]
        self._kernel_full, self._kernel_carried = kernel.writers(runs)
        self._carried = False
        self.model.substep = 1e-3 / self.substeps
        self.apply_inputs()
        v = self.values
        if not any(self._get_tau(v)):
            # nothing commanded yet: the arm holds itself against gravity, as the robot does before
            # its first command
            hold = tuple(float(x) for x in gravity_torques(self.model.robot, q0))
            self.model.set_inputs(hold)
            v[self._s_ta] = hold
        self.guard.prev = tuple(v[self._s_ta])   # where the first command's torque rate is taken from
        self._outputs(0.0)
        self.rates = RobotRates(law=rates_law())
        self.rates.start(t0, v[self._s_qd], v[self._s_ta], v[self._s_vel], self._omega)
        if kernel.compiled and self._kernel_carried is not None:
            self.rates.attach_kernel(kernel.input, *kernel.rates_input)
            kernel.set_rates_period(self.rates.period)
        v[self._s_rates] = self.rates.utilisations(v[self._s_q], (0.0,) * 7, (0.0,) * 7, (0.0,) * 7,
                                                   (v[self._s_vel], *[(0.0,) * 3] * 2, self._omega,
                                                    *[(0.0,) * 3] * 2))
        self.model.hold_contact_torque(self._mid[1])  # before the solver's initial accelerations
        self.solver = make_solver(integrator, self.model.mbs, self.substeps, pre_step=self.model.pre_step)
        #: the per-step path below in one C call where it can take the step (plant.native_step)
        self.native_step = native_step(self, runs)

    def apply_inputs(self, t: float = 0.0, h: float = 0.0, load=None, tau=None) -> None:
        """Hand the current joint torques (``tau``: those of values, if already read) to the
        Exudyn model, held over the coming step ``[t, t + h]`` (clipped in saturate mode; a breach
        in reflex mode raises BlockError); with ``load``, the contact load (N m) of the step's
        first internal step, applied with them."""
        if tau is None:
            tau = self._get_tau(self.values)
        rates = getattr(self, "rates", None)
        ref = rates.torque_reference(t + h) if rates is not None and h > 0 else None
        try:
            applied, util, total = self.guard.torques(tau, t, h, load, ref,
                                                      None if ref is None else rates.period)
        except Reflex as exc:
            raise BlockError(f"{self.model_name}: {exc}") from None
        if load is None:
            self.model.set_inputs(applied)
        else:
            self.model.apply_load(applied, load, total)
        v, g = self.values, self.guard
        v[self._s_ta] = applied
        v[self._s_tu] = util
        i = self._i_lim
        v[i[0]] = 1.0 if g.saturated else 0.0
        v[i[1]] = g.time_saturated

    def write_outputs(self, h: float) -> None:
        """All outputs from the current system state, at the end of a step ``h`` (and the contact
        load at the coming step's mid-step prediction)."""
        self._outputs(h)

    def _outputs(self, h, st=None):
        """All outputs from the current system state (``st``: that state if already read), and the
        contact load at the coming step's mid-step prediction (``self._mid``): one call of the
        plant's step kernel (:mod:`plant.step_kernel`)."""
        m = self.model
        if st is None:
            st = m.mbs.systemData.GetSystemState()
        hh = 0.5 * m.substep
        sensor, v = self.sensor, self.values
        t, at = self._t_end, self.breathing.at
        # the robot rates are the caller's (RobotRates.record): the kernel's are not taken
        if self._carried:
            y = self._kernel_carried(v, KERNEL_READ_BACK.start, KERNEL_READ_BACK.stop, st[0], st[1],
                                     at(t + hh), hh, h, at(t), *sensor.step_noise(h), NO_TORQUES, 1.0)
        else:    # the first step, or after a restore: everything from values and the sensor
            y = self._kernel_full(v, KERNEL_READ_BACK.start, KERNEL_READ_BACK.stop, st[0], st[1],
                                  at(t + hh), hh, h, at(t), *sensor.step_noise(h), NO_TORQUES, 1.0,
                                  self._get_previous(v), sensor.offset, sensor.out,
                                  self._com_velocity)
            self._carried = self._kernel_carried is not None
        self._mid = (hh, y[READ_BACK_CONTACT_LOAD])
        self._omega = y[READ_BACK_FLANGE_OMEGA]
        self._com_velocity = y[READ_BACK_COM_VELOCITY]
        sensor.commit(y[READ_BACK_SENSOR_OFFSET], y[READ_BACK_SENSOR_FILTERED])
        if self._publish_here:     # the kernel wrote the filter's output: bias, quantise, delay it
            v[self._s_sensor] = sensor.publish(sensor.out)
        self._end_state = (v[self._s_q], v[self._s_qd], v[self._s_vel]) if y[READ_BACK_BREACH] else None

    def step(self, t, h):
        v = self.values
        self._t_end = t + h
        tau = self._get_tau(v)
        s = sum(tau)            # the torques are the plant's inputs: _check_inputs' sum
        if s - s != 0.0:
            self._check_inputs()
        m = self.model
        m.substep = h / self.substeps
        hh = 0.5 * m.substep
        mid = self._mid
        g = self.guard
        law = g.law
        if not self._carried or law is None or g.prev is None or mid[0] != hh:
            self._step_general(t, h, tau)
            return
        # the per-step path: apply_inputs and _outputs written out for the compiled laws, the
        # same calls and writes (tests/plant/test_plant_step_paths.py holds the two paths equal)
        load = mid[1]
        rates = self.rates
        t_end = self._t_end
        # in_kernel: the step kernel takes the robot rates this step
        in_kernel, ref, since = rates.step_reference(t_end)
        period = rates.period
        y = law(tau, ref, period, load)
        if y[TORQUE_ACTED] or g.saturated:    # a clip or breach now, or a clip flag to clear
            try:
                g.account(y[TORQUE_ACTED], tau, ref, t, h, period)
            except Reflex as exc:
                raise BlockError(f"{self.model_name}: {exc}") from None
        g.prev = applied = tuple(y[TORQUE_APPLIED])
        m.apply_load(applied, load, y[TORQUE_JOINT_TOTAL])
        v[self._s_ta] = applied
        v[self._s_tu] = y[TORQUE_UTILISATION]
        i = self._i_lim
        v[i[0]] = 1.0 if g.saturated else 0.0
        v[i[1]] = g.time_saturated
        st = self.solver.advance(t, h, load_set=True)
        sensor = self.sensor
        at = self.breathing.at
        y = self._kernel_carried(v, KERNEL_READ_BACK.start, KERNEL_READ_BACK.stop, st[0], st[1],
                                 at(t_end + hh), hh, h, at(t_end), *sensor.step_noise(h), applied, since)
        self._mid = (hh, y[READ_BACK_CONTACT_LOAD])
        self._omega = omega = y[READ_BACK_FLANGE_OMEGA]
        self._com_velocity = y[READ_BACK_COM_VELOCITY]
        sensor.commit(y[READ_BACK_SENSOR_OFFSET], y[READ_BACK_SENSOR_FILTERED])
        if self._publish_here:
            v[self._s_sensor] = sensor.publish(sensor.out)
        if in_kernel:
            rates.kernel_recorded(t_end, applied)
        else:
            v[self._s_rates] = rates.record(t_end, v[self._s_q], v[self._s_qd], applied, v[self._s_vel],
                                            omega)
        if y[READ_BACK_BREACH]:     # the step kernel found a limit breached
            self._breached(t, h)
        else:
            self._end_state = None

    def _breached(self, t, h):
        """The state at the end of the step ``[t, t + h]`` is beyond a limit: the guard's verdict."""
        v = self.values
        self._end_state = (v[self._s_q], v[self._s_qd], v[self._s_vel])
        self._check_state(t + h, h)

    def _step_general(self, t, h, tau):
        """A step through :meth:`apply_inputs` and :meth:`_outputs`: the first step, the first
        after a restore or a change of step size, and every step on the float laws."""
        self.rates.leave_kernel()
        m = self.model
        mid = self._mid
        if mid is None or mid[0] != 0.5 * m.substep:  # another step size, or restored: recompute
            v = self.values
            q = [v[i] for i in self._i_q]
            qd = [v[i] for i in self._i_qd]
            hh = 0.5 * m.substep
            mid = (hh, m.step_kernel.contact_load(q, qd, hh, self.breathing.at(t + hh)))
        # the torques and the first internal step's contact load, before the restart
        self.apply_inputs(t, h, mid[1], tau)
        self._outputs(h, self.solver.advance(t, h))
        v = self.values
        v[self._s_rates] = self.rates.record(t + h, v[self._s_q], v[self._s_qd], v[self._s_ta],
                                             v[self._s_vel], self._omega)
        if self._end_state is not None:     # the step kernel found a limit breached
            self._check_state(t + h, h)

    def _check_state(self, t, h):
        try:
            self.guard.state(*self._end_state, t, h)
        except Reflex as exc:
            raise BlockError(f"{self.model_name}: {exc}") from None
        self.values[self._i_lim[2]] = self.guard.time_beyond

    def get_internal_state(self):
        s = super().get_internal_state()
        return None if s is None else (s, self.guard.get_state(), self.rates.get_state(),
                                       tuple(self._omega), self.model.step_kernel.law_state(),
                                       tuple(self._com_velocity))

    def set_internal_state(self, state):
        self._carried = False   # the kernel's carried inputs are read again from the restored state
        if state is None:
            return
        super().set_internal_state(state[0])
        self.guard.set_state(state[1])
        self.rates.set_state(state[2])
        self._omega = tuple(state[3])
        self.model.step_kernel.set_law_state(*state[4])
        self._com_velocity = tuple(state[5])
        self._mid = None  # the outputs' kinematics are recomputed from the restored values
