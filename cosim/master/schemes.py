"""The coupling schemes' names, defined once: the scenario schema, the command line, the master
and the stability analysis all check a name here, so a scheme one of them does not know is an
input error everywhere instead of a silent fallback.

* ``jacobi``: every due component gets its inputs from the outputs as they were before anyone
  steps (each coupled signal one communication step late);
* ``gauss-seidel``: due components step one after another in the system's order, each seeing
  what its predecessors produced in this step.
"""
from __future__ import annotations

from cosim.errors import InputError

__all__ = ["JACOBI", "GAUSS_SEIDEL", "SCHEMES", "DEFAULT_SCHEME", "check_scheme"]

JACOBI = "jacobi"
GAUSS_SEIDEL = "gauss-seidel"
#: every coupling scheme the master runs, in the order the documentation lists them
SCHEMES: tuple[str, ...] = (JACOBI, GAUSS_SEIDEL)
DEFAULT_SCHEME = GAUSS_SEIDEL


def check_scheme(name, where: str = "master") -> str:
    """``name`` if it is one of :data:`SCHEMES`, else :class:`InputError` naming ``where``."""
    if name not in SCHEMES:
        raise InputError(f"{where}: unknown coupling scheme {name!r}; expected {' or '.join(SCHEMES)}")
    return name
