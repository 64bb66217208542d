"""The controller's two samples as generated C calls on flat buffers (docs/design.md, "How
performance is measured"): the inner sample (:func:`controller.torque_loop.inner_law`) and the
planner sample (the DS field, :func:`controller.laws.planner_step` and the port power).

Each is the law the NumPy path runs, traced once on CasADi symbols (:func:`cosim.codegen.flat_function`)
and compiled through :func:`cosim.codegen.fast_function`, cached by the laws' sources and the
parameters. The buffers' layouts are those of :mod:`controller.layout`.
"""
from __future__ import annotations

import struct
from operator import itemgetter
from pathlib import Path
from typing import Any, Callable

import numpy as np

from cosim.codegen import fast_function, flat_function
from cosim.ops import ops

from controller import laws
from controller.layout import PLANNER_IN, PLANNER_OUT, FlatLayout

__all__ = ["law_key", "check_inner_layout", "CompiledInnerSample", "CompiledPlannerSample"]

#: what the compiled laws are written in (their on-disk cache is keyed by these sources)
_SOURCES = (Path(__file__).resolve().parent, Path(__file__).resolve().parents[1] / "robots")
#: DS fields defined in controller.ds (compiled planners of these may be indexed on disk; a
#: plug-in field's code lies outside the sources the index is keyed by)
_BUILTIN_FIELDS = frozenset({"ds1", "ds2", "limit_cycle", "line"})
#: the state that lives in the input buffer once synced (the state's arrays become views of it)
_CARRIED = ("W_D", "W_C", "W_G", "tau_prev")

_planner_xa_dot = PLANNER_OUT["xa_dot"]
_planner_corr = PLANNER_OUT["corr"]
_planner_scalars = itemgetter(*(PLANNER_OUT.index(k) for k in (
    "lambda_norm", "P_ref", "P_star", "P_tot", "E_next", "a", "port_power")))


def law_key(P: dict[str, Any], n_features: int, T: float, T_inner: float) -> tuple:
    """The compiled laws' cache key: every parameter (as the exact repr of Python floats, which
    round-trips where NumPy's array repr does not), the BFNN feature count and both periods (s)."""
    return (repr(sorted((k, repr(v.tolist() if isinstance(v, np.ndarray) else v))
                        for k, v in P.items() if k != "_field")), n_features, T, T_inner)


def check_inner_layout(layout_in: FlatLayout, layout_out: FlatLayout, n_inputs: int, n_outputs: int) -> None:
    """Raise AssertionError unless the inner sample's buffers start with its ``n_inputs`` port values
    followed by ``dt``, and its outputs from ``e1`` to ``clip`` are ``n_outputs`` values
    (:data:`controller.ports.INNER_INPUTS`, :data:`controller.ports.INNER_OUTPUTS`)."""
    x_inputs = layout_in.span("xi", "qd")
    y_outputs = layout_out.span("e1", "clip")
    if (n_inputs != x_inputs.stop - x_inputs.start or n_outputs != y_outputs.stop - y_outputs.start
            or x_inputs.start != 0 or layout_in.index("dt") != x_inputs.stop):
        raise AssertionError("controller: INNER_INPUTS/INNER_OUTPUTS do not match the inner layout")


