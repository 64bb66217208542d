"""Plant blocks: :class:`ProbePlant` (3-DOF probe body) and :class:`PandaPlant` (7-DOF Panda).

Ports follow docs/interfaces.md. Both blocks build their Exudyn system and initialise its solver
once (``initialize``); every communication step applies the held inputs, integrates
``plant.substeps`` internal implicit steps with ``SolveSteps`` and writes the outputs. Every output
depends on the state only (``depends_on=()``): no direct feedthrough.

The contact outputs (``contact.*``, ``tissue.local_stiffness``) are the tissue law of
:mod:`plant.tissue` evaluated at the end-of-step tip state; ``sensor.*`` is the F/T sensor model of
:mod:`plant.sensor` applied to the true wrench at the sensor (the probe tip for the probe variant,
the flange for the Panda). The Panda plant computes all of them, with its limit utilisations and
the next step's contact load, in one compiled call per step (:mod:`plant.step_kernel`; where its
results land, :mod:`plant.kernel_layout`). The blocks' variables are declared in :mod:`plant.ports`,
the tissue's parameters here, beside the tissue's set-up.

State (``get_state``/``set_state``): the Exudyn system state (``GetSystemState``: coordinates and
velocities; the start-of-step acceleration is recomputed from them at every step, see
:mod:`plant.solver`) and the sensor's random stream, offsets and filter, beside the port values
(which hold the inputs, so the held commands/torques are restored too); the sensor's state holds
its delay line.

The Panda plant enforces the robot's limits (:mod:`plant.limits`, ``limits.mode``): in ``reflex``
mode a breach fails the step with a BlockError in the master's safety form; ``saturate`` clips the
torques. Its ``limits.*`` outputs report the per-joint utilisation.

Bad parameters raise :class:`~cosim.block.BlockError` from ``initialize`` (the FMU shell turns it
into a failed fmi2ExitInitializationMode / first fmi2DoStep), a NaN or infinite input raises it from
``set_real`` or ``step``; each message names the variable and the value.
"""
from __future__ import annotations

import math
import operator

from cosim.block import Block, BlockError, Variable, real_vector

from plant.contact_laws import DEFAULT_LAW, LAW_PARAMETERS, LAWS, load_law
from plant.kernel_layout import (KERNEL_ENERGIES, KERNEL_JOINT_ANGLES, KERNEL_QD_UTILISATION,
                                 KERNEL_READ_BACK, KERNEL_SENSOR_READING, KERNEL_TIP_VELOCITY,
                                 KERNEL_VALUES, READ_BACK_BREACH, READ_BACK_CONTACT_LOAD,
                                 READ_BACK_FLANGE_OMEGA, READ_BACK_SENSOR_OFFSET, TORQUE_ACTED,
                                 TORQUE_APPLIED,
                                 TORQUE_JOINT_TOTAL, TORQUE_UTILISATION)
from plant.limits import MODES, LimitGuard, Reflex, RobotRates
from plant.ports import panda_variables, probe_variables, sensor_parameters, span
from plant.ports import parameter as _parameter
from plant.tissue import (ENVIRONMENTS, TissueParams, contact, contact_energies, contact_powers,
                          load_geometry, port_energy, stored_energy)
from plant.sensor import SETTINGS as SENSOR_SETTINGS, FTSensor, resolve as resolve_sensor
from plant.sensor import parameter_sources as sensor_sources
from plant.step_kernel import torque_law
from plant.solver import IncrementalSolver

__all__ = ["ProbePlant", "PandaPlant"]


