"""The Panda's joint and Cartesian limits as the real robot enforces them (``robots.panda.LIMITS``).

Checked on every communication step of :class:`plant.block.PandaPlant`:

* commanded joint torque ``|tau_j| <= tau_max_j`` (N m) and torque rate
  ``|tau_j(t) - tau_j(t - T)| / T <= tau_rate_max_j`` (N m/s) over the robot's cycle ``T``
  (:data:`ROBOT_PERIOD_S`), whatever the co-simulation step (:class:`RobotRates`): before the
  first command the arm holds itself against gravity, which the first command's rate is taken
  from;
* joint position ``q_min_j <= q_j <= q_max_j`` (rad), joint velocity ``|qd_j| <= qd_max_j``
  (rad/s) and the tip's Cartesian speed ``|v_tip| <= cartesian_speed_max`` (m/s), on the state
  reached at the end of the step.

``limits.mode``:

* ``reflex`` (default, the robot's behaviour): the first breach stops the arm and fails the run.
  The plant raises a :class:`~cosim.block.BlockError` whose message starts with the master's safety
  form (``safety: robot.tau[6] = 35.2 > max 12 at t=0.123 s; reflex: ...``), which the master
  records as a safety event of the plant (``cosim.master.core``) and reports as the failure reason.
* ``saturate``: the commanded torques are clipped to ``+-tau_max`` and their change per step to
  ``+-tau_rate_max h`` before they are applied; every step with a clip counts towards
  ``limits.time_saturated`` (s). The joint state cannot be clipped without forces the robot does
  not have, so position, velocity and Cartesian-speed breaches are counted in
  ``limits.time_beyond`` (s) and the run continues.

Utilisation outputs (``limits.tau_utilisation[j] = |tau_j| / TAU_MAX[j]`` of the commanded
torque, ``limits.qd_utilisation[j] = |qd_j| / QD_MAX[j]``, written by the plant block) give the
margins the report shows.
"""
from __future__ import annotations

import math
from operator import add

from cosim.block import safety_message
from cosim.ops import PY, scalar_ops
from robots.panda import CONTROL_PERIOD_S, LIMITS

__all__ = ["MODES", "LimitGuard", "Reflex", "TAU_MAX", "QD_MAX", "torque_limits", "state_breached",
           "RobotRates", "ROBOT_PERIOD_S", "CARTESIAN_MAX", "rate_utilisations", "rates_law",
           "N_UTILISATIONS", "SAMPLE_FIELDS", "SAMPLE_SIZE", "split_sample"]

MODES = ("reflex", "saturate")

TAU_MAX = tuple(float(x) for x in LIMITS["tau_max"])
_RATE_MAX = tuple(float(x) for x in LIMITS["tau_rate_max"])
_NO_LOAD = (0.0,) * 7
QD_MAX = tuple(float(x) for x in LIMITS["qd_max"])
_Q_MIN = tuple(float(x) for x in LIMITS["q_min"])
_Q_MAX = tuple(float(x) for x in LIMITS["q_max"])
_V_MAX = float(LIMITS["cartesian_speed_max"])


def torque_limits(tau, prev, h, saturate: bool, o=PY):
    """``(applied, utilisation, acted)`` for commanded joint torques ``tau`` (N m) held over a
    step of ``h`` (s) after ``prev`` (the torques applied on the step before; None: the first
    step, no rate limit), on floats or CasADi symbols. Reflex (``saturate`` False): ``applied`` is
    ``tau`` and ``acted`` 1.0 if a torque ``|tau_j| > tau_max_j`` or a rate
    ``|tau_j - prev_j| / h > tau_rate_max_j`` is beyond its limit. Saturate: ``applied`` is
    ``tau`` clipped to ``+-tau_max`` and to ``prev +- tau_rate_max h``, and ``acted`` 1.0 if a clip
    changed a value. ``utilisation`` is ``|tau_j| / tau_max_j`` of the commanded torque."""
    applied, util = [], []
    acted = 0.0
    for j in range(7):
        x = tau[j]
        lim = TAU_MAX[j]
        util.append(o.fabs(x) / lim)
        if saturate:
            y = o.fmin(lim, o.fmax(-lim, x))
            if prev is not None:
                d = _RATE_MAX[j] * h
                y = o.fmin(prev[j] + d, o.fmax(prev[j] - d, y))
            acted = o.if_else(y != x, 1.0, acted)
            applied.append(y)
        else:
            acted = o.if_else(o.fabs(x) > lim, 1.0, acted)
            if prev is not None:
                acted = o.if_else(o.fabs((x - prev[j]) / h) > _RATE_MAX[j], 1.0, acted)
            applied.append(x)
    return applied, util, acted


