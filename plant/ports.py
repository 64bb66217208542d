"""The plant blocks' FMI variables (docs/interfaces.md), in their declared order.

Each block declares the tissue's and the sensor's parameters first (``tissue_parameters`` of
:mod:`plant.plant_base`, beside the tissue's set-up), then what :func:`probe_variables` or
:func:`panda_variables` lists. The order is the FMU's value references: the Panda's step kernel
writes its outputs from ``probe.position`` to ``robot.qd`` as one slice of the block's values, so
those stay one run in this order.
"""
from __future__ import annotations

from cosim.block import BlockError, Variable, real_vector

__all__ = ["energy_outputs", "rate_outputs", "parameter", "common_outputs", "probe_variables", "panda_variables",
           "sensor_parameters", "span"]


def parameter(name, start, unit, desc, type_="Real") -> Variable:
    """A parameter variable (``type_``: Real, Integer, Boolean or String)."""
    return Variable(name, "parameter", type_, start, unit, desc)


def sensor_parameters() -> list[Variable]:
    """The F/T sensor's parameters (:mod:`plant.sensor`): its class and the values that override
    the class's; a Real left at NaN (``sensor.delay`` at -1) takes the class's value."""
    from plant.sensor import MODELS, UNSET as unset

    cls = "NaN: sensor.model's"
    return [
        parameter("sensor.model", "custom", "", "F/T sensor class whose values fill every sensor.* "
                  f"value left unset: {' | '.join(f'{m.name} ({m.description})' for m in MODELS.values())} "
                  "(docs/design.md, The F/T sensor and Franka's estimate)", "String"),
        parameter("sensor.noise_std", unset, "N", f"white noise standard deviation of the force channels ({cls})"),
        parameter("sensor.torque_noise_std", unset, "N.m", "white noise standard deviation of the torque "
                  f"channels ({cls}; custom: noise_std's number)"),
        parameter("sensor.drift_rate", unset, "N/s0.5", "zero-offset random walk intensity (N/sqrt(s); "
                  f"N.m/sqrt(s) for torque) ({cls})"),
        parameter("sensor.cutoff", unset, "Hz", f"first-order low-pass cut-off, 0 = off ({cls})"),
        *real_vector("sensor.force_bias", 3, "parameter", "N", f"constant bias of the measured force, W ({cls})",
                     unset),
        *real_vector("sensor.torque_bias", 3, "parameter", "N.m", "constant bias of the measured torque, W "
                     f"({cls})", unset),
        parameter("sensor.force_resolution", unset, "N", "quantisation step of the measured force, 0 = none "
                  f"({cls})"),
        parameter("sensor.torque_resolution", unset, "N.m", "quantisation step of the measured torque, 0 = "
                  f"none ({cls})"),
        parameter("sensor.delay", -1, "", "delay of the measurement in plant steps (-1: sensor.model's)",
                  "Integer"),
        parameter("sensor.seed", 0, "", "seed of the sensor's random stream", "Integer"),
    ]


def common_outputs(sensor_where: str) -> list[Variable]:
    """The outputs both plants have: tip state, contact, the F/T sensor at ``sensor_where``, the
    tissue's local stiffness and the port's energies."""
    return [
        *real_vector("probe.position", 3, "output", "m", "probe tip position, W"),
        *real_vector("probe.velocity", 3, "output", "m/s", "probe tip velocity, W"),
        *real_vector("contact.force", 3, "output", "N", "true force of the tissue on the probe, W"),
        Variable("contact.force_normal", "output", "Real", 0.0, "N",
                 "true contact force along the outward surface normal", ()),
        *real_vector("contact.normal", 3, "output", "1", "outward unit surface normal at the tip, W"),
        Variable("contact.penetration", "output", "Real", 0.0, "m",
                 "penetration depth of the tip into the tissue (0 out of contact)", ()),
        *real_vector("sensor.force", 3, "output", "N",
                     f"measured force of the tissue on the probe ({sensor_where}; noise, drift, "
                     "low-pass, bias, resolution, delay: plant.sensor), W"),
        *real_vector("sensor.torque", 3, "output", "N.m",
                     f"measured torque about the sensor point ({sensor_where}), W"),
        Variable("tissue.local_stiffness", "output", "Real", 0.0, "N/m^n",
                 "tissue stiffness at the tip (K_e for the force field)", ()),
        Variable("contact.port_energy", "output", "Real", 0.0, "J",
                 "true port energy int xi_dot . F_e dt from t0 (trapezoid over the plant's steps): "
                 "energy the tissue has delivered to the probe; its negative is the energy the "
                 "probe has delivered to the tissue", ()),
        Variable("contact.stored_energy", "output", "Real", 0.0, "J",
                 "elastic energy of the tissue at the current penetration (plant.tissue.stored_energy)",
                 ()),
    ]