def _tissue_parameters(env: str, surface_height: float, substeps: int) -> list[Variable]:
    d = TissueParams()
    return [
        _parameter("tissue.environment", env, "", "tissue environment: none | flat | force_field | "
           "irregular | abdomen | module:function (a user geometry, see plant.tissue.load_geometry; "
           "unknown to the controller)", "String"),
        _parameter("tissue.law", DEFAULT_LAW, "", f"contact law of the tissue: {' | '.join(LAWS)} | "
           "module:name (a plant.contact_laws.ContactLaw of one's own); force_field has its own law",
           "String"),
        _parameter("tissue.stiffness", d.stiffness, "N/m^n", "stiffness k of the contact law (k0 of the "
           "abdomen): " + "; ".join(f"{law.name} {law.formula}" for law in LAWS.values())),
        *[_parameter(f"tissue.{q.name}", q.default, q.unit, q.description) for q in LAW_PARAMETERS],
        _parameter("tissue.friction", d.friction, "1", "Coulomb friction coefficient (regularised), 0 = off"),
        _parameter("tissue.surface_height", surface_height, "m", "flat: height z of the tissue plane (W)"),
        _parameter("tissue.field_gain", d.field_gain, "N/m2", "force_field: K_e of F = K_e (R_0 - r)^2 e_r"),
        _parameter("tissue.field_radius", d.field_radius, "m", "force_field: radius R_0 of the field's support"),
        *real_vector("tissue.field_center", 2, "parameter", "m", "force_field: centre (x, y) in W",
                     d.field_center),
        *real_vector("tissue.object_axes", 2, "parameter", "m",
                     "irregular: superellipse semi-axes (a along x, b along y)", d.object_axes),
        _parameter("tissue.object_exponent", d.object_exponent, "1", "irregular: superellipse exponent m"),
        *real_vector("tissue.object_center", 2, "parameter", "m", "irregular: centre (x, y) in W",
                     d.object_center),
        *real_vector("tissue.abdomen_center", 3, "parameter", "m",
                     "abdomen: a point of the cylinder axis (along y), W", d.abdomen_center),
        _parameter("tissue.abdomen_radius", d.abdomen_radius, "m", "abdomen: cylinder radius"),
        _parameter("tissue.stiffness_variation", d.stiffness_variation, "1",
           "abdomen: amplitude a of k(x) = k0 (1 + a sin(2 pi (x - x_c) / L))"),
        _parameter("tissue.stiffness_wavelength", d.stiffness_wavelength, "m", "abdomen: wavelength L of k(x)"),
        *sensor_parameters(),
        _parameter("plant.substeps", substeps, "", "internal Exudyn steps per communication step", "Integer"),
    ]


