"""Backend-generic math: one law, evaluated on NumPy floats/arrays or on CasADi symbols.

Every law of the plant's and the controller's is written once against the small namespace returned by
:func:`ops`. On NumPy inputs vectors are 1-D arrays of shape ``(n,)`` and matrices ``(n, m)``; on
CasADi inputs (``SX``/``MX``/``DM``) vectors are columns ``(n, 1)``. Elementwise ``+ - * /`` and
indexing ``x[i]`` behave the same on both, so a law only needs the functions below for products,
nonlinearities and guards. The CasADi stability analysis linearises exactly the code that runs.

Guards use ``if_else``/``fmax``/``fmin``; both branches of a CasADi ``if_else`` are evaluated, so
every branch is written to be finite everywhere (denominators floored with ``fmax``).
"""
from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import math

import casadi as ca
import numpy as np

__all__ = ["ops", "scalar_ops", "is_symbolic", "NP", "CA", "PY", "to_numpy"]

_CA_TYPES = (ca.SX, ca.MX, ca.DM)


def is_symbolic(*xs: Any) -> bool:
    """True if any argument (or element of a list/tuple argument) is a CasADi type."""
    for x in xs:
        if isinstance(x, _CA_TYPES):
            return True
        if isinstance(x, (list, tuple)) and any(isinstance(e, _CA_TYPES) for e in x):
            return True
    return False


def _np_if_else(c, a, b):
    r = np.where(c, a, b)
    return r[()] if r.ndim == 0 else r


def _np_vec(x):
    return np.asarray(x, dtype=float).reshape(-1)


def _np_mat(x):
    return np.atleast_2d(np.asarray(x, dtype=float))


NP = SimpleNamespace(
    name="numpy",
    vec=_np_vec, mat=_np_mat,
    sqrt=np.sqrt, sin=np.sin, cos=np.cos, tan=np.tan, tanh=np.tanh, exp=np.exp,
    fabs=np.abs, sign=np.sign, fmax=np.maximum, fmin=np.minimum, if_else=_np_if_else,
    dot=lambda a, b: float(np.dot(a, b)),
    outer=np.outer,
    mv=lambda A, x: A @ x, mm=lambda A, B: A @ B, T=lambda A: A.T,
    eye=lambda n: np.eye(n), zeros=lambda n: np.zeros(n), zeros2=lambda n, m: np.zeros((n, m)),
    diag=lambda v: np.diag(_np_vec(v)),
    vertcat=lambda *xs: np.array([float(x) if np.ndim(x) == 0 else x for x in xs], dtype=float).reshape(-1),
    matrix=lambda rows: np.array(rows, dtype=float),
    hcat=lambda cols: np.column_stack(cols), vcat_rows=lambda rows: np.vstack(rows),
    sumsqr=lambda A: float(np.sum(np.asarray(A) ** 2)),
    solve=np.linalg.solve,
    sum=lambda x: float(np.sum(x)),
)


def _ca_vec(x):
    if isinstance(x, _CA_TYPES):
        return x if x.shape[1] == 1 else ca.reshape(x, x.numel(), 1)
    if isinstance(x, (list, tuple)) and any(isinstance(e, _CA_TYPES) for e in x):
        return ca.vertcat(*x)
    return ca.DM(np.asarray(x, dtype=float).reshape(-1, 1))


def _ca_mat(x):
    if isinstance(x, _CA_TYPES):
        return x
    return ca.DM(np.atleast_2d(np.asarray(x, dtype=float)))


def _ca_matrix(rows):
    return ca.vertcat(*[ca.horzcat(*r) for r in rows])


CA = SimpleNamespace(
    name="casadi",
    vec=_ca_vec, mat=_ca_mat,
    sqrt=ca.sqrt, sin=ca.sin, cos=ca.cos, tan=ca.tan, tanh=ca.tanh, exp=ca.exp,
    fabs=ca.fabs, sign=ca.sign, fmax=ca.fmax, fmin=ca.fmin, if_else=ca.if_else, floor=ca.floor,
    dot=ca.dot,
    outer=lambda a, b: ca.mtimes(a, b.T),
    mv=ca.mtimes, mm=ca.mtimes, T=lambda A: A.T,
    eye=lambda n: ca.DM.eye(n), zeros=lambda n: ca.DM.zeros(n, 1), zeros2=lambda n, m: ca.DM.zeros(n, m),
    diag=lambda v: ca.diag(_ca_vec(v)),
    vertcat=lambda *xs: ca.vertcat(*xs),
    matrix=_ca_matrix,
    hcat=lambda cols: ca.horzcat(*cols), vcat_rows=lambda rows: ca.vertcat(*rows),
    sumsqr=ca.sumsqr,
    solve=ca.solve,
    sum=ca.sum1,
)


def _py_if_else(c, a, b):
    return a if c else b


#: scalar laws on plain Python floats (math's functions; both values of an ``if_else`` are already
#: computed, as in CasADi), for laws called many times per step where NumPy's per-call cost dominates
PY = SimpleNamespace(
    name="python",
    sqrt=math.sqrt, sin=math.sin, cos=math.cos, exp=math.exp, atan2=math.atan2, hypot=math.hypot,
    fabs=abs, floor=math.floor,
    fmin=min, fmax=max, if_else=_py_if_else,
)

# the scalar functions the PY namespace offers, on CasADi symbols
CA.atan2 = ca.atan2
CA.hypot = ca.hypot


def scalar_ops(*xs: Any) -> SimpleNamespace:
    """:data:`CA` if any argument is a CasADi type, else :data:`PY` (plain floats)."""
    return CA if is_symbolic(*xs) else PY


def ops(*xs: Any) -> SimpleNamespace:
    """The namespace for the given arguments: :data:`CA` if any is a CasADi type, else :data:`NP`."""
    return CA if is_symbolic(*xs) else NP


def to_numpy(x: Any) -> np.ndarray:
    """A CasADi DM (or anything array-like) as a NumPy array; column vectors become 1-D."""
    a = np.array(ca.DM(x)) if isinstance(x, _CA_TYPES) else np.asarray(x, dtype=float)
    if a.ndim == 2 and a.shape[1] == 1:
        a = a[:, 0]
    return a
