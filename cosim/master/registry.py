"""Which algorithm runs an experiment: the coupling scheme's algorithm on a fixed step, or the
adaptive step over it. A new algorithm is its module, its name in :mod:`cosim.master.schemes` and
its entry in :data:`ALGORITHMS`."""
from __future__ import annotations

from typing import Any

from cosim.master.adaptive import Adaptive
from cosim.master.algorithm import Algorithm
from cosim.master.fixed_step import GaussSeidel, Jacobi
from cosim.master.schemes import GAUSS_SEIDEL, JACOBI, check_scheme

__all__ = ["ALGORITHMS", "algorithm_for"]

#: scheme name -> the fixed-step algorithm of that coupling
ALGORITHMS: dict[str, type[Algorithm]] = {JACOBI: Jacobi, GAUSS_SEIDEL: GaussSeidel}


def algorithm_for(scheme: str, adaptive: Any = None) -> Algorithm:
    """The algorithm of an experiment: the coupling ``scheme`` (an unknown one is an
    :class:`~cosim.errors.InputError`) on a fixed step, or with an ``adaptive`` specification
    (:class:`cosim.scenario.schema.AdaptiveSpec`, enabled) the adaptive step over its exchange."""
    coupling = ALGORITHMS[check_scheme(scheme, "master")]()
    return coupling if adaptive is None else Adaptive(adaptive, coupling)