def energy_outputs() -> list[Variable]:
    """The energies of the robot's motion and of the contact's three terms, and the powers the
    trapezoids of the next step start from (docs/design.md, Passivity with storage), in the order
    the Panda's step kernel writes them (:data:`plant.step_kernel.LAYOUT`, ``energies``)."""
    out = dict(causality="output", type="Real", start=0.0, depends_on=())
    return [
        Variable("energy.kinetic", unit="J", description="kinetic energy of robot and probe", **out),
        Variable("contact.friction_energy", unit="J", description="energy friction has dissipated "
                 "on the skin (trapezoid of -F_t . v over the plant's steps)", **out),
        Variable("contact.damping_energy", unit="J", description="energy the tissue's damping has "
                 "dissipated (trapezoid of (F_n - F_el) d_dot)", **out),
        Variable("contact.field_work", unit="J", description="elastic energy the tissue gained along "
                 "the tip's path beyond the elastic work along the normal (a stiffness varying along "
                 "the surface, a force that is no gradient; plant.tissue.contact_powers)", **out),
        Variable("contact.breathing_work", unit="J", description="energy the breathing surface has "
                 "given the contact (trapezoid of F_n s_dot; 0 for a still patient)", **out),
        Variable("contact.friction_power", unit="W", description="-F_t . v at the step's end", **out),
        Variable("contact.damping_power", unit="W", description="(F_n - F_el) d_dot at the step's end",
                 **out),
        Variable("contact.field_power", unit="W", description="dE/dt - F_el (-v . n) at the step's "
                 "end", **out),
        Variable("contact.breathing_power", unit="W", description="F_n s_dot at the step's end",
                 **out),
    ]


def probe_variables() -> list[Variable]:
    """The probe plant's variables after the tissue's: the probe body and its servo, the commands
    and push it takes, the common outputs."""
    return [
        parameter("probe.mass", 0.5, "kg", "mass of the probe body"),
        parameter("servo.stiffness", 1.0e4, "N/m", "servo spring to the commanded position (0 = off)"),
        parameter("servo.damping", 150.0, "N.s/m", "servo damper to the commanded velocity (0 = off)"),
        parameter("probe.gravity", 0.0, "m/s2", "gravity acting on the probe along -z (W); 0: the "
                  "servo carries the probe"),
        parameter("probe.tracking", "servo", "", "servo (the probe body follows the commands "
                  "through the servo spring-damper) | exact (ideal tracking: the tip is where the planner "
                  "puts it, p = p_cmd + (t - t_cmd) v_cmd with t_cmd the time the command arrived, "
                  "v = v_cmd; the body's dynamics are bypassed)", "String"),
        *real_vector("probe.position_start", 3, "parameter", "m", "initial probe position, W"),
        *real_vector("probe.velocity_start", 3, "parameter", "m/s", "initial probe velocity, W"),
        *real_vector("probe.position_cmd", 3, "input", "m", "commanded probe position, W"),
        *real_vector("probe.velocity_cmd", 3, "input", "m/s", "commanded probe velocity, W"),
        *real_vector("probe.force_cmd", 3, "input", "N", "external push on the probe, W"),
        *common_outputs("at the probe tip"),
        *energy_outputs(),
    ]


