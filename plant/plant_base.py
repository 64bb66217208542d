"""What both plant blocks share (:mod:`plant.block`): the tissue's and the sensor's parameters,
their strict reading and set-up (the tissue, its contact law, the breathing surface, the F/T
sensor), the value indices every plant writes and the state both keep.
"""
from __future__ import annotations

import math
import operator

from cosim.block import Block, BlockError, Variable, real_vector

from plant.breathing import Breathing
from plant.contact_laws import DEFAULT_LAW, LAW_PARAMETERS, LAWS, load_law
from plant.ports import parameter as _parameter
from plant.ports import sensor_parameters, span
from plant.sensor import SETTINGS as SENSOR_SETTINGS, FTSensor, resolve as resolve_sensor
from plant.sensor import parameter_sources as sensor_sources
from plant.tissue import ENVIRONMENTS, TissueParams, load_geometry

__all__ = ["PlantBlock", "tissue_parameters"]


def tissue_parameters(env: str, surface_height: float, substeps: int) -> list[Variable]:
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
        *[_parameter(f"tissue.{q.name}", q.default, q.unit,
                     q.description + (f"; default: {q.source}" if q.source else ""))
          for q in LAW_PARAMETERS],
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
        _parameter("tissue.breathing_amplitude", d.breathing_amplitude, "m", "respiration: the surface's "
           "excursion along its outward normal, peak to peak (plant.breathing; 0 = a still patient; "
           "not for force_field)"),
        _parameter("tissue.breathing_rate", d.breathing_rate, "Hz", "respiration: breaths per second"),
        _parameter("tissue.breathing_rate_jitter", d.breathing_rate_jitter, "1", "respiration: "
           "breath-to-breath relative standard deviation of the rate"),
        _parameter("tissue.breathing_amplitude_jitter", d.breathing_amplitude_jitter, "1", "respiration: "
           "breath-to-breath relative standard deviation of the amplitude"),
        _parameter("tissue.breathing_seed", d.breathing_seed, "", "seed of the breathing jitter's "
           "random stream", "Integer"),
        *sensor_parameters(),
        _parameter("plant.substeps", substeps, "", "internal Exudyn steps per communication step", "Integer"),
    ]


class PlantBlock(Block):
    """Shared parameter checks, tissue/sensor set-up, stepping and state of both plants."""

    @classmethod
    def parameter_sources(cls, parameters):
        """The F/T sensor's values as it runs and where each comes from (its class's datasheet or
        the scenario, :func:`plant.sensor.parameter_sources`)."""
        return sensor_sources(parameters)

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
                                                 "contact.breathing_work",
                                                 "contact.friction_power", "contact.damping_power",
                                                 "contact.field_power", "contact.breathing_power")])
        e = self._s_energies.start
        # what the energies' trapezoids need of the last outputs: tip velocity, force, port energy,
        # the contact's four powers and four energies
        self._get_previous = operator.itemgetter(*self._i_vel, *self._i_cf, self._i_pe,
                                                 *range(e + 5, e + 9), *range(e + 1, e + 5))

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
            breathing_amplitude=self._real("tissue.breathing_amplitude", 0.0),
            breathing_rate=self._real("tissue.breathing_rate", 0.0),
            breathing_rate_jitter=self._real("tissue.breathing_rate_jitter", 0.0, hi=0.5),
            breathing_amplitude_jitter=self._real("tissue.breathing_amplitude_jitter", 0.0, hi=0.5),
            breathing_seed=self._seed("tissue.breathing_seed"),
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

    def _seed(self, name: str) -> int:
        seed = self.param(name)
        if not isinstance(seed, int) or seed < 0:
            self._bad(name, seed, "must be an integer >= 0")
        return seed

    def _common_setup(self, t0: float):
        self.tissue = tp = self._tissue()
        seed = self._seed("sensor.seed")
        self.breathing = Breathing(tp.breathing_amplitude if tp.breathes else 0.0, tp.breathing_rate,
                                   tp.breathing_rate_jitter, tp.breathing_amplitude_jitter,
                                   tp.breathing_seed, t0)
        self._t_end = float(t0)   # the end of the last step (s): where the surface is read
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
        return (self.solver.get_state(), self.sensor.get_state(), self._t_end)

    def set_internal_state(self, state):
        if state is None:
            return
        sys_state, sensor_state, self._t_end = state
        self.solver.set_state(sys_state)
        self.sensor.set_state(sensor_state)
