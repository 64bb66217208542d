"""ControllerBlock: the paper's planner (adaptive DS + PO + potential factor learning) and the
tan-BLF/BFNN controller as one sampled block (ports as in docs/interfaces.md).

Sampling. The planner runs on a counted grid ``t_k = t0 + k T``, ``T = 1/controller.rate``
(paper: 100 Hz). In torque mode the BLF/BFNN/torque loop runs on a finer counted grid
``T_in = T / N``, ``N = controller.inner_rate / controller.rate`` (an integer; default 1 kHz, the
usual torque-loop rate: with Table I gains a 100 Hz sample-and-hold torque loop destabilises the
Panda's light wrist/lateral modes). In ``step(t, h)`` every sample with ``t_j <= t`` (within
1e-9 T_in) is processed with the inputs present at the step start; outputs are written at the
sample and held (zero-order hold) until the next one. All outputs declare ``depends_on=()``. If
``h > T_in`` the catch-up samples of a step see the same inputs.

Discrete-time limits: the planner integrates the force error with an effective gain
``K_eff = K_r + |f_n|/F_d + K_u |f|^2`` (m/(N s)); with tissue tangent stiffness k (N/m) the sampled
planner needs roughly ``K_eff k T < 1`` (and less when the robot lags), so high gains on stiff
tissue need a faster planner or smaller gains (``cosim stability`` gives a scenario's boundary). In
torque mode the master must step the block at the inner rate (e.g. every 1 ms); catch-up samples
inside one long step see stale inputs, which is a slower torque loop in disguise.

One sample k (inputs: F_e = sensor.force, xi = probe.position, xi_dot = probe.velocity, q, qd):

1. k = 0: the reference starts at the measured pose, ``xi_a = xi`` (so ``|e_1(0)| = 0 < gamma``);
   the BFNN input centre is ``xi``; the orientation to hold is ``R(q)`` (torque mode).
2. Contact detection: contact once ``|F_e| > force.contact_threshold`` (latched by default,
   ``force.contact_latch``; unlatched: contact ends below half the threshold). ``F_d = 0`` before
   contact (free space). The setpoint schedule ``force.setpoints`` ("5,9,13,17", N) advances every
   ``force.setpoint_period`` s counted from the first contact (or from t0 if
   ``force.schedule_from_contact`` is false). Direction: ``measured`` = ``F_e/|F_e|`` (falls back
   to ``force.normal`` while ``|F_e|`` is below half the threshold), ``fixed`` = ``force.normal``.
   Contact transition: with ``force.ramp_time`` ``t_r > 0`` the first setpoint is ramped,
   ``|F_d| = F_d,0 min(1, (t_k - t_c)/t_r)`` from the first contact ``t_c`` (later setpoint changes
   stay steps). The probe arrives with the DS speed; a step to F_d at first contact makes the
   planner's force loop start with a large error on top of the impact transient (default 0 = step).
   Before contact the planner sees ``F_e = 0`` (a reading below the threshold is treated as sensor
   offset/noise): the probe follows the nominal DS. Fed the raw reading with ``F_d = 0``, the planner
   would back off at ``K_r |F_e|`` (m/s) against the DS and stop where the two balance,
   ``K_r |F_e| = |f(xi)|``: wherever that force lies below the threshold, the probe rests on a
   virtual wall short of contact and contact is never detected.
3. Planner: :func:`controller.laws.planner_step` with ``xi_d_dot = f(xi_a)`` (the DS is evaluated
   on the reference state), then ``xi_a += T xi_a_dot`` after the outputs are written.
4. ``po.energy += T P_tot``, ``po.port_energy += T (-xi_dot . F_e)``.
5. every inner sample: ``e_1 = xi - xi_ref`` with ``xi_ref = xi_a,k + (t - t_k) xi_a_dot,k``;
   torque mode: BLF with ``alpha_1 = xi_a_dot - Delta_1 Y``,
   ``alpha_1_dot = (xi_a_dot,k - xi_a_dot,k-1)/T - Delta_1 Y'(e_1)(xi_dot - xi_a_dot)`` (finite
   difference of the planner velocity), BFNN estimates, ``F_c`` (:func:`controller.blf.blf_force`),
   ``tau`` (:func:`controller.panda.task_torque`), BFNN weights advanced by explicit Euler over T_in
   (:func:`controller.torque_loop.inner_law`).
   If ``|e_1i| >= gamma_i`` (the constraint is already lost) the barrier terms use ``e_1`` clipped to
   ``0.999 gamma`` so the control stays finite; ``blf.margin`` then reports the negative margin.
   The torques pass :func:`controller.torque_loop.actuator_limits` (torque and torque-rate clip
   below the Panda's limits); while a clip acts the BFNN weight laws are frozen (conditional integration,
   docs/design.md "Actuator limits and anti-windup"); ``limits.clip`` reports the cut.
   ideal mode: the BLF is bypassed (``robot.tau = 0``); ``probe.position_cmd = xi_a``,
   ``probe.velocity_cmd = xi_a_dot``.
6. Speed bounds and scan phases: the nominal DS is norm-bounded to ``ds.approach_speed`` before
   contact and ``ds.scan_speed`` in contact, ``xi_a_dot`` to ``ds.speed_max``
   (:func:`controller.laws.planner_step`); from ``scan.lift_off_time`` the planner withdraws along
   the last measured outward normal at ``scan.lift_off_speed`` with ``F_d = 0`` (the safety retract's
   motion); ``scan.sliding`` marks the sliding segment.
"""
from __future__ import annotations