def panda_variables() -> list[Variable]:
    """The Panda plant's variables after the tissue's: start pose and probe, the joint torques it
    takes, the common outputs, the joint state, the robot's limits and their utilisations."""
    # plant.robot loads Exudyn's robotics models: imported when a Panda plant is made
    from plant.robot import DEFAULT_PROBE, DEFAULT_PROBE_LENGTH, DEFAULT_Q_START

    return [
        *real_vector("robot.q_start", 7, "parameter", "rad",
                     "initial joint angles (default: tip at W (0.45, 0.05, 0.30), probe down)",
                     DEFAULT_Q_START),
        parameter("probe.length", DEFAULT_PROBE_LENGTH, "m", "flange to probe tip along the flange z axis"),
        parameter("probe.mass", DEFAULT_PROBE[0], "kg", "mass of the probe and its holder, rigid on the "
                  "flange (the F/T sensor between them measures its weight and inertia); 0 = none"),
        parameter("probe.com", DEFAULT_PROBE[1], "m", "the probe's centre of mass along the flange z axis"),
        *real_vector("probe.inertia", 3, "parameter", "kg.m2", "the probe's inertia about its centre, "
                     "diagonal in the flange's axes", DEFAULT_PROBE[2]),
        parameter("plant.integrator", "rk4", "", "Exudyn's integrator of the arm: rk4 (explicit "
                  "Runge-Kutta, RK44) | trapezoidal (implicit, with the per-step restart; "
                  "plant.solver)", "String"),
        *real_vector("robot.tau", 7, "input", "N.m", "joint torques (about the joint axes)"),
        *common_outputs("at the flange"),
        *real_vector("robot.q", 7, "output", "rad", "joint angles"),
        *real_vector("robot.qd", 7, "output", "rad/s", "joint rates"),
        # -- the robot's limits (plant.limits)
        parameter("limits.mode", "reflex", "", "joint/Cartesian limits of robots.panda.LIMITS: "
                  "reflex (a breach stops the arm and fails the run) | saturate (torque and torque rate "
                  "clipped, state breaches counted)", "String"),
        *real_vector("robot.tau_applied", 7, "output", "N.m",
                     "joint torques applied over the last step (commanded, clipped in saturate mode)"),
        *real_vector("limits.tau_utilisation", 7, "output", "1",
                     "|tau_j| / tau_max_j of the commanded torque of the last step"),
        *real_vector("limits.qd_utilisation", 7, "output", "1", "|qd_j| / qd_max_j"),
        Variable("limits.saturated", "output", "Real", 0.0, "1",
                 "1 if a torque or torque-rate clip acted on the last step (saturate mode)", ()),
        Variable("limits.time_saturated", "output", "Real", 0.0, "s",
                 "time with a torque or torque-rate clip acting (saturate mode)", ()),
        Variable("limits.time_beyond", "output", "Real", 0.0, "s",
                 "time with the joint position, velocity or tip speed beyond its limit "
                 "(saturate mode)", ()),
        *energy_outputs(),
        *rate_outputs(),
        *real_vector("probe.axis", 3, "output", "1", "the probe's axis from flange to tip (unit, W): "
                     "its tilt from the skin is the angle to the inward normal"),
    ]


def rate_outputs() -> list[Variable]:
    """The utilisation of every limit the Panda publishes, measured on the robot's cycle
    (:class:`plant.limits.RobotRates`), in the order it returns them."""
    out = dict(causality="output", type="Real", start=0.0, depends_on=())
    vs = [*real_vector("limits.q_utilisation", 7, "output", "1", "|q_j - middle_j| / half range_j "
                       "(1 at either end of the joint's range)"),
          *real_vector("limits.qdd_utilisation", 7, "output", "1", "|qdd_j| / qdd_max_j over the "
                       "robot's cycle"),
          *real_vector("limits.qddd_utilisation", 7, "output", "1", "|jerk_j| / jerk_max_j over the "
                       "robot's cycle"),
          *real_vector("limits.tau_rate_utilisation", 7, "output", "1", "|tau_j(t) - tau_j(t - T)| / "
                       "(T tau_rate_max_j), T the robot's cycle: the rate its interface checks")]
    for name, what in (("cartesian_velocity", "tip speed"), ("cartesian_acceleration", "tip acceleration"),
                       ("cartesian_jerk", "tip jerk"), ("rotation_velocity", "flange angular speed"),
                       ("rotation_acceleration", "flange angular acceleration"),
                       ("rotation_jerk", "flange angular jerk")):
        vs.append(Variable(f"limits.{name}_utilisation", unit="1",
                           description=f"{what} / its Cartesian limit, over the robot's cycle", **out))
    return vs


def span(idx) -> slice:
    """The slice of ``values`` that the consecutive indices ``idx`` cover (a vector's elements are
    declared one after another, :func:`cosim.block.real_vector`, and written as one slice)."""
    if list(idx) != list(range(idx[0], idx[0] + len(idx))):
        raise BlockError(f"not consecutive value references: {idx}")
    return slice(idx[0], idx[0] + len(idx))
