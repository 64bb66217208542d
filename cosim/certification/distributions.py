"""A parsed distribution (:class:`cosim.scenario.uncertainty.Distribution`) as numbers: its
inverse CDF, the box a falsification searches (docs/design.md, Certification) and the text a value
takes on a ``--set``.

Every sample is drawn by inversion, ``value = ppf(u)`` of a uniform ``u``, so one stream of uniforms
gives the same population whatever the distributions, and a quasi-random design (Saltelli) is the
same map applied to its points.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from cosim.scenario.uncertainty import Distribution

__all__ = ["ppf", "box", "from_box", "to_box", "set_text", "TAIL"]

#: the quantiles that bound an unbounded distribution's falsification box (0.1 % in each tail)
TAIL = 0.001


def _frozen(d: Distribution):
    from scipy import stats

    if d.kind == "normal":
        return stats.norm(d.args[0], d.args[1])
    if d.kind == "lognormal":
        return stats.lognorm(s=d.args[1], scale=math.exp(d.args[0]))
    if d.kind == "truncnormal":
        mu, sigma, a, b = d.args
        return stats.truncnorm((a - mu) / sigma, (b - mu) / sigma, loc=mu, scale=sigma)
    raise ValueError(d.kind)


def ppf(d: Distribution, u: float) -> Any:
    """The value of quantile ``u`` in [0, 1): the inverse CDF (``choice``: the value whose
    equal share of [0, 1) holds ``u``)."""
    if d.kind == "uniform":
        a, b = d.args
        return float(a + (b - a) * u)
    if d.kind == "choice":
        return d.args[min(int(u * len(d.args)), len(d.args) - 1)]
    return float(_frozen(d).ppf(u))


def box(d: Distribution) -> tuple[float, float]:
    """The interval a falsification searches: the support of a bounded distribution (``uniform``,
    ``truncnormal``), quantiles :data:`TAIL` to ``1 - TAIL`` of an unbounded one, the index range
    ``[0, n)`` of a ``choice``."""
    if d.kind == "uniform":
        return float(d.args[0]), float(d.args[1])
    if d.kind == "truncnormal":
        return float(d.args[2]), float(d.args[3])
    if d.kind == "choice":
        return 0.0, float(len(d.args))
    f = _frozen(d)
    return float(f.ppf(TAIL)), float(f.ppf(1 - TAIL))


def from_box(d: Distribution, x: float) -> Any:
    """The parameter value at ``x`` in [0, 1] of its box (linear; ``choice``: the index's value)."""
    lo, hi = box(d)
    x = float(np.clip(x, 0.0, 1.0))
    if d.kind == "choice":
        return d.args[min(int(x * len(d.args)), len(d.args) - 1)]
    return float(lo + (hi - lo) * x)


def to_box(d: Distribution, value: Any) -> float:
    """Where ``value`` lies in its box, in [0, 1] (the inverse of :func:`from_box`)."""
    lo, hi = box(d)
    if d.kind == "choice":
        i = list(d.args).index(value) if value in d.args else 0
        return (i + 0.5) / len(d.args)
    return float(np.clip((float(value) - lo) / (hi - lo), 0.0, 1.0))


def set_text(value: Any) -> str:
    """The text of a value on a ``--set`` (``repr`` of a float: it reads back bit for bit)."""
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)
