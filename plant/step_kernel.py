"""The Panda plant's per-step work outside the Exudyn solve, compiled into one C call (and the
torque limits of its inputs into another, :func:`torque_law`).

After every communication step the plant needs, from the joint state ``q`` (rad), ``qd`` (rad/s):
the tip and flange kinematics (:mod:`plant.kinematics`), the tissue contact at the tip
(:func:`plant.tissue.contact`, with the tissue's contact law), the F/T sensor's step on the true
wrench at the flange (:func:`plant.sensor.update`), the port and stored energies, the
joint-velocity utilisations, whether a joint or Cartesian limit is breached and, at the coming
step's mid-step prediction ``q + hh qd``, the contact load ``J_tip^T F`` (N m) on the joints. :class:`PandaStepKernel` traces
those laws (written once, on floats or CasADi symbols) into one CasADi function and compiles it as
the controller's laws are compiled (:func:`cosim.codegen.fast_function`), so a step costs one C
call instead of a few hundred Python operations. A user tissue geometry (plain Python) cannot be
traced: the kernel then evaluates the same laws on floats, around the compiled kinematics.

The output vector ``y`` (:data:`LAYOUT`): first the plant's outputs in their value order, from
``probe.position`` to ``robot.qd`` (tip position (m, W), tip velocity (m/s, W), contact force (N,
W), its normal component (N), outward normal (W), penetration (m), the F/T sensor's filtered force
(N) and torque (N m) (its noise, drift and low-pass), local stiffness (N/m^n), port energy and
stored energy (J), ``q``, ``qd``); then ``|qd_j| / qd_max_j``; the mid-step contact load (N m, 7
joints); 1.0 if the state is beyond a limit of the robot's (:func:`plant.limits.state_breached`),
else 0.0; the sensor's offsets after the step; the flange's angular velocity (rad/s, W); the
probe centre's velocity (m/s, W); the sensor's filtered channels again (what the block reads
back); the true wrench at the flange (N, N m, W); the kinetic energy of the arm (J), the
contact's friction, damping and field energies (J) and powers (W)
(:func:`plant.tissue.contact_powers`), in the block's value order; the probe's axis, flange to
tip (unit, W); the sensor's published sample, biased and quantised
(:func:`plant.sensor.biased_quantised`) when the kernel publishes it, else the filtered one; for a
contact law with internal states (:attr:`plant.contact_laws.ContactLaw.states`), last, its state
after the step.

A contact law with states is updated in the kernel from the penetration the last outputs had to
this step's (:func:`plant.tissue.law_state`); the updated state is what the outputs and the coming
step's contact load use, held over that step. The compiled kernel carries the state and the
penetration in its input as it carries the energies' previous outputs; the block reads and sets
them for a save and restore (:meth:`PandaStepKernel.law_state`, :meth:`PandaStepKernel.set_law_state`).
"""
from __future__ import annotations

import dataclasses
import functools
from itertools import accumulate
from pathlib import Path

from cosim.ops import PY, scalar_ops
from plant.contact_laws import LAWS
from plant.limits import (N_UTILISATIONS, QD_MAX, SAMPLE_SIZE, rate_utilisations, split_sample,
                          state_breached, torque_limits)
from plant.breathing import STILL
from plant.sensor import biased_quantised, update as sensor_update
from plant.tissue import (TissueParams, contact, contact_energies, contact_powers, law_state,
                          port_energy, stored_energy)
from robots.panda import (flange_angular_velocity, forward_kinematics, jacobian, kinetic_energy,
                          with_load)

#: a probe of no mass (mass (kg), centre along the flange z (m), inertia diagonal (kg m^2))
MASSLESS_PROBE = (0.0, 0.0, (0.0, 0.0, 0.0))
#: gravity (m/s^2, W)
_GRAVITY = (0.0, 0.0, -9.81)

__all__ = ["PandaStepKernel", "LAYOUT", "LAW_STATE_START", "MASSLESS_PROBE", "NO_TORQUES", "torque_law"]

#: name -> slice of the kernel's output vector
LAYOUT = {"values": slice(0, 37), "tip_contact": slice(0, 14), "velocity": slice(3, 6),
          "sensor": slice(14, 20),
          "stiffness_energy": slice(20, 23), "q": slice(23, 30), "qd": slice(30, 37),
          "qd_utilisation": slice(37, 44), "contact_torque": slice(44, 51),
          "state_breach": slice(51, 52), "sensor_offset": slice(52, 58), "flange_omega": slice(58, 61),
          "probe_com_velocity": slice(61, 64), "sensor_filtered": slice(64, 70),
          "wrench": slice(70, 76), "energies": slice(76, 85), "contact_energies": slice(77, 81),
          "contact_powers": slice(81, 85), "probe_axis": slice(85, 88),
          "sensor_published": slice(88, 94)}