def state_breached(q, qd, v_tip, o=PY):
    """1.0 if the joint state ``q`` (rad), ``qd`` (rad/s) or the tip velocity ``v_tip`` (m/s, W)
    is beyond a limit, else 0.0: the conditions :meth:`LimitGuard.state` reports, on floats or
    CasADi symbols (the plant's step kernel evaluates it; the guard then names the breach)."""
    s = o.sqrt(v_tip[0] ** 2 + v_tip[1] ** 2 + v_tip[2] ** 2)
    out = o.if_else(s > _V_MAX, 1.0, 0.0)
    for j in range(7):
        out = o.if_else(q[j] > _Q_MAX[j], 1.0, out)
        out = o.if_else(q[j] < _Q_MIN[j], 1.0, out)
        out = o.if_else(o.fabs(qd[j]) > QD_MAX[j], 1.0, out)
    return out


class Reflex(Exception):
    """A limit breach in reflex mode: ``message`` in the master's safety form."""


def _event(signal, value, bound, t, what):
    return f"{safety_message(signal, value, bound, t)}; reflex: {what}, the arm is stopped"


def _joint_load(applied, load):
    """``applied_j + load_j`` (N m) per joint, or None without a load (the compiled torque law
    sums them itself)."""
    return None if load is None else list(map(add, applied, load))