class CompiledInnerSample:
    """The inner sample as one call: the port inputs and ``dt`` in, the outputs straight into the
    block's values, the new BFNN weights and torques carried into the input the next sample starts
    from.

    ``call(values, 0, 0, inputs, dt)`` runs one sample; ``x`` is the input buffer, ``held`` the
    slice of the planner's held state in it (``xi_a_k``, ``xa_dot``, ``xa_ddot``), ``views`` whether
    the state's weights and torques are views of ``x`` (:meth:`sync` makes them so). The reading's
    correction (:meth:`set_correction`) is added to the measured force inside the call.
    """

    def __init__(self, key: tuple, inner: Callable, layout_in: FlatLayout, layout_out: FlatLayout,
                 output_runs: list[tuple[slice, int, int]], compile_c: bool):
        def corrected(xi, xi_dot, F_e, q, qd, dt, xi_a_k, xa_dot, xa_ddot, F_corr, *rest):
            return inner(xi, xi_dot, F_e + F_corr, q, qd, dt, xi_a_k, xa_dot, xa_ddot, *rest)

        self.fast = fast_function(("inner",) + key,
                                  lambda: flat_function("cosim_inner", corrected, layout_in.shapes),
                                  compile_c, sources=_SOURCES)
        self.x = self.fast.x
        self.held = layout_in.span("xi_a_k", "xa_ddot")
        self.views = False
        self._layout = layout_in
        self._rotation = layout_in["R_d"]
        self._correction_slice = layout_in["F_corr"]
        self._correction = None     # the correction in the buffer (set_correction skips a repeat)
        # the planner's writes into the buffer, each one struct pack into its bytes: NumPy's
        # assignment of a tuple to a slice costs more than the values' own arithmetic
        self._bytes = memoryview(self.x).cast("B")
        self._put_held, self._put_rotation, self._put_correction = (
            _packer(sl) for sl in (self.held, self._rotation, self._correction_slice))
        weights_in, tau_in = layout_in.span("W_D", "W_G"), layout_in["tau_prev"]
        weights_out, tau_out = layout_out.span("W_D", "W_G"), layout_out["tau"]
        y0 = layout_out.span("e1", "clip").start
        #: ``(y_from, y_to, x_at)``: the weights and torques carried into the next sample's input
        self.carry = ((weights_out.start, weights_out.stop, weights_in.start),
                      (tau_out.start, tau_out.stop, tau_in.start))
        #: ``(to, y_from, y_to)``: the outputs written into the block's values
        self.runs = tuple((dst.start, y0 + a, y0 + b) for dst, a, b in output_runs)
        self.call = self.fast.into(self.carry, self.runs)

    def set_correction(self, c) -> None:
        """What the reading takes before the law (N, W: :meth:`controller.tare.Tare.correction`),
        held until it is set again. A zero is set as -0.0, the one value whose sum leaves every
        reading as it is, as the block leaves a reading it has no correction for."""
        c = tuple(c)
        if c != self._correction:
            put, at = self._put_correction
            put(self._bytes, at, *(x if x != 0.0 else -0.0 for x in c))
            self._correction = c

    def set_orientation(self, R) -> None:
        """The held orientation ``R_d`` (3 rows of 3 floats, W) into the input buffer."""
        put, at = self._put_rotation
        put(self._bytes, at, *R[0], *R[1], *R[2])

    def set_held(self, xi_a_k, xa_dot, xa_ddot) -> None:
        """The planner's held state into the input buffer: the reference at the last planner
        sample (m, W), its velocity (m/s) and its finite-difference acceleration (m/s^2)."""
        put, at = self._put_held
        put(self._bytes, at, *xi_a_k, *xa_dot, *xa_ddot)

    def sync(self, st) -> None:
        """Copy the planner-held state of ``st`` (a :class:`controller.state.ControllerState`) into
        the input buffer and make its BFNN weights and torques views of it (after initialisation,
        a planner sample or a state restore); nothing before the first planner sample."""
        if st.xi0 is None:
            return
        x, L = self.x, self._layout
        x[L["xi_a_k"]], x[L["xa_dot"]], x[L["xa_ddot"]], x[L["xi0"]] = st.xi_a_k, st.xa_dot, st.xa_ddot, st.xi0
        self.set_orientation(st.R_d)
        if self.views:
            return
        self.views = True
        for k in _CARRIED:
            W = getattr(st, k)
            if not (isinstance(W, np.ndarray) and W.base is x):
                view = x[L[k]].reshape(L.shape(k) if k != "tau_prev" else (7,))
                view[...] = W
                setattr(st, k, view)


def _packer(sl: slice):
    """``(pack_into, byte offset)`` writing float64s over the buffer's slice ``sl`` (step 1)."""
    if sl.step not in (None, 1) or sl.start is None or sl.stop is None:
        raise ValueError(f"controller: a buffer slice {sl} is not a contiguous run")
    return struct.Struct(f"={sl.stop - sl.start}d").pack_into, 8 * sl.start


class CompiledPlannerSample:
    """The planner sample (field, :func:`controller.laws.planner_step`, port power) as one C call.

    Built only as C code: the in-memory CasADi Function's call costs more than the NumPy path.
    """

    def __init__(self, fast):
        self.fast = fast

    @classmethod
    def build(cls, P: dict[str, Any], key: tuple, planner_law: Callable,
              compile_c: bool) -> "CompiledPlannerSample | None":
        """The compiled planner of ``planner_law(f, F_e, F_d, corr, E, v_max)`` on the field
        ``P["_field"]``; None without a C build, or for a plug-in field that cannot take CasADi
        symbols (which then stays NumPy)."""
        if not compile_c:
            return None
        field = P["_field"]

        def planner_flat(xi_a, F_e, F_d, corr, E, xi_dot, F_meas, v_max):
            xa_dot, Lam, corr1, _LR, _Xi, P_ref, P_star, P_tot, E_next, a = planner_law(
                field(xi_a), F_e, F_d, corr, E, v_max)
            o = ops(Lam)
            return (xa_dot, o.sqrt(o.sumsqr(Lam)), corr1, P_ref, P_star, P_tot, E_next, a,
                    laws.port_power(xi_dot, F_meas))

        try:
            fast = fast_function(("planner", P["ds.kind"]) + key, lambda: flat_function(
                "cosim_planner", planner_flat, PLANNER_IN.shapes), compile_c,
                persist=P["ds.kind"] in _BUILTIN_FIELDS, sources=_SOURCES)
        except Exception:   # noqa: BLE001 - a plug-in field that cannot take CasADi symbols
            return None
        return cls(fast) if fast.backend == "c" else None

    def step(self, xi_a, F_e, F_d, corr, E: float, xi_dot, F_meas, v_max: float) -> tuple:
        """One planner evaluation: ``(xi_a_dot, |Lambda_P|, corr, P_ref, P_star, P_tot, E_next, a,
        port_power)`` (the fields of :class:`controller.state.PlannerStepResult`); the inputs in the
        order of :data:`controller.layout.PLANNER_IN` (``corr`` 3 x 3 row by row, 9 floats; ``E`` J,
        ``v_max`` m/s)."""
        fast = self.fast
        yl = fast.fill_call(0, fast.y.size, xi_a, F_e, F_d, corr, float(E), xi_dot, F_meas, float(v_max))
        lam_norm, P_ref, P_star, P_tot, E_next, a, pp = _planner_scalars(yl)
        return (yl[_planner_xa_dot], lam_norm, tuple(yl[_planner_corr]), P_ref, P_star, P_tot, E_next, a, pp)