import math
import os
from operator import itemgetter
from typing import Any

import numpy as np

from cosim.block import Block, BlockError
from cosim.phases import PHASE_CONTACT, PHASE_FREE, PHASE_SLIDING, PHASE_WITHDRAWAL

from controller import bfnn, blf, laws, panda
from controller.compiled import CompiledInnerSample, CompiledPlannerSample, check_inner_layout, law_key
from controller.layout import inner_layouts
from controller.native_step import native_step
from controller.parameters import PARAM_INDEX, read_parameters
from controller.ports import INNER_INPUTS, INNER_OUTPUTS, PLANNER_OUTPUTS, value_runs, variables
from controller.skin import turn_to_skin
from controller.state import ControllerState, PlannerStepResult
from controller.switching import (acceleration_bounded, in_contact_transition, in_sliding_segment,
                                  lift_off_due, lift_off_speed, speed_bound)
from controller.tare import Tare
from controller.torque_loop import inner_law
from robots.panda import panda_model

__all__ = ["ControllerBlock"]



class ControllerBlock(Block):
    """Planner + controller of the paper (see module docstring)."""

    model_name = "Controller"
    description = ("Passivity-based adaptive DS planner with tan-BLF/BFNN task-space controller "
                   "(robust passivity DS paper, eq. 3-9, 22-40)")
    #: s, the communication step FMI importers default to: one sample at the default controller.rate
    default_step_size = 0.01

    def __init__(self, **params: Any):
        super().__init__(variables())
        self._st: ControllerState | None = None
        if params:
            self.configure(**params)

    # -- parameters -------------------------------------------------------------------------
    def configure(self, **params: Any) -> None:
        """Set parameters by name; vector parameters take the whole vector (``blf.gamma=[..]``).

        Raises BlockError naming the parameter for unknown names and wrong shapes.
        """
        for name, val in params.items():
            spec = PARAM_INDEX.get(name)
            if spec is None:
                raise BlockError(f"{self.model_name}: unknown parameter {name!r}")
            n = spec.n
            if n is None:
                if np.ndim(val) != 0:
                    raise BlockError(f"{name}: expected a scalar, got shape {np.shape(val)}")
                self.set_by_name(**{name: val})
            else:
                arr = np.asarray(val, dtype=float)
                if arr.shape != (n,):
                    raise BlockError(f"{name}: expected {n} values, got shape {arr.shape}")
                for i in range(n):
                    self.values[self.vr[f"{name}[{i + 1}]"]] = float(arr[i])

    # -- lifecycle --------------------------------------------------------------------------
    def initialize(self, t0: float) -> None:
        P = self._P = read_parameters(self.param)
        self._normal0 = tuple(float(x) for x in P["force.normal"])
        self._approach_shift = tuple(float(x) for x in P["ds.approach_shift"])
        self._T = 1.0 / P["controller.rate"]
        self._t0 = float(t0)
        self._N = 1
        if P["controller.mode"] == "torque":
            ratio = P["controller.inner_rate"] / P["controller.rate"]
            if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-9 * ratio:
                raise BlockError(f"controller.inner_rate: must be an integer multiple of controller.rate "
                                 f"({P['controller.rate']!r} Hz), got {P['controller.inner_rate']!r} Hz")
            self._N = int(round(ratio))
        self._Tin = self._T / self._N
        self._follow_skin = bool(P["orient.follow"]) and P["controller.mode"] == "torque"
        #: the reading's corrections: the load's weight (N, added back along +z W) and the tare
        self._tare = Tare(-float(P["sensor.load_mass"]) * panda_model()["gravity"][2],
                          self._t0 + float(P["sensor.tare_time"]), self._T)
        self._spec = bfnn.make_spec(int(P["bfnn.n_mf"]), int(P["bfnn.n_enhance"]), int(P["bfnn.seed"]))
        nf = self._spec.n_features
        #: the inner sample's outputs as runs of consecutive value references (slice of values,
        #: start, stop in its outputs)
        self._inner_out_runs = value_runs(self.vrs(*INNER_OUTPUTS))
        self._inner_in, self._inner_out = inner_layouts(nf)
        check_inner_layout(self._inner_in, self._inner_out, len(self.vrs(*INNER_INPUTS)),
                           len(self.vrs(*INNER_OUTPUTS)))
        self._build_laws(P, nf)
        self._planner_out_runs = value_runs(self.vrs(*PLANNER_OUTPUTS))
        self._vr_retract, self._vr_retract_speed = self.vr["safety.retract"], self.vr["safety.retract_speed"]
        self._get_inner_in = itemgetter(*self.vrs(*INNER_INPUTS))
        self._get_force = itemgetter(*self.vrs("sensor.force[*]"))
        self._get_pos = itemgetter(*self.vrs("probe.position[*]"))
        self._get_vel = itemgetter(*self.vrs("probe.velocity[*]"))
        self._vr_margin = self.vr["blf.margin"]
        #: the step in one C call (its inner samples, the planner sample called), where it can be
        self.native_step = native_step(self, self.vrs(*INNER_INPUTS))
        self._vr_sliding = self.vr["scan.sliding"]
        self._vr_phase = self.vr["scan.phase"]
        #: value references of the vectors the NumPy path reads and writes by name
        self._vector_vrs = {k: self.vrs(f"{k}[*]") for k in (
            "sensor.force", "probe.position", "probe.velocity", "robot.q", "robot.qd",
            "probe.position_cmd", "probe.velocity_cmd", "robot.tau", "force.desired", "ds.xi_a",
            "ds.xi_a_dot", "blf.e1", "blf.force")}
        # a controller without its tank stores no energy (docs/design.md, Passivity with storage)
        self._st = ControllerState.start(t0, nf, P["tank.energy_init"] if P["tank.enabled"] else 0.0)
        # initial outputs (nothing committed: the first sample happens in the first step)
        xi = self._in("probe.position")
        self._out("probe.position_cmd", xi)
        self._out("ds.xi_a", xi)
        self._out("probe.velocity_cmd", np.zeros(3))
        self._out("ds.xi_a_dot", np.zeros(3))
        tau = np.zeros(7)
        if P["controller.mode"] == "torque" and P["robot.gravity_comp"]:
            tau = panda.gravity_torque(self._in("robot.q"), panda.load_model(P))
        self._out("robot.tau", tau)
        self._st.tau_prev = np.asarray(tau, dtype=float).reshape(7).copy()
        self._set("blf.margin", float(np.min(P["blf.gamma"])))
        self._set("tank.energy", self._st.tank)
        self._set("tank.scale", 1.0)
        self._set("ds.lambda_norm", math.sqrt(3.0))

    def _build_laws(self, P, nf):
        """The planner and inner-sample laws on this configuration, and their compiled calls
        (``controller.compiled``) when ``controller.compiled`` is set."""
        T, Tin, spec = self._T, self._Tin, self._spec
        kw = dict(mask=tuple(P["adapt.mask"]), mode=P["adapt.mode"], correction_max=P["adapt.correction_max"],
                  f_on=P["force.contact_threshold"],
                  width=min(P["adapt.switch_width"], P["force.contact_threshold"]),
                  inv_rho_max=P["adapt.inv_rho_max"], tank_enabled=bool(P["tank.enabled"]),
                  E_low=P["tank.energy_low"], E_max=P["tank.energy_max"],
                  output_speed_max=P["ds.speed_max"] if P["ds.speed_max"] > 0 else None)
        K_r, K_u = P["adapt.K_r"], P["adapt.K_u"]

        def planner_law(f, F_e, F_d, corr, E, v_max):
            return laws.planner_step(f, F_e, F_d, corr, E, K_r, K_u, T, speed_max=v_max, **kw)

        def inner(*a):
            return inner_law(*a, P, spec, Tin)

        self._planner_law, self._inner_law = planner_law, inner
        self._inner_compiled = self._planner_compiled = self._inner_call = None
        if not P["controller.compiled"]:
            return
        compile_c = os.environ.get("COSIM_CASADI_CC", "") != "0"
        key = law_key(P, nf, T, Tin)
        if P["controller.mode"] == "torque":
            self._inner_compiled = CompiledInnerSample(key, inner, self._inner_in, self._inner_out,
                                                       self._inner_out_runs, compile_c)
            self._inner_call = self._inner_compiled.call
        self._planner_compiled = CompiledPlannerSample.build(P, key, planner_law, compile_c)

    def _sync_compiled(self) -> None:
        """The compiled inner sample's input buffer from the held state (after a planner sample
        or a restore): :meth:`controller.compiled.CompiledInnerSample.sync`."""
        if self._inner_compiled is not None and self._st is not None:
            self._inner_compiled.sync(self._st)
            self._inner_compiled.set_correction(self._tare.correction(self._st))

    def _measured_force(self) -> np.ndarray:
        """The F/T reading (N, W) with the weight of the load below the sensor taken off
        (``sensor.load_mass``, gravity along -z W)."""
        F = self._in("sensor.force")
        F += self._tare.correction(self._st)
        return F

    def _in(self, name):
        """The vector variable ``name`` as a float array."""
        v = self.values
        return np.array([v[i] for i in self._vector_vrs[name]], dtype=float)

    def _out(self, name, arr):
        """Write ``arr`` into the vector variable ``name``."""
        v = self.values
        for i, x in zip(self._vector_vrs[name], arr):
            v[i] = float(x)

    def _set(self, name, x):
        """Write the scalar variable ``name``."""
        self.values[self.vr[name]] = float(x)

    def step(self, t: float, h: float) -> None:
        Tin, st, t0 = self._Tin, self._st, self._t0
        t_end = t + 1e-9 * Tin
        k = st.k
        tj = t0 + k * Tin
        call, v = self._inner_call, self.values
        while tj <= t_end:
            if k % self._N == 0:
                self._planner_sample(t0 + st.kp * self._T)
                st.kp += 1
            if call is not None:
                # the compiled inner sample (step 5), one call on a flat buffer, no allocation: the
                # inputs and dt lead the buffer; the new BFNN weights (the state's W_* are views
                # of x) and the torques the next sample's rate limit starts from are carried into
                # x; the load's weight and the tare come off the measured force inside the call
                # (its held correction, set at each planner sample)
                call(v, 0, 0, self._get_inner_in(v), tj - st.t_k)
                marg = v[self._vr_margin]
                if marg < st.margin_min:
                    st.margin_min = marg
            else:
                self._control_sample(tj)
            k = st.k = k + 1
            tj = t0 + k * Tin

    # -- one planner sample (module docstring, steps 1-4) ------------------------------------
    # 3-vectors as tuples/lists here and in the held state (NumPy's per-operation cost on 3
    # elements dominates this sample); the NumPy laws take arrays of them
    def _planner_sample(self, tk: float) -> None:
        st, v = self._st, self.values
        F_e, tare = self._get_force(v), self._tare
        taring = tare.taring(tk)
        if taring:     # held still: the reading, its load's weight added back, is the zero's
            tare.add(st, (F_e[0], F_e[1], F_e[2] + tare.load_weight))
            F_e = (0.0, 0.0, 0.0)
        else:
            c = tare.correction(st)
            F_e = (F_e[0] + c[0], F_e[1] + c[1], F_e[2] + c[2])
        xi_dot = self._get_vel(v)
        if st.xi_a is None:
            self._first_sample()
        nF, n = self._detect_contact(F_e, tk)
        mag, F_d = self._desired_force(tk, n)
        xl = st.xi_a
        F_planner = F_e if st.contact else (0.0, 0.0, 0.0)  # free space: below-threshold force = offset/noise
        v_max = 0.0 if taring else speed_bound(
            st, self._P["ds.scan_speed" if st.contact else "ds.approach_speed"], self._P["ds.accel_max"], self._T)
        # until the first contact the field is moved by ds.approach_shift (its own approach target)
        if st.t_contact is None:
            s = self._approach_shift
            xf = (xl[0] - s[0], xl[1] - s[1], xl[2] - s[2])
        else:
            xf = xl
        if self._planner_compiled is not None:
            # the compiled field + planner_step (+ the port power) as one C call
            result = PlannerStepResult(*self._planner_compiled.step(
                xf, F_planner, F_d, st.corr, st.tank, xi_dot, F_e, v_max))
        else:
            result = self._planner_step_numpy(xf, F_planner, F_d, xi_dot, F_e, v_max)
        xdl, mag, F_d, lifting = self._retract(F_e, nF, result.xa_dot, mag, F_d, tk)
        bounds = (self._P["ds.accel_max"], self._P["ds.normal_accel_max"], self._T)
        if lifting:
            if self._values_retract() <= 0.5:      # the commanded lift-off, not a safety retract
                xdl = acceleration_bounded(st, xdl, *bounds)
        elif in_contact_transition(st, self._P, self._T, tk) or st.slewing:
            xdl = acceleration_bounded(st, xdl, *bounds, n if st.contact else None)
        self._commit(tk, F_e, n, xl, xdl, mag, F_d, result)
        if self._follow_skin and st.contact and not lifting and turn_to_skin(st, self._P, self._T, F_e, xi_dot):
            compiled = self._inner_compiled
            if compiled is not None and compiled.views:
                compiled.set_orientation(st.R_d)
            else:
                self._sync_compiled()
        sliding = in_sliding_segment(st, self._P, self._T, tk, lifting)
        self.values[self._vr_sliding] = 1.0 if sliding else 0.0
        self.values[self._vr_phase] = float(PHASE_WITHDRAWAL if lifting else PHASE_SLIDING if sliding
                                             else PHASE_CONTACT if self._st.contact else PHASE_FREE)

    def _values_retract(self) -> float:
        return self.values[self._vr_retract]

    def _first_sample(self) -> None:
        """Step 1: the reference and the BFNN input centre start at the measured pose; torque mode
        holds the orientation ``R(q)``."""
        st, P = self._st, self._P
        xi = tuple(float(x) for x in self._get_pos(self.values))
        st.xi_a = xi
        st.xi0 = np.array(xi)
        if P["controller.mode"] == "torque":
            R = panda.forward_kinematics(self._in("robot.q"), P["robot.tool_offset"])[1]
            st.R_d = tuple(tuple(row) for row in np.asarray(R, dtype=float).tolist())

    def _detect_contact(self, F_e, tk: float):
        """Step 2, contact: updates the contact flag (and the first contact time); returns ``|F_e|``
        and the direction of F_d."""
        P, st = self._P, self._st
        F0, F1, F2 = F_e
        nF = math.sqrt(F0 * F0 + F1 * F1 + F2 * F2)
        thr = P["force.contact_threshold"]
        if nF > thr:
            if not st.contact:
                st.contact = True
                if st.t_contact is None:
                    st.t_contact, st.f_contact = tk, nF
                    st.entering = P["ds.normal_accel_max"] > 0.0
        elif st.contact and not P["force.contact_latch"] and nF < 0.5 * thr:
            st.contact = False
        n = self._normal0
        if P["force.direction"] == "measured" and nF >= 0.5 * thr:
            n = (F0 / nF, F1 / nF, F2 / nF)
        return nF, n

    def _desired_force(self, tk: float, n):
        """Step 2, schedule: ``(|F_d|, F_d)`` at t_k along the direction n (0 before contact)."""
        P, st = self._P, self._st
        mag = 0.0
        if st.contact:
            origin = st.t_contact if P["force.schedule_from_contact"] else self._t0
            sp = P["_setpoints"]
            idx = min(int(math.floor((tk - origin) / P["force.setpoint_period"] + 1e-9)), len(sp) - 1)
            mag = float(sp[max(idx, 0)])
            ramp = P["force.ramp_time"]
            if ramp > 0.0 and idx <= 0:
                # from the force the contact met (a bumpless start: F_e - F_d does not step)
                f0 = min(st.f_contact, mag)
                mag = f0 + (mag - f0) * min(1.0, max(tk - st.t_contact, 0.0) / ramp)
        return mag, [mag * n[0], mag * n[1], mag * n[2]]

    def _planner_step_numpy(self, xi_a, F_planner, F_d, xi_dot, F_e, v_max) -> PlannerStepResult:
        """Step 3 in NumPy (the field evaluated on the reference state)."""
        st = self._st
        f = np.asarray(self._P["_field"](xi_a), dtype=float).reshape(3)
        (xa_dot, Lam, corr, L_R, Xi, P_ref, P_star, P_tot, E_next, a) = self._planner_law(
            f, np.array(F_planner, dtype=float), np.array(F_d), np.reshape(st.corr, (3, 3)), st.tank, v_max)
        xdl = np.asarray(xa_dot, dtype=float).reshape(3).tolist()
        lam_norm = float(np.linalg.norm(Lam))
        P_ref, P_star, P_tot, a = (float(np.asarray(x).reshape(())) for x in (P_ref, P_star, P_tot, a))
        corr = tuple(np.asarray(corr, dtype=float).reshape(9).tolist())
        E_next = float(np.asarray(E_next).reshape(()))
        pp = float(laws.port_power(np.array(xi_dot), np.array(F_e)))
        return PlannerStepResult(xdl, lam_norm, corr, P_ref, P_star, P_tot, E_next, a, pp)

    def _retract(self, F_e, nF: float, xdl, mag: float, F_d, tk: float):
        """Safety retract and scan lift-off: remembers the last measured outward normal; while
        ``safety.retract`` is set (or from ``scan.lift_off_time`` on), overrides the planner
        velocity with the motion along it at ``safety.retract_speed`` (``scan.lift_off_speed``) and
        drops F_d; the scan lifts off once it has covered ``scan.length`` too
        (:func:`controller.switching.lift_off_due`). Returns ``(xi_a_dot, |F_d|, F_d, withdrawing)``."""
        st, v, P = self._st, self.values, self._P
        if nF >= 0.5 * P["force.contact_threshold"]:     # last measured outward normal
            F0, F1, F2 = F_e
            st.retract_omega = (F0 / nF, F1 / nF, F2 / nF)
        s_r = None
        if v[self._vr_retract] > 0.5:   # away from the tissue
            s_r = v[self._vr_retract_speed]
        elif lift_off_due(st, P, self._t0, self._T, tk, tip := self._get_pos(v)):
            s_r = lift_off_speed(st, P, tip)
        if s_r is not None:
            omega = st.retract_omega
            if omega is None:
                omega = self._normal0
            xdl = [s_r * omega[0], s_r * omega[1], s_r * omega[2]]
            mag, F_d = 0.0, [0.0, 0.0, 0.0]
        return xdl, mag, F_d, s_r is not None

    def _commit(self, tk: float, F_e, n, xl, xdl, mag: float, F_d, result: PlannerStepResult) -> None:
        """Steps 3-4 after the planner step: held state, outputs, then ``xi_a += T xi_a_dot``."""
        st, T, v = self._st, self._T, self.values
        st.corr = result.corr
        st.tank = float(result.E_next)
        st.po_energy += T * float(result.P_tot)
        st.port_energy += T * result.port_power
        if st.kp > 0:
            xp = st.xa_dot
            xdd = ((xdl[0] - xp[0]) / T, (xdl[1] - xp[1]) / T, (xdl[2] - xp[2]) / T)
        else:
            xdd = (0.0, 0.0, 0.0)
        st.xa_ddot, st.xa_dot, st.xi_a_k, st.t_k = xdd, tuple(xdl), xl, tk
        # outputs (held until the next sample), one pass over precomputed value references
        F0, F1, F2 = F_e
        meas = F0 * n[0] + F1 * n[1] + F2 * n[2]
        c = st.contact
        vals = [*xl, *xdl, *xl, *xdl, *F_d,
                mag, meas, meas - mag if c else 0.0, 1.0 if c else 0.0,
                result.lambda_norm, float(result.P_tot), st.po_energy, float(result.P_ref),
                float(result.P_star), result.port_power, st.port_energy, st.tank, float(result.a)]
        for dst, a, b in self._planner_out_runs:
            v[dst] = vals[a:b]
        # advance the reference
        st.xi_a = (xl[0] + T * xdl[0], xl[1] + T * xdl[1], xl[2] + T * xdl[2])
        compiled = self._inner_compiled
        if compiled is not None and compiled.views:
            compiled.set_held(xl, xdl, xdd)   # the rest of the buffer is held
            compiled.set_correction(self._tare.correction(st))
        else:
            self._sync_compiled()

    # -- one inner sample (module docstring, step 5) -----------------------------------------
    def _control_sample(self, tj: float) -> None:
        """Tracking error and (torque mode) BLF + torque map at the inner rate
        (:func:`controller.torque_loop.inner_law`) in NumPy (:meth:`step` calls the compiled
        inner sample itself).

        The reference between planner samples is ``xi_a_k + (t - t_k) xi_a_dot_k`` (the same
        piecewise-linear path the planner integrates).
        """
        P, st = self._P, self._st
        xi = self._in("probe.position")
        xi_dot = self._in("probe.velocity")
        if P["controller.mode"] == "torque":
            e1, marg, F_c, tau, clip, W_D, W_C, W_G = self._inner_law(
                xi, xi_dot, self._measured_force(), self._in("robot.q"), self._in("robot.qd"),
                tj - st.t_k, np.array(st.xi_a_k), np.array(st.xa_dot), np.array(st.xa_ddot), st.xi0,
                np.array(st.R_d),
                st.W_D, st.W_C, st.W_G, st.tau_prev)
            st.W_D, st.W_C, st.W_G = W_D, W_C, W_G
            st.tau_prev = np.asarray(tau, dtype=float).reshape(7)
            self._out("blf.force", F_c)
            self._out("robot.tau", st.tau_prev)
            self._set("limits.clip", float(np.asarray(clip).reshape(())))
        else:
            gamma = P["blf.gamma"]
            e1 = xi - (np.array(st.xi_a_k) + (tj - st.t_k) * np.array(st.xa_dot))
            marg = blf.margin(e1, gamma)
        marg = float(marg)
        st.margin_min = min(st.margin_min, marg)
        self._out("blf.e1", e1)
        self._set("blf.margin", marg)

    # -- state ------------------------------------------------------------------------------
    def get_internal_state(self) -> Any:
        """The held state as a dict of copies (:meth:`controller.state.ControllerState.to_dict`)."""
        return {} if self._st is None else self._st.to_dict()

    def set_internal_state(self, state: Any) -> None:
        if not state:
            return
        self._st = ControllerState.from_dict(state)
        if self._inner_compiled is not None:
            self._inner_compiled.views = False   # the restored state's arrays are not views yet
        self._sync_compiled()