#: the compiled kernel's input, in order: the step's own values first (among them the torques
#: applied over the step, N m, and the time since the robot rates' last sample, s), then what one
#: step hands the next (the energies' previous outputs: tip velocity, contact force, port energy,
#: the contact's three powers and energies; the sensor's offsets and channels; the robot rates'
#: last two samples, :meth:`plant.limits.RobotRates.attach_kernel`), which
#: :meth:`PandaStepKernel.writers` carries, and last the sensor's bias (N, N m), its resolution
#: (N, N m; 0 for none) and the robot's cycle (s), set once
_INPUT = (("q", 7), ("qd", 7), ("surface_mid", 2), ("hh", 1), ("h", 1), ("surface", 2), ("w", 12),
          ("dr", 1), ("ns", 2), ("alpha", 1), ("first", 1), ("tau", 7), ("rates_dt", 1),
          ("previous", 15), ("offset", 6), ("out", 6), ("com_velocity", 3),
          ("rates_last", SAMPLE_SIZE), ("rates_older", SAMPLE_SIZE),
          ("bias", 6), ("resolution", 6), ("rates_period", 1))
#: name -> where it starts in the kernel's input
_INPUT_START = dict(zip((k for k, _ in _INPUT), accumulate((n for _, n in _INPUT), initial=0)))
#: where the contact law's state follows in the output, for a law with states
LAW_STATE_START = LAYOUT["sensor_published"].stop
#: the penetration (m) among the outputs of LAYOUT
_PENETRATION = LAYOUT["tip_contact"].stop - 1
#: (y from, y to, x at): the carry of :meth:`PandaStepKernel.writers`, from the outputs of LAYOUT
_CARRY = ((LAYOUT["velocity"].start, LAYOUT["velocity"].stop, _INPUT_START["previous"]),
          (LAYOUT["velocity"].stop, LAYOUT["velocity"].stop + 3, _INPUT_START["previous"] + 3),
          (LAYOUT["stiffness_energy"].start + 1, LAYOUT["stiffness_energy"].start + 2,
           _INPUT_START["previous"] + 6),
          (LAYOUT["contact_powers"].start, LAYOUT["contact_powers"].stop, _INPUT_START["previous"] + 7),
          (LAYOUT["contact_energies"].start, LAYOUT["contact_energies"].stop,
           _INPUT_START["previous"] + 11),
          (LAYOUT["sensor_offset"].start, LAYOUT["sensor_offset"].stop, _INPUT_START["offset"]),
          (LAYOUT["sensor"].start, LAYOUT["sensor"].stop, _INPUT_START["out"]),
          (LAYOUT["probe_com_velocity"].start, LAYOUT["probe_com_velocity"].stop,
           _INPUT_START["com_velocity"]))

_HERE = Path(__file__).resolve().parent
#: what the kernel is written in (its on-disk cache is keyed by these sources)
_SOURCES = (_HERE, _HERE.parent / "robots", _HERE.parent / "cosim" / "ops.py")


def _any_nonzero(o, f):
    if o is PY:
        return bool(f[0] or f[1] or f[2])
    import casadi as ca

    return ca.logic_or(ca.logic_or(f[0] != 0.0, f[1] != 0.0), f[2] != 0.0)


def _contact_load(tissue: TissueParams, pm, vm, J, o, surface=STILL, s=()):
    """``J^T F`` (N m) of the contact force at the tip state ``pm``, ``vm`` (exact zeros without
    contact), ``J`` the row-major 3x7 tip Jacobian there, the breathing surface at ``surface``;
    ``s`` the contact law's state."""
    fm = contact(pm, vm, tissue, s, surface)[0]
    hit = _any_nonzero(o, fm)
    return [o.if_else(hit, J[j] * fm[0] + J[7 + j] * fm[1] + J[14 + j] * fm[2], 0.0)
            for j in range(7)]


