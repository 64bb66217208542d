"""Buffer layouts of the compiled laws: the one list of (name, shape) per buffer from which
:func:`cosim.codegen.flat_function` builds the law and from which the block reads its offsets."""
from __future__ import annotations

__all__ = ["FlatLayout", "inner_layouts", "PLANNER_IN", "PLANNER_OUT"]


class FlatLayout:
    """Where each named matrix lies in a flat buffer that packs them one after another in row-major
    order, as :func:`cosim.codegen.flat_function` packs its input and output.

    ``layout[name]`` is the slice of one entry, ``layout.index(name)`` the position of a scalar,
    ``layout.span(first, last)`` the slice from ``first`` through ``last``, ``layout.shape(name)``
    the entry's (rows, columns); ``shapes`` is the list ``flat_function`` takes.
    """

    def __init__(self, entries: list[tuple[str, tuple[int, int]]]):
        self.shapes = [shape for _, shape in entries]
        self._shapes = dict(entries)
        self._slices: dict[str, slice] = {}
        o = 0
        for name, (r, c) in entries:
            self._slices[name] = slice(o, o + r * c)
            o += r * c
        self.size = o

    def __getitem__(self, name: str) -> slice:
        return self._slices[name]

    def shape(self, name: str) -> tuple[int, int]:
        return self._shapes[name]

    def index(self, name: str) -> int:
        s = self._slices[name]
        if s.stop - s.start != 1:
            raise ValueError(f"{name}: not a scalar entry")
        return s.start

    def span(self, first: str, last: str) -> slice:
        return slice(self._slices[first].start, self._slices[last].stop)


def inner_layouts(n_features: int) -> tuple[FlatLayout, FlatLayout]:
    """Input and output of the compiled inner sample (:func:`controller.torque_loop.inner_law`: its
    arguments and results, in order, with ``F_corr``, the correction the reading ``F_e`` takes
    before the law, N W, after the planner's held state)."""
    W = (n_features, 3)
    vin = FlatLayout([("xi", (3, 1)), ("xi_dot", (3, 1)), ("F_e", (3, 1)), ("q", (7, 1)), ("qd", (7, 1)),
                      ("dt", (1, 1)), ("xi_a_k", (3, 1)), ("xa_dot", (3, 1)), ("xa_ddot", (3, 1)),
                      ("F_corr", (3, 1)), ("xi0", (3, 1)), ("R_d", (3, 3)), ("W_D", W), ("W_C", W),
                      ("W_G", W), ("tau_prev", (7, 1))])
    vout = FlatLayout([("e1", (3, 1)), ("margin", (1, 1)), ("F_c", (3, 1)), ("tau", (7, 1)),
                       ("clip", (1, 1)), ("W_D", W), ("W_C", W), ("W_G", W)])
    return vin, vout


#: input of the compiled planner sample (``planner_flat`` of :mod:`controller.compiled`: its
#: arguments, in order)
PLANNER_IN = FlatLayout([("xi_a", (3, 1)), ("F_e", (3, 1)), ("F_d", (3, 1)), ("corr", (3, 3)),
                         ("E", (1, 1)), ("xi_dot", (3, 1)), ("F_meas", (3, 1)), ("v_max", (1, 1))])
#: output of the compiled planner sample (``planner_flat``'s results, in order)
PLANNER_OUT = FlatLayout([("xa_dot", (3, 1)), ("lambda_norm", (1, 1)), ("corr", (3, 3)),
                          ("P_ref", (1, 1)), ("P_star", (1, 1)), ("P_tot", (1, 1)), ("E_next", (1, 1)),
                          ("a", (1, 1)), ("port_power", (1, 1))])