class LimitGuard:
    """Limit checks and torque saturation of one Panda plant (see the module docstring)."""

    def __init__(self, mode: str, law=None):
        self.mode = mode
        #: ``law(tau, prev, h)`` -> :func:`torque_limits` flattened (applied, utilisation, acted):
        #: the same law compiled (the plant's), or None to evaluate it on floats
        self.law = law
        self.prev: tuple | None = None     # torques applied on the previous step (N m)
        self.time_saturated = 0.0          # s
        self.time_beyond = 0.0             # s
        self.saturated = False             # a clip on the last step

    def get_state(self):
        return (self.prev, self.time_saturated, self.time_beyond, self.saturated)

    def set_state(self, s):
        self.prev, self.time_saturated, self.time_beyond, self.saturated = s

    def torques(self, tau, t: float, h: float, load=None, reference=None, period=None):
        """``(applied, utilisation, total)`` for commanded ``tau`` (N m) over the step
        ``[t, t + h]``: the torques to apply (7-tuple), ``|tau_j| / tau_max_j`` (list) and, given
        a joint ``load`` (N m, 7), ``applied_j + load_j`` (list; else None); raises
        :class:`Reflex` in reflex mode on a torque or torque-rate breach. The rate is taken
        against ``reference``, the torques applied one robot cycle ``period`` (s) before the
        step's end (:meth:`RobotRates.torque_reference`; default the last step's over ``h``).
        ``h = 0`` (initialisation: the inputs held before the first step) checks nothing and clips
        only the torque."""
        prev = self.prev if reference is None else reference
        period = h if period is None else period
        if h <= 0:
            util = [abs(x) / m for x, m in zip(tau, TAU_MAX)]
            applied = (tuple(tau) if self.mode == "reflex"
                       else tuple(min(m, max(-m, x)) for x, m in zip(tau, TAU_MAX)))
            return applied, util, _joint_load(applied, load)
        if self.law is not None and prev is not None:
            y = self.law(tau, prev, period, _NO_LOAD if load is None else load)
            if y[14] or self.saturated:   # a clip or breach now, or a clip flag to clear
                self.account(y[14], tau, prev, t, h, period)
            self.prev = tuple(y[0:7])
            return self.prev, y[7:14], None if load is None else y[15:22]
        applied, util, acted = torque_limits(tau, prev, period, self.mode == "saturate")
        self.account(acted, tau, prev, t, h, period)
        self.prev = tuple(applied)
        return self.prev, util, _joint_load(applied, load)

    def account(self, acted, tau, prev, t, h, period=None) -> None:
        """A step's clip or breach (``acted``, from :func:`torque_limits` of ``tau`` after
        ``prev`` over the robot cycle ``period`` (s; default ``h``), for the step ``[t, t + h]``):
        counted in saturate mode, :class:`Reflex` in reflex mode. Whoever evaluates the compiled
        ``law`` itself calls this when ``acted`` or ``saturated`` is set, then sets ``prev`` to the
        applied torques (a 7-tuple), as :meth:`torques` does."""
        if self.mode == "saturate":
            self.saturated = bool(acted)
            if acted:
                self.time_saturated += h
        elif acted:
            self._reflex(tau, prev, t, h if period is None else period)

    def _reflex(self, tau, prev, t, h):
        """Raise :class:`Reflex` naming the first joint beyond its torque or its torque-rate limit
        (the rate over ``h`` s, the robot's cycle)."""
        for j in range(7):
            x = tau[j]
            if abs(x) > TAU_MAX[j]:
                b = math.copysign(TAU_MAX[j], x)
                raise Reflex(_event(f"robot.tau[{j + 1}]", x, b, t,
                                    f"joint {j + 1} torque {x:.4g} N.m beyond its limit "
                                    f"{TAU_MAX[j]:g} N.m"))
            if prev is not None:
                r = (x - prev[j]) / h
                if abs(r) > _RATE_MAX[j]:
                    raise Reflex(_event(f"robot.tau_rate[{j + 1}]", r, math.copysign(_RATE_MAX[j], r), t,
                                        f"joint {j + 1} torque rate {r:.4g} N.m/s beyond its "
                                        f"limit {_RATE_MAX[j]:g} N.m/s"))

    def state(self, q, qd, v_tip, t: float, h: float) -> None:
        """Check the joint state and tip velocity (m/s, W) reached at ``t``; raises :class:`Reflex`
        in reflex mode, counts ``time_beyond`` in saturate mode. A caller that has evaluated
        :func:`state_breached` may call this only when it says 1.0 (nothing else happens)."""
        bad = None
        for j in range(7):
            if q[j] > _Q_MAX[j] or q[j] < _Q_MIN[j]:
                b = _Q_MAX[j] if q[j] > _Q_MAX[j] else _Q_MIN[j]
                bad = (f"robot.q[{j + 1}]", q[j], b, f"joint {j + 1} position {q[j]:.4g} rad beyond its "
                       f"range [{_Q_MIN[j]:g}, {_Q_MAX[j]:g}] rad")
                break
            if abs(qd[j]) > QD_MAX[j]:
                bad = (f"robot.qd[{j + 1}]", qd[j], math.copysign(QD_MAX[j], qd[j]),
                       f"joint {j + 1} velocity {qd[j]:.4g} rad/s beyond its limit {QD_MAX[j]:g} rad/s")
                break
        if bad is None:
            s = math.sqrt(v_tip[0] ** 2 + v_tip[1] ** 2 + v_tip[2] ** 2)
            if s > _V_MAX:
                bad = ("robot.tip_speed", s, _V_MAX, f"Cartesian speed {s:.4g} m/s beyond its "
                       f"limit {_V_MAX:g} m/s")
        if bad is None:
            return
        if self.mode == "reflex":
            raise Reflex(_event(bad[0], bad[1], bad[2], t, bad[3]))
        self.time_beyond += h