class _PlantBlock(Block):
    """Shared parameter checks, tissue/sensor set-up, stepping and state of both plants."""

    def _init_indices(self):
        vr = self.vr
        self._i_pos = self.vrs("probe.position[*]")
        self._i_vel = self.vrs("probe.velocity[*]")
        self._i_cf = self.vrs("contact.force[*]")
        self._i_fn = vr["contact.force_normal"]
        self._i_n = self.vrs("contact.normal[*]")
        self._i_pen = vr["contact.penetration"]
        self._i_sf = self.vrs("sensor.force[*]")
        self._i_st = self.vrs("sensor.torque[*]")
        self._i_k = vr["tissue.local_stiffness"]
        self._i_pe = vr["contact.port_energy"]
        self._i_se = vr["contact.stored_energy"]
        self._i_in = [i for i, v in enumerate(self.variables) if v.causality == "input"]
        self._get_in = operator.itemgetter(*self._i_in)
        # the vectors' elements are declared one after another (real_vector): written as slices
        self._s_pos, self._s_vel, self._s_cf, self._s_n = (
            span(i) for i in (self._i_pos, self._i_vel, self._i_cf, self._i_n))
        self._s_sensor = span(self._i_sf + self._i_st)
        # the energies' outputs, in the order of plant.ports.energy_outputs
        self._s_energies = span([vr[n] for n in ("energy.kinetic", "contact.friction_energy",
                                                 "contact.damping_energy", "contact.field_work",
                                                 "contact.friction_power", "contact.damping_power",
                                                 "contact.field_power")])
        e = self._s_energies.start
        # what the energies' trapezoids need of the last outputs: tip velocity, force, port energy,
        # the contact's three powers and three energies
        self._get_previous = operator.itemgetter(*self._i_vel, *self._i_cf, self._i_pe,
                                                 *range(e + 4, e + 7), *range(e + 1, e + 4))

    @classmethod
    def parameter_sources(cls, parameters):
        """The F/T sensor's values as it runs and where each comes from (its class's datasheet or
        the scenario, :func:`plant.sensor.parameter_sources`)."""
        return sensor_sources(parameters)

    # -- parameter checking ------------------------------------------------------------------
    def _bad(self, name, value, why):
        raise BlockError(f"{self.model_name}: parameter {name!r} {why}, got {value!r}")

    def _real(self, name, lo=None, strict=False, hi=None):
        x = self.param(name)
        if not isinstance(x, (int, float)) or not math.isfinite(x):
            self._bad(name, x, "must be a finite number")
        if lo is not None and (x <= lo if strict else x < lo):
            self._bad(name, x, f"must be {'>' if strict else '>='} {lo}")
        if hi is not None and x >= hi:
            self._bad(name, x, f"must be < {hi}")
        return float(x)

    def _vec(self, base, n):
        out = []
        for i in range(1, n + 1):
            out.append(self._real(f"{base}[{i}]"))
        return tuple(out)

    def _tissue(self) -> TissueParams:
        env = self.param("tissue.environment")
        user_geometry = None
        if ":" in env:
            try:
                user_geometry = load_geometry(env)
            except (ImportError, AttributeError, ValueError) as exc:
                self._bad("tissue.environment", env, f"cannot load the user geometry ({exc})")
        elif env not in ENVIRONMENTS:
            self._bad("tissue.environment", env,
                      f"must be one of {', '.join(ENVIRONMENTS)} or 'module:function'")
        law = self._contact_law(env)
        stiffness = self._real("tissue.stiffness", 0.0)
        values = {q.name: self._real(f"tissue.{q.name}", q.minimum, strict=q.strict)
                  for q in (*LAW_PARAMETERS, *law.parameters)}
        tp = TissueParams(
            environment=env,
            user_geometry=user_geometry,
            law=self.param("tissue.law"),
            stiffness=stiffness,
            law_parameters=tuple(values[q.name] for q in law.parameters),
            friction=self._real("tissue.friction", 0.0),
            surface_height=self._real("tissue.surface_height"),
            field_gain=self._real("tissue.field_gain", 0.0),
            field_radius=self._real("tissue.field_radius", 0.0, strict=True),
            field_center=self._vec("tissue.field_center", 2),
            object_axes=self._vec("tissue.object_axes", 2),
            object_exponent=self._real("tissue.object_exponent", 0.0, strict=True),
            object_center=self._vec("tissue.object_center", 2),
            abdomen_center=self._vec("tissue.abdomen_center", 3),
            abdomen_radius=self._real("tissue.abdomen_radius", 0.0, strict=True),
            stiffness_variation=self._real("tissue.stiffness_variation", 0.0, hi=1.0),
            stiffness_wavelength=self._real("tissue.stiffness_wavelength", 0.0, strict=True),
        )
        for i in (1, 2):
            if tp.object_axes[i - 1] <= 0.0:
                self._bad(f"tissue.object_axes[{i}]", tp.object_axes[i - 1], "must be > 0")
        return tp

    def _contact_law(self, env: str):
        """The contact law ``tissue.law`` names (plant.contact_laws), its parameters declared here."""
        name = self.param("tissue.law")
        try:
            law = load_law(name)
        except ValueError as exc:
            self._bad("tissue.law", name, f"is not a contact law ({exc})")
        if env == "force_field" and name != DEFAULT_LAW:
            self._bad("tissue.law", name, "does not apply: the force_field environment has its own law "
                      "(K_e (R_0 - r)^2)")
        undeclared = [q.name for q in law.parameters if f"tissue.{q.name}" not in self.vr]
        if undeclared:
            self._bad("tissue.law", name, f"uses parameters the plant does not declare "
                      f"({', '.join(f'tissue.{q}' for q in undeclared)}); it may use "
                      f"{', '.join(f'tissue.{q.name}' for q in LAW_PARAMETERS)}")
        return law

    def _common_setup(self):
        self.tissue = self._tissue()
        seed = self.param("sensor.seed")
        if not isinstance(seed, int) or seed < 0:
            self._bad("sensor.seed", seed, "must be an integer >= 0")
        try:
            settings, _ = resolve_sensor({k: self.param(k) for k in ("sensor.model", *SENSOR_SETTINGS)})
        except ValueError as exc:
            raise BlockError(f"{self.model_name}: {exc}") from None
        self.sensor = FTSensor.from_settings(settings, seed)
        n = self.param("plant.substeps")
        if not isinstance(n, int) or n < 1:
            self._bad("plant.substeps", n, "must be an integer >= 1")
        self.substeps = n

    def _check_inputs(self):
        v = self.values
        s = sum(self._get_in(v)) if len(self._i_in) > 1 else v[self._i_in[0]]
        if s - s == 0.0:   # every input finite (a NaN or an infinity makes the sum NaN or inf)
            return
        for i in self._i_in:
            x = v[i]
            if not math.isfinite(x):
                raise BlockError(f"{self.model_name}: input {self.variables[i].name!r} "
                                 f"must be finite, got {x!r}")

    # -- state -------------------------------------------------------------------------------
    def get_internal_state(self):
        if not self.initialized:
            return None
        return (self.solver.get_state(), self.sensor.get_state())

    def set_internal_state(self, state):
        if state is None:
            return
        sys_state, sensor_state = state
        self.solver.set_state(sys_state)
        self.sensor.set_state(sensor_state)