def _probe_load(q, qd, pf, probe, com_velocity_prev, h, o):
    """The probe's centre velocity (m/s, W) and what the probe puts on the sensor beyond the
    contact: its weight less its inertia, ``m (g - a)`` (N, W), ``a`` the centre's acceleration
    over the step (the velocity's change from ``com_velocity_prev`` over ``h``; none at ``h =
    0``), and that force's lever from the flange (m, W)."""
    mass, com_z, _ = probe
    pc, _ = forward_kinematics(q, (0.0, 0.0, com_z))
    Jc = jacobian(q, point=pc)
    vc = [sum(Jc[r, j] * qd[j] for j in range(7)) for r in range(3)]
    acc = [o.if_else(h > 0.0, (vc[r] - com_velocity_prev[r]) / o.if_else(h > 0.0, h, 1.0), 0.0)
           for r in range(3)]
    return vc, [mass * (_GRAVITY[r] - acc[r]) for r in range(3)], [pc[r] - pf[r] for r in range(3)]


def outputs(tissue: TissueParams, q, qd, p, v, pf, pm, vm, J, previous, h, sensor_inputs,
            sensor: tuple, surface=STILL, surface_mid=STILL, probe=MASSLESS_PROBE,
            com_velocity_prev=(0.0, 0.0, 0.0), law_start=(), d_prev=0.0, publish=None):
    """The kernel's outputs (a list in :data:`LAYOUT` order) from the kinematics at (q, qd): tip
    ``p``, ``v``, flange ``pf``, and at mid-step tip ``pm``, ``vm`` and the row-major 3x7 tip
    Jacobian ``J`` (any indexable of 21); ``previous``: the last outputs' tip velocity, contact
    force and port energy, the contact's four powers and energies (15 values), ``h`` the step (s;
    0 at initialisation: no energy added), ``surface`` and ``surface_mid`` the breathing
    surface's ``(s, s_dot)`` (m, m/s) at the step's end and at the coming mid-step,
    ``sensor_inputs`` those of :func:`plant.sensor.update` and ``sensor`` its configuration
    ``(active, filtered)``; ``probe`` the rigid probe on the flange and ``com_velocity_prev`` its
    centre's velocity at the last outputs (m/s, W); for a contact law with states ``law_start``,
    its state over the step, and ``d_prev``, the penetration (m) of the last outputs (the updated
    state follows the outputs); ``publish`` the sensor's ``(bias, resolution, quantised)`` of
    :func:`plant.sensor.biased_quantised` for the published sample, or None to publish the filtered
    one. On floats or on CasADi symbols."""
    o = scalar_ops(p, v)
    stateful = bool(tissue.contact_law.states)
    s = law_state(law_start, d_prev, p, h, tissue, o, surface) if stateful else ()
    f, fn, nrm, pen, k = contact(p, v, tissue, s, surface)
    f0, f1, f2 = f
    hit = _any_nonzero(o, f)
    rx, ry, rz = p[0] - pf[0], p[1] - pf[1], p[2] - pf[2]   # torque about the flange: r x F
    wrench = [f0, f1, f2, *[o.if_else(hit, t, 0.0) for t in
                            (ry * f2 - rz * f1, rz * f0 - rx * f2, rx * f1 - ry * f0)]]
    com_velocity = [0.0, 0.0, 0.0]
    if probe[0] > 0.0:   # the probe between flange and sensor's far side: its weight and inertia
        com_velocity, w, (cx, cy, cz) = _probe_load(q, qd, pf, probe, com_velocity_prev, h, o)
        wrench = [wrench[0] + w[0], wrench[1] + w[1], wrench[2] + w[2],
                  wrench[3] + cy * w[2] - cz * w[1], wrench[4] + cz * w[0] - cx * w[2],
                  wrench[5] + cx * w[1] - cy * w[0]]
    offset, meas = sensor_update(wrench, *sensor_inputs, *sensor, o)
    energy = port_energy(previous, v, f, h, o)
    powers = contact_powers(p, v, f, fn, nrm, pen, k, tissue, o, s, surface)
    energies = contact_energies([previous[7 + i] for i in range(8)], powers, h, o)
    omega = flange_angular_velocity(q, qd)
    load = _contact_load(tissue, pm, vm, J, o, surface_mid, s)
    _, R = forward_kinematics(q, (0.0, 0.0, 0.0))     # the probe lies along the flange's z axis
    published = meas if publish is None else biased_quantised(meas, *publish, o)
    return [p[0], p[1], p[2], v[0], v[1], v[2], f0, f1, f2, fn, nrm[0], nrm[1], nrm[2], pen,
            *meas, k, energy, stored_energy(pen, k, tissue, o, s),
            *[q[j] for j in range(7)], *[qd[j] for j in range(7)],
            *[o.fabs(qd[j]) / QD_MAX[j] for j in range(7)],
            *load,
            state_breached(q, qd, v, o),
            *offset, omega[0], omega[1], omega[2], *com_velocity, *meas, *wrench,
            kinetic_energy(q, qd, with_load(*probe)), *energies, *powers, R[0, 2], R[1, 2], R[2, 2],
            *published, *s]