#: s: the robot's control cycle (robots.panda.CONTROL_PERIOD_S); the rates it bounds are taken over it
ROBOT_PERIOD_S = CONTROL_PERIOD_S
_QDD_MAX = tuple(float(x) for x in LIMITS["qdd_max"])
_QDDD_MAX = tuple(float(x) for x in LIMITS["qddd_max"])
_Q_MID = tuple(0.5 * (a + b) for a, b in zip(_Q_MIN, _Q_MAX))
_Q_HALF = tuple(0.5 * (b - a) for a, b in zip(_Q_MIN, _Q_MAX))
#: the Cartesian bounds of the tip (m/s, m/s^2, m/s^3) and the flange's rotation (rad/s, ...)
CARTESIAN_MAX = tuple(float(LIMITS[k]) for k in (
    "cartesian_speed_max", "cartesian_acceleration_max", "cartesian_jerk_max",
    "rotation_speed_max", "rotation_acceleration_max", "rotation_jerk_max"))


class RobotRates:
    """Every limit the Panda publishes, measured on the robot's own cycle whatever the
    co-simulation step (docs/design.md, The robot's limits at its own rate).

    After each step :meth:`record` takes the state at its end: joint angles and rates, the torques
    applied over the step, the tip's velocity and the flange's angular velocity. Against the
    sample one robot cycle (:data:`ROBOT_PERIOD_S`) earlier (the last step's when the step is
    longer), it forms the joint accelerations and jerks, the tip's and the flange's accelerations
    and jerks, and the torque rate ``(tau(t) - tau(t - T)) / T`` the robot's interface checks each
    cycle: a step longer than the cycle changes the torque within one cycle, a shorter one over
    several. :meth:`utilisations` gives each as value / limit (the joint position's as its distance
    from the middle of its range over half the range: 1 at either end).
    """

    def __init__(self, period: float = ROBOT_PERIOD_S, law=None):
        self.period = float(period)
        # a sample this much or more before a time is a robot cycle old (a cycle less rounding)
        self._cycle = self.period * (1.0 - 1e-9)
        self._hist: list[tuple] = []     # (t, qd, tau, v, w, qdd, a, alpha), oldest first
        #: :func:`rate_utilisations` compiled (:func:`rates_law`), or None to evaluate it on floats
        self._law = law
        # a step kernel's input that can hold the last two samples (attach_kernel), and whether it
        # does now instead of _hist: then _t_last, _t_prev (None: no older sample) and _tau_last
        # are the samples' times and the last one's torques
        self._x = None
        self._in_x = False
        self._t_last = self._t_prev = self._tau_last = None

    def attach_kernel(self, x, last: int, older: int) -> None:
        """Let a step kernel carry the history while every step is at least a robot cycle long
        (:meth:`in_kernel`): ``x`` its input (a float64 array), where the last sample starts at
        ``last`` and the one before it at ``older``, each in the order of a history entry without
        its time (:data:`SAMPLE_SIZE` values); the kernel computes :func:`rate_utilisations`
        against the last, and carries the new sample into ``last`` and the last into ``older``."""
        self._x, self._at = x, (slice(last, last + SAMPLE_SIZE), slice(older, older + SAMPLE_SIZE))
        self._in_x = False

    def in_kernel(self, t_end: float) -> bool:
        """Whether the step ending at ``t_end`` takes its rates in the attached step kernel: the
        last sample is then a robot cycle old, so it is the reference :meth:`record` would take.
        Moves the history into the kernel's input or back into the list as the answer changes."""
        if self._in_x:
            if self._t_last <= t_end - self._cycle:
                return True
            self.leave_kernel()
            return False
        if self._x is None:
            return False
        hist = self._hist
        last = hist[-1]
        if not last[0] <= t_end - self._cycle:
            return False
        self._x[self._at[0]] = [x for f in last[1:] for x in f]
        self._t_prev = None
        if len(hist) > 1:
            self._x[self._at[1]] = [x for f in hist[-2][1:] for x in f]
            self._t_prev = hist[-2][0]
        self._t_last, self._tau_last, self._in_x = last[0], last[2], True
        return True

    def step_reference(self, t_end: float) -> tuple:
        """For the step ending at ``t_end``: ``(in_kernel, reference, since)``, that is
        :meth:`in_kernel`, :meth:`torque_reference` and the time (s) from :meth:`last_time` to
        ``t_end``, in one call."""
        if self._in_x and self._t_last <= t_end - self._cycle:
            return True, self._tau_last, t_end - self._t_last
        in_kernel = self.in_kernel(t_end)
        return in_kernel, self.torque_reference(t_end), t_end - self.last_time()

    def kernel_recorded(self, t_end: float, tau) -> None:
        """The attached kernel took the sample at ``t_end`` with the applied torques ``tau`` (N m)."""
        self._t_prev, self._t_last, self._tau_last = self._t_last, t_end, tau

    def last_time(self) -> float:
        """The time (s) of the newest sample."""
        return self._t_last if self._in_x else self._hist[-1][0]

    def leave_kernel(self) -> None:
        """The history back in the list (before a step that does not go through the kernel)."""
        if self._in_x:
            self._hist, self._in_x = self._listed(), False

    def _listed(self) -> list[tuple]:
        """The history the kernel holds, as :meth:`record` would have kept it."""
        def entry(t, f):
            return (t, *map(tuple, split_sample(f)))
        last = entry(self._t_last, self._x[self._at[0]].tolist())
        if self._t_prev is None:
            return [last]
        return [entry(self._t_prev, self._x[self._at[1]].tolist()), last]

    def get_state(self):
        return [tuple(e) for e in (self._listed() if self._in_x else self._hist)]

    def set_state(self, s) -> None:
        self._hist = [tuple(e) for e in s]
        self._in_x = False

    def start(self, t: float, qd, tau, v, w) -> None:
        """The state at the start: at rest or moving, with no acceleration known yet."""
        z7, z3 = (0.0,) * 7, (0.0, 0.0, 0.0)
        self._hist = [(t, tuple(qd), tuple(tau), tuple(v), tuple(w), z7, z3, z3)]
        self._in_x = False

    def torque_reference(self, t_end: float):
        """The torques applied one robot cycle before ``t_end`` (N m): those of the newest sample
        at least a cycle older, the start's if there is none."""
        if self._in_x:
            if self._t_last <= t_end - self._cycle:
                return self._tau_last
            self.leave_kernel()
        for e in reversed(self._hist):
            if e[0] <= t_end - self._cycle:
                return e[2]
        return self._hist[0][2]

    def record(self, t: float, q, qd, tau, v, w) -> list[float]:
        """The utilisations at ``t`` (see :meth:`utilisations`) after a step ending there."""
        self.leave_kernel()
        hist = self._hist
        old = t - self._cycle
        ref = hist[-1]
        for e in reversed(hist):          # the newest sample at least one cycle old
            if e[0] <= old:
                ref = e
                break
        t0, qd0, tau0, v0, w0, qdd0, a0, al0 = ref
        if self._law is not None:         # rate_utilisations compiled: one C call
            y = self._law(q, qd, tau, v, w, qd0, tau0, v0, w0, qdd0, a0, al0, t - t0, self.period)
            out, qdd, a, alpha = y[:_N_UTIL], tuple(y[_N_UTIL:_N_UTIL + 7]), tuple(y[-6:-3]), tuple(y[-3:])
        else:
            out, qdd, a, alpha = rate_utilisations(q, qd, tau, v, w, ref[1:], t - t0, self.period)
        hist.append((t, tuple(qd), tuple(tau), tuple(v), tuple(w), qdd, a, alpha))
        while len(hist) > 2 and hist[1][0] <= old:
            hist.pop(0)                   # keep one sample older than a cycle
        return out

    @staticmethod
    def utilisations(q, qdd, jerk, rate, cartesian, o=PY) -> list[float]:
        """``[*position(7), *acceleration(7), *jerk(7), *torque rate(7), tip velocity, tip
        acceleration, tip jerk, rotation velocity, rotation acceleration, rotation jerk]``, each
        value / limit (``robots.panda.LIMITS``), on floats or CasADi symbols."""
        out = [o.fabs(q[j] - _Q_MID[j]) / _Q_HALF[j] for j in range(7)]
        out += [o.fabs(qdd[j]) / _QDD_MAX[j] for j in range(7)]
        out += [o.fabs(jerk[j]) / _QDDD_MAX[j] for j in range(7)]
        out += [o.fabs(rate[j]) / _RATE_MAX[j] for j in range(7)]
        out += [o.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]) / m for x, m in zip(cartesian, CARTESIAN_MAX)]
        return out


