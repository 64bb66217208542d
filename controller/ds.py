"""Library of nominal dynamical systems ``xi_d_dot = f(xi)`` (paper eq. 7), backend generic.

All fields map a position ``xi`` (m, frame W, 3-vector) to a desired velocity (m/s, W). Planar
fields act in the plane given by ``axes`` (default x-y, the paper's xi(1), xi(2)); the remaining
component of the velocity is zero.

Built-ins (see :data:`REGISTRY`):

``ds1``          eq. 34: ``[-x, -y]``
``ds2``          eq. 35: ``[-x, -x cos(x) - y]``
``limit_cycle``  eq. 37-38 as a proper vector field in polar coordinates about ``center``:
                 ``r_dot = -K_a (r - r0)``, ``theta_dot = const`` converted to Cartesian velocity.
                 (The paper's eq. 37 writes a position as the velocity; this is the field that
                 produces the described limit cycle of radius r0.)
``line``         eq. 40: ``-Q (xi - xi_g)``, Q = diag(Q) (1/s).

Plug-ins: :func:`resolve` accepts a registry name or ``"package.module:function"``; a plug-in is
called as ``function(xi, params)`` with ``params`` the dict of ``ds.*`` parameters (see
:func:`make_field`) and must use :func:`cosim.ops.ops` to stay CasADi compatible.
"""
from __future__ import annotations

import importlib
from typing import Any, Callable, Sequence

from cosim.ops import ops

__all__ = ["ds1", "ds2", "limit_cycle", "straight_line", "REGISTRY", "register", "resolve",
           "make_field"]

_AXES = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}


def _planar(o, a, b, vx, vy):
    comps = [0.0, 0.0, 0.0]
    comps[a], comps[b] = vx, vy
    if o.name == "numpy":
        return o.vertcat(*comps)
    return o.vertcat(*comps)


def ds1(xi, axes: Sequence[int] = (0, 1)):
    """Eq. 34: ``xi_d_dot = -xi`` in the plane ``axes`` (m/s)."""
    o = ops(xi)
    xi = o.vec(xi)
    a, b = axes
    return _planar(o, a, b, -xi[a], -xi[b])


def ds2(xi, axes: Sequence[int] = (0, 1)):
    """Eq. 35: ``[-x, -x cos(x) - y]`` in the plane ``axes`` (m/s)."""
    o = ops(xi)
    xi = o.vec(xi)
    a, b = axes
    return _planar(o, a, b, -xi[a], -xi[a] * o.cos(xi[a]) - xi[b])


def limit_cycle(xi, center, K_a: float = 4.0, r0: float = 0.25, theta_dot: float = 0.5,
                axes: Sequence[int] = (0, 1), r_eps: float = 1e-9):
    """Eq. 37-38 as a vector field about ``center`` (m) in the plane ``axes``.

    ``dx = xi - center``, ``r = |dx|``; ``r_dot = -K_a (r - r0)`` (K_a in 1/s, r0 in m),
    ``theta_dot`` (rad/s, counter-clockwise positive). Cartesian velocity::

        v = r_dot * dx / r + theta_dot * [-dy, dx]

    ``r`` is floored with ``sqrt(r^2 + r_eps^2)`` so the field is finite at the centre.
    """
    o = ops(xi, center)
    xi, c = o.vec(xi), o.vec(center)
    a, b = axes
    dx, dy = xi[a] - c[a], xi[b] - c[b]
    r = o.sqrt(dx * dx + dy * dy + r_eps * r_eps)
    rdot = -K_a * (r - r0)
    return _planar(o, a, b, rdot * dx / r - theta_dot * dy, rdot * dy / r + theta_dot * dx)


def straight_line(xi, goal, Q):
    """Eq. 40: ``xi_d_dot = -diag(Q) (xi - goal)`` (Q in 1/s, goal in m)."""
    o = ops(xi, goal, Q)
    return -o.vec(Q) * (o.vec(xi) - o.vec(goal))


def _mk_ds1(p):
    ax = _AXES[p.get("plane", "xy")]
    return lambda xi: ds1(xi, ax)


def _mk_ds2(p):
    ax = _AXES[p.get("plane", "xy")]
    return lambda xi: ds2(xi, ax)


def _mk_cycle(p):
    ax = _AXES[p.get("plane", "xy")]
    return lambda xi: limit_cycle(xi, p["center"], p["K_a"], p["r0"], p["theta_dot"], ax)


def _mk_line(p):
    return lambda xi: straight_line(xi, p["goal"], p["Q"])


#: name -> factory(params) -> f(xi)
REGISTRY: dict[str, Callable[[dict], Callable]] = {
    "ds1": _mk_ds1, "ds2": _mk_ds2, "limit_cycle": _mk_cycle, "line": _mk_line,
}


def register(name: str, factory: Callable[[dict], Callable]) -> None:
    """Add a field factory ``factory(params) -> f(xi)`` under ``name``."""
    REGISTRY[name] = factory


def resolve(kind: str) -> Callable[[dict], Callable]:
    """Factory for a registry name or a ``"module:function"`` plug-in (called ``function(xi, params)``)."""
    if kind in REGISTRY:
        return REGISTRY[kind]
    if ":" in kind:
        mod, fn = kind.split(":", 1)
        try:
            func = getattr(importlib.import_module(mod), fn)
        except (ImportError, AttributeError) as exc:
            raise ValueError(f"ds.kind: cannot import plug-in {kind!r}: {exc}") from None
        return lambda p: (lambda xi: func(xi, p))
    raise ValueError(f"ds.kind: unknown field {kind!r} (known: {sorted(REGISTRY)} or 'module:function')")


def make_field(kind: str, params: dict[str, Any]) -> Callable:
    """``f(xi)`` for ``kind`` with ``params`` (keys: plane, center, K_a, r0, theta_dot, goal, Q)."""
    if params.get("plane", "xy") not in _AXES:
        raise ValueError(f"ds.plane: unknown plane {params.get('plane')!r} (xy, xz, yz)")
    return resolve(kind)(params)