class ProbePlant(_PlantBlock):
    """Rigid probe body (3 translational DOF) servoed to commanded position/velocity, on tissue."""

    model_name = "PlantProbe"
    description = ("Robot-tissue plant, probe variant: a 3-DOF rigid probe body (Exudyn mass point) "
                   "servoed to the commanded pose, tissue with its contact law (tissue.law), 6-axis F/T "
                   "sensor model")

    def __init__(self):
        super().__init__([
            *_tissue_parameters("flat", -0.01, 2),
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
        sensor sits at the tip: it measures the contact force and no torque)."""
        v = self.values
        f, fn, nrm, pen, k = contact(p, vel, self.tissue)
        previous = self._get_previous(v)
        v[self._i_pe] = port_energy(previous, vel, f, h)
        v[self._i_se] = stored_energy(pen, k, self.tissue)
        powers = contact_powers(p, vel, f, fn, nrm, pen, k, self.tissue)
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

        self._common_setup()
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
        self.model = ProbeModel(self.tissue, mass, ks, ds, p0, v0, g)
        self.apply_inputs()  # before the solver computes initial accelerations
        self.solver = IncrementalSolver(self.model.mbs, self.substeps, newton="jacobian")
        self.write_outputs(0.0)
        # exact tracking: [the command followed, the time it arrived]; starts at the start pose
        self._exact = [None, t0] if tracking == "exact" else None

    def step(self, t, h):
        self._check_inputs()
        if self._exact is not None:
            self._exact_step(t, h)
            return
        self.apply_inputs()
        self.solver.advance(t, h)
        self.write_outputs(h)

    def get_internal_state(self):
        s = super().get_internal_state()
        return None if s is None else (s, None if self._exact is None else list(self._exact))

    def set_internal_state(self, state):
        if state is None:
            return
        super().set_internal_state(state[0])
        if state[1] is not None:
            self._exact = list(state[1])


class PandaPlant(_PlantBlock):
    """7-DOF Franka Panda kinematic tree with probe, flange F/T sensor and tissue (torque input)."""

    model_name = "PlantPanda"
    description = ("Robot-tissue plant, Panda variant: Exudyn kinematic tree of the 7-DOF Franka "
                   "Panda (gravity on) driven by joint torques, probe at the flange, flange F/T "
                   "sensor, tissue with its contact law (tissue.law) on a curved abdomen")

    def __init__(self):
        super().__init__([
            *_tissue_parameters("abdomen", 0.15, 1),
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

        self._common_setup()
        q0 = self._vec("robot.q_start", 7)
        length = self._real("probe.length", 0.0)
        mode = self.param("limits.mode")
        if mode not in MODES:
            self._bad("limits.mode", mode, f"must be one of {', '.join(MODES)}")
        self.guard = LimitGuard(mode, torque_law(mode == "saturate"))
        self._check_inputs()
        self.model = PandaModel(self.tissue, q0, length, sensor=self.sensor.config)
        # the kernel's outputs from probe.position to robot.qd and the utilisations written
        # straight into values; what the next step starts from (the port energy's previous
        # outputs, the sensor's offsets and channels) carried in the kernel when compiled
        self._kernel_full, self._kernel_carried = self.model.step_kernel.writers(
            [(self._s_values.start, KERNEL_VALUES.start, KERNEL_VALUES.stop),
             (self._s_qu.start, KERNEL_QD_UTILISATION.start, KERNEL_QD_UTILISATION.stop),
             (self._s_energies.start, KERNEL_ENERGIES.start, KERNEL_ENERGIES.stop)])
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
        self.rates = RobotRates()
        self.rates.start(t0, v[self._s_qd], v[self._s_ta], v[self._s_vel], self._omega)
        v[self._s_rates] = self.rates.utilisations(v[self._s_q], (0.0,) * 7, (0.0,) * 7, (0.0,) * 7,
                                                   (v[self._s_vel], *[(0.0,) * 3] * 2, self._omega,
                                                    *[(0.0,) * 3] * 2))
        self.model.hold_contact_torque(self._mid[1])  # before the solver's initial accelerations
        self.solver = IncrementalSolver(self.model.mbs, self.substeps, pre_step=self.model.pre_step)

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
        if self._carried:
            y = self._kernel_carried(v, KERNEL_READ_BACK.start, KERNEL_READ_BACK.stop, st[0], st[1], hh, h,
                                     *sensor.step_noise(h))
        else:    # the first step, or after a restore: everything from values and the sensor
            y = self._kernel_full(v, KERNEL_READ_BACK.start, KERNEL_READ_BACK.stop, st[0], st[1], hh, h,
                                  *sensor.step_noise(h), self._get_previous(v), sensor.offset,
                                  sensor.out)
            self._carried = self._kernel_carried is not None
        self._mid = (hh, y[READ_BACK_CONTACT_LOAD])
        self._omega = y[READ_BACK_FLANGE_OMEGA]
        sensor.commit(y[READ_BACK_SENSOR_OFFSET], v[self._s_sensor])
        if sensor.publishes:     # the kernel wrote the filter's output: bias, quantise, delay it
            v[self._s_sensor] = sensor.publish(sensor.out)
        self._end_state = (v[self._s_q], v[self._s_qd], v[self._s_vel]) if y[READ_BACK_BREACH] else None

    def step(self, t, h):
        v = self.values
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
        ref, period = rates.torque_reference(t + h), rates.period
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
        st = self.solver.advance(t, h)
        sensor = self.sensor
        y = self._kernel_carried(v, KERNEL_READ_BACK.start, KERNEL_READ_BACK.stop, st[0], st[1], hh, h,
                                 *sensor.step_noise(h))
        self._mid = (hh, y[READ_BACK_CONTACT_LOAD])
        self._omega = omega = y[READ_BACK_FLANGE_OMEGA]
        sensor.commit(y[READ_BACK_SENSOR_OFFSET], v[self._s_sensor])
        if sensor.publishes:
            v[self._s_sensor] = sensor.publish(sensor.out)
        v[self._s_rates] = rates.record(t + h, v[self._s_q], v[self._s_qd], applied, v[self._s_vel], omega)
        if y[READ_BACK_BREACH]:     # the step kernel found a limit breached
            self._end_state = (v[self._s_q], v[self._s_qd], v[self._s_vel])
            self._check_state(t + h, h)
        else:
            self._end_state = None

    def _step_general(self, t, h, tau):
        """A step through :meth:`apply_inputs` and :meth:`_outputs`: the first step, the first
        after a restore or a change of step size, and every step on the float laws."""
        m = self.model
        mid = self._mid
        if mid is None or mid[0] != 0.5 * m.substep:  # another step size, or restored: recompute
            v = self.values
            q = [v[i] for i in self._i_q]
            qd = [v[i] for i in self._i_qd]
            mid = (0.5 * m.substep, m.step_kernel.contact_load(q, qd, 0.5 * m.substep))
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
                                       tuple(self._omega))

    def set_internal_state(self, state):
        self._carried = False   # the kernel's carried inputs are read again from the restored state
        if state is None:
            return
        super().set_internal_state(state[0])
        self.guard.set_state(state[1])
        self.rates.set_state(state[2])
        self._omega = tuple(state[3])
        self._mid = None  # the outputs' kinematics are recomputed from the restored values