#: how many utilisations :meth:`RobotRates.utilisations` returns
_N_UTIL = 4 * 7 + len(CARTESIAN_MAX)
N_UTILISATIONS = _N_UTIL
#: the sizes of one history sample's fields without its time: qd, tau, v, w, qdd, a, alpha
SAMPLE_FIELDS = (7, 7, 3, 3, 7, 3, 3)
#: how many values one history sample holds without its time
SAMPLE_SIZE = sum(SAMPLE_FIELDS)


def split_sample(f) -> tuple:
    """The fields of one flat history sample ``f`` (:data:`SAMPLE_FIELDS`, any sliceable: a list
    or a CasADi column), each a slice of it."""
    out, i = [], 0
    for n in SAMPLE_FIELDS:
        out.append(f[i:i + n])
        i += n
    return tuple(out)


def rate_utilisations(q, qd, tau, v, w, ref, dt, period, o=PY):
    """``(utilisations, qdd, a, alpha)`` at the end of a step: joint angles ``q`` (rad), rates
    ``qd`` (rad/s), applied torques ``tau`` (N m), tip velocity ``v`` (m/s, W), flange angular
    velocity ``w`` (rad/s, W), against the sample ``ref = (qd0, tau0, v0, w0, qdd0, a0, alpha0)``
    ``dt`` (s) earlier; the torque rate over the robot's cycle ``period`` (s). The joint
    accelerations ``qdd``, the tip's ``a`` and the flange's ``alpha`` are the next sample's
    reference. On floats or CasADi symbols."""
    qd0, tau0, v0, w0, qdd0, a0, al0 = ref
    qdd = tuple((qd[j] - qd0[j]) / dt for j in range(7))
    a = tuple((v[i] - v0[i]) / dt for i in range(3))
    alpha = tuple((w[i] - w0[i]) / dt for i in range(3))
    jerk = tuple((qdd[j] - qdd0[j]) / dt for j in range(7))
    cj = tuple((a[i] - a0[i]) / dt for i in range(3))
    rj = tuple((alpha[i] - al0[i]) / dt for i in range(3))
    rate = tuple((tau[j] - tau0[j]) / period for j in range(7))
    return RobotRates.utilisations(q, qdd, jerk, rate, (v, a, cj, w, alpha, rj), o), qdd, a, alpha