#: the applied torques (N m) a kernel call hands in when the robot rates it computes are not taken
NO_TORQUES = (0.0,) * 7


def _rates(q, qd, tau, y, last, dt, period):
    """The robot rates' part of the kernel's output from its outputs ``y`` (a list in
    :data:`LAYOUT` order, tip velocity and flange angular velocity among them) and the rates' last
    sample ``last`` (``SAMPLE_SIZE`` symbols) ``dt`` (s) earlier: the utilisations, the new sample
    and the last one again (carried into the older sample's place)."""
    ref = tuple([r[i] for i in range(r.numel())] for r in split_sample(last))
    v = y[LAYOUT["velocity"]]
    w = y[LAYOUT["flange_omega"]]
    qd_, tau_ = [qd[j] for j in range(7)], [tau[j] for j in range(7)]
    util, qdd, a, alpha = rate_utilisations([q[j] for j in range(7)], qd_, tau_, v, w, ref, dt,
                                            period, scalar_ops(dt))
    return [*util, *qd_, *tau_, *v, *w, *qdd, *a, *alpha, *[last[i] for i in range(SAMPLE_SIZE)]]


class PandaStepKernel:
    """``kernel(q, qd, hh, previous, h, *sensor_inputs)`` -> the output list of :data:`LAYOUT`
    for joint angles ``q`` (rad), rates ``qd`` (rad/s), ``hh`` (s), half the coming internal step,
    the last outputs' tip velocity, contact force and port energy ``previous``, the step ``h``
    (s) and the F/T sensor's step (:meth:`plant.sensor.FTSensor.step_inputs`; ``sensor`` is its
    fixed configuration ``(active, filtered)``); :meth:`contact_load` the mid-step contact load
    alone. ``kernel.compiled`` says whether it is one C call (built-in tissue) or the same laws on
    floats (a user geometry)."""

    def __init__(self, tissue: TissueParams, kinematics, flange_offset: float, tip_offset: float,
                 sensor: tuple = (False, False), probe=MASSLESS_PROBE, publish=None):
        self.tissue = tissue
        #: the rigid probe (mass (kg), centre along the flange z (m), inertia diagonal (kg m^2))
        self.probe = probe = (float(probe[0]), float(probe[1]), tuple(float(x) for x in probe[2]))
        self._kin = kinematics
        self._sensor = tuple(bool(x) for x in sensor)
        self.compiled = tissue.user_geometry is None
        #: the kernel writes the sensor's published sample (``publish``: its ``(bias, resolution)``,
        #: :meth:`plant.sensor.FTSensor.kernel_publish`) at ``sensor_published``; else that is
        #: the filtered sample, and the bias and quantisation are the sensor's own
        self.publishes = self.compiled and publish is not None
        quantised = tuple(r > 0.0 for r in publish[1]) if self.publishes else None
        ns = self._ns = len(tissue.contact_law.states)
        # the contact law's state over the coming step and the last outputs' penetration (m); the
        # compiled kernel keeps them in its input (_law_input), the float path here
        self._law_state, self._d_prev = tissue.contact_law.start_state(), 0.0
        inputs, self._carry = _INPUT, _CARRY
        if ns:
            inputs = _INPUT + (("law_state", ns), ("d_prev", 1))
            at = sum(n for _, n in _INPUT)
            self._law_input = slice(at, at + ns + 1)
            self._carry = _CARRY + ((LAW_STATE_START, LAW_STATE_START + ns, at),
                                    (_PENETRATION, _PENETRATION + 1, at + ns))
        # after the outputs of LAYOUT and the law's state, the robot's rates against their last
        # sample (plant.limits.rate_utilisations): the utilisations, the new sample, the last one
        r = LAW_STATE_START + ns
        #: name -> slice of the compiled kernel's output: the robot rates' part
        self.rates_layout = {"utilisations": slice(r, r + N_UTILISATIONS),
                             "sample": slice(r + N_UTILISATIONS, r + N_UTILISATIONS + SAMPLE_SIZE),
                             "last": slice(r + N_UTILISATIONS + SAMPLE_SIZE,
                                           r + N_UTILISATIONS + 2 * SAMPLE_SIZE)}
        #: where the rates' last and older samples start in the compiled kernel's input
        self.rates_input = (_INPUT_START["rates_last"], _INPUT_START["rates_older"])
        self._carry += ((self.rates_layout["sample"].start, self.rates_layout["sample"].stop,
                         _INPUT_START["rates_last"]),
                        (self.rates_layout["last"].start, self.rates_layout["last"].stop,
                         _INPUT_START["rates_older"]))
        if not self.compiled:
            return
        import casadi as ca

        from cosim.codegen import fast_function, flat_function
        from plant.kinematics import _law

        kin = _law(float(flange_offset), float(tip_offset))
        sensor_cfg = self._sensor

        # the input in the order of _INPUT
        # (then, for a law with states, its state and d_prev)
        def law(q, qd, surface_mid, hh, h, surface, w, dr, noise_std, alpha, first, tau, rates_dt,
                previous, offset, out, com_velocity, rates_last, rates_older, bias, resolution,
                rates_period, *law_in):
            p, v, pf, pm, vm, Jm = kin(q, qd, hh)
            J = [Jm[r, c] for r in range(3) for c in range(7)]
            start = ([law_in[0][i] for i in range(ns)], law_in[1]) if ns else ((), 0.0)
            pub = None if quantised is None else ([bias[i] for i in range(6)],
                                                  [resolution[i] for i in range(6)], quantised)
            y = outputs(tissue, q, qd, p, v, pf, pm, vm, J, previous, h,
                        (offset, out, w, dr, noise_std, alpha, first), sensor_cfg,
                        (surface[0], surface[1]), (surface_mid[0], surface_mid[1]),
                        probe, [com_velocity[r] for r in range(3)], *start, publish=pub)
            return ca.vertcat(*y, *_rates(q, qd, tau, y, rates_last, rates_dt, rates_period))

        # the tissue's numbers and its law by the scenario's name for it (the loaded functions
        # are code): a plug-in law lives outside _SOURCES, so its library is not indexed on disk
        params = tuple(getattr(tissue, f.name) for f in dataclasses.fields(tissue)
                       if f.name not in ("user_geometry", "contact_law"))
        shapes = [(n, 1) for _, n in inputs]
        self._ff = fast_function(("plant_step", float(flange_offset), float(tip_offset), params,
                                  sensor_cfg, probe, quantised),
                                 lambda: flat_function("plant_step", law, shapes), sources=_SOURCES,
                                 persist=tissue.law in LAWS)
        self._fill_call = self._ff.fill_call
        if self.publishes:    # constant over the run: set once, after the carried inputs
            b = _INPUT_START["bias"]
            self._ff.x[b:b + 12] = [*map(float, publish[0]), *map(float, publish[1])]

    @property
    def input(self):
        """The compiled kernel's input buffer (float64; what :meth:`writers` carries lives here)."""
        return self._ff.x

    def set_rates_period(self, period: float) -> None:
        """The robot's cycle (s) the kernel's torque rates are taken over."""
        if self.compiled:
            self._ff.x[_INPUT_START["rates_period"]] = float(period)

    def __call__(self, q, qd, hh: float, previous, h: float, *sensor_inputs, surface=STILL,
                 surface_mid=STILL, com_velocity=(0.0, 0.0, 0.0)) -> list:
        """The outputs of one step from the contact law's current state (which it leaves as it
        is: the block's :meth:`writers` carry the updated state on), without the robot rates."""
        if self.compiled:
            offset, out, *noise = sensor_inputs
            return self._fill_call(0, self.rates_layout["utilisations"].start, q, qd, surface_mid,
                                   hh, h, surface, *noise, NO_TORQUES, 1.0, previous, offset, out,
                                   com_velocity)
        p, v, pf, pm, vm, J = self._kin(q, qd, hh)
        return outputs(self.tissue, list(q), list(qd), p, v, pf, pm, vm, J, previous, h,
                       sensor_inputs, self._sensor, surface, surface_mid, self.probe, com_velocity,
                       self._law_state, self._d_prev)

    def law_state(self) -> tuple:
        """``(state, penetration)``: the contact law's state over the coming step and the last
        outputs' penetration (m) it is updated from; ``((), 0.0)`` for a law without states."""
        if not self._ns:
            return (), 0.0
        if self.compiled:
            x = self._ff.x[self._law_input].tolist()
            return tuple(x[:-1]), x[-1]
        return tuple(self._law_state), self._d_prev

    def set_law_state(self, state, d_prev: float) -> None:
        """Set what :meth:`law_state` returns (a restored plant's)."""
        if not self._ns:
            return
        if self.compiled:
            self._ff.x[self._law_input] = [*map(float, state), float(d_prev)]
        self._law_state, self._d_prev = tuple(map(float, state)), float(d_prev)

    def writers(self, runs):
        """``(full, carried)``: ``full(target, lo, hi, q, qd, surface_mid, hh, h, surface,
        *noise, tau, rates_dt, previous, offset, out, com_velocity)`` evaluates the kernel
        (``noise``: :meth:`plant.sensor.FTSensor.step_noise`; ``tau`` the torques applied over the
        step (N m) and ``rates_dt`` the time (s) since the robot rates' last sample, for the
        :attr:`rates_layout` part; the rest as for a call), writes its outputs ``y[a:b]`` into the
        list ``target`` at ``d`` for every ``(d, a, b)`` of ``runs`` and returns ``y[lo:hi]``;
        ``carried(target, lo, hi, q, qd, surface_mid, hh, h, surface, *noise, tau, rates_dt)``
        does the same where ``previous``, ``offset``, ``out`` and the rates' samples are those the
        last evaluation produced, which the compiled kernel keeps in its input (one C call each;
        ``carried`` is None on floats, which compute no rates)."""
        if self.compiled:
            call = self._ff.into(self._carry, runs)
            return call, call

        def full(target, lo, hi, q, qd, surface_mid, hh, h, surface, w, dr, ns, alpha, first,
                 tau, rates_dt, previous, offset, out, com_velocity):
            y = self(q, qd, hh, previous, h, offset, out, w, dr, ns, alpha, first, surface=surface,
                     surface_mid=surface_mid, com_velocity=com_velocity)
            for d, a, b in runs:
                target[d:d + b - a] = y[a:b]
            if self._ns:     # the updated state is the coming step's
                self._law_state = tuple(y[LAW_STATE_START:LAW_STATE_START + self._ns])
                self._d_prev = y[_PENETRATION]
            return y[lo:hi]

        return full, None

    def contact_load(self, q, qd, hh: float, surface_mid=STILL) -> list:
        """The contact load ``J_tip^T F`` (N m, 7 joints) at the mid-step prediction ``q + hh qd``,
        the breathing surface there at ``surface_mid`` (m, m/s)."""
        load = LAYOUT["contact_torque"]
        if self.compiled:   # the rest of the input keeps the last call's values: only the load is read
            if self._ns:    # h < 0: the contact law's state as it is, not updated as after a step
                return self._fill_call(load.start, load.stop, q, qd, surface_mid, hh, -1.0)
            return self._fill_call(load.start, load.stop, q, qd, surface_mid, hh)
        _, _, _, pm, vm, J = self._kin(q, qd, hh)
        return _contact_load(self.tissue, pm, vm, J, PY, surface_mid, self._law_state)


