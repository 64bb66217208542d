"""The paper's planner and controller (robust passivity-based DS + tan-BLF/BFNN).

Modules (each law written once on the :mod:`cosim.ops` namespace, evaluated on NumPy and on
CasADi symbols):

``ds``           nominal fields: ds1 (eq. 34), ds2 (35), limit_cycle (37-38 as a polar field),
                 line (40); registry + ``"module:function"`` plug-ins.
``laws``         robust term (9), adaptive DS (8), PO (22, 23, 28) and port power, potential factor
                 Xi_P (31-33, resolved), learning step (29-30, resolved), energy tank, planner_step.
``blf``          tan-BLF: Y (4), virtual control, barrier term, control force (3, sign-checked: -F_e).
``bfnn``         broad fuzzy neural network regressor and weight laws (5-6).
``panda``        Panda kinematics/Jacobian/gravity from ``robots.panda`` (stdDH), torque map.
``torque_loop``  the inner (torque-mode) sample: tracking error, BLF + BFNN force, torque map,
                 actuator limits and anti-windup.

The block and what it is built from:

``parameters``   the parameter table and its checked reading.
``ports``        the FMI variables in declared order and the port groups the samples use.
``layout``       the flat buffer layouts of the compiled laws.
``compiled``     the planner and inner samples as generated C calls on those buffers.
``state``        the state one sample hands the next (saved and restored as a dict).
``block``        ControllerBlock (ports of docs/interfaces.md), sampled at ``controller.rate``.

Choices where the paper is ambiguous (details in each module's docstring):

* F_e = tissue force on the probe (outward); ``Lambda_R = K_r (F_e - F_d)``; too little force moves
  the probe inward.
* rho along the normal ``(F_d . w)/|F_e|`` (lambda_1 = 0 at F_e = F_d), 1/|rho| clipped at
  ``adapt.inv_rho_max``; basis orthonormal with omega first (Householder, Q^-1 = Q^T), evaluated
  as the equivalent projector form.
* Free space: Xi_P = I via a C1 smoothstep of |F_e| (``f_on - width`` .. ``f_on``) times one of
  |F_d| (0 .. width); in the block ``f_on = force.contact_threshold``. Before first contact the
  planner sees F_e = 0 and F_d = 0 (nominal DS); contact = |F_e| above the threshold (latched).
* Learning: ``Delta Lambda = (F_e - F_d) xi_d_dot^T`` (descent on P_tot); ``adapt.mode = rebase``
  (default, eq. 29 as written) or ``accumulate``; correction norm-clipped (``adapt.correction_max``).
* Energy tank: off by default (``tank.enabled``); scales the planner output by the tank
  availability while P_tot > 0, so ``int P_tot dt <= tank.energy_init``.
* BLF: ``alpha_1 = xi_a_dot - Delta_1 Y``; F_c uses ``-F_e`` (the paper's ``+F_e`` fails the
  Lyapunov check); boundary layer ``tanh(e_2/eps)`` is the default (``blf.sign_mode``).
* BFNN: diagonal D and C estimates, D-law uses alpha_1_dot (the paper writes alpha_1).
* Torque mode: ``tau = J_v^T F_c + J_w^T M_o + N tau_posture + g(q)`` with the model's gravity.
"""