def rates_law():
    """:func:`rate_utilisations` compiled: ``law(q, qd, tau, v, w, qd0, tau0, v0, w0, qdd0, a0,
    alpha0, dt, period)`` -> ``[*utilisations, *qdd, *a, *alpha]`` (47 floats), or None without a
    C compiler (:class:`RobotRates` then evaluates the law on floats)."""
    import functools
    from pathlib import Path

    import casadi as ca

    from cosim.codegen import fast_function, flat_function

    def law(q, qd, tau, v, w, qd0, tau0, v0, w0, qdd0, a0, al0, dt, period):
        out, qdd, a, alpha = rate_utilisations(q, qd, tau, v, w, (qd0, tau0, v0, w0, qdd0, a0, al0),
                                               dt, period, scalar_ops(q))
        return ca.vertcat(*out, *qdd, *a, *alpha)

    here = Path(__file__).resolve().parent
    shapes = [(n, 1) for n in (7, 7, 7, 3, 3, 7, 7, 3, 3, 7, 3, 3, 1, 1)]
    ff = fast_function(("plant_robot_rates",), lambda: flat_function("plant_robot_rates", law, shapes),
                       sources=(here / "limits.py", here.parent / "robots", here.parent / "cosim" / "ops.py"))
    if ff.backend != "c":
        return None
    return functools.partial(ff.fill_call, 0, _N_UTIL + 13)