def torque_law(saturate: bool):
    """:func:`plant.limits.torque_limits` compiled for the steps after the first, with the joint
    load: ``law(tau, prev, h, load)`` -> ``[*applied, *utilisation, acted, *(applied + load)]``
    (22 floats; ``load`` the contact load, N m, the sum what the joints get), or None without a C
    compiler (the guard then evaluates the law on floats)."""
    ff = torque_law_function(saturate)
    return None if ff is None else functools.partial(ff.fill_call, 0, 22)


def torque_law_function(saturate: bool):
    """The compiled law of :func:`torque_law` (a :class:`cosim.codegen.FastFunction` with its own
    buffers, input ``[*tau, *prev, h, *load]``), or None without a C compiler."""
    import casadi as ca

    from cosim.codegen import fast_function, flat_function

    def law(tau, prev, h, load):
        applied, util, acted = torque_limits(tau, prev, h, saturate, scalar_ops(tau))
        return ca.vertcat(*applied, *util, acted, *[applied[j] + load[j] for j in range(7)])

    ff = fast_function(("plant_torque_limits", bool(saturate)),
                       lambda: flat_function("plant_torque_limits", law,
                                             [(7, 1), (7, 1), (1, 1), (7, 1)]),
                       sources=_SOURCES)
    return ff if ff.backend == "c" else None
