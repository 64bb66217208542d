"""The scenario's ``uncertainty:`` section: the population a controller is certified over
(``cosim certify``, :mod:`cosim.certification`).

Schema (strict keys, :func:`cosim.typed.load_typed`)::

    uncertainty:
      parameters:                       # any dotted --set key -> its distribution
        components.plant.parameters.tissue.stiffness:
          {dist: "lognormal(8.7, 0.3)", why: "liver elastography: ..."}
        components.plant.parameters.tissue.friction: {dist: "uniform(0.05, 0.2)"}
      seeds: [components.plant.parameters.sensor.seed]   # drawn per sample (integers)

Distributions (:func:`parse_distribution`): ``uniform(a, b)`` (a < b), ``normal(mu, sigma)``,
``lognormal(mu, sigma)`` (``mu``, ``sigma`` of the logarithm, NumPy's convention: the median is
``exp(mu)``), ``truncnormal(mu, sigma, a, b)`` (the normal cut to ``[a, b]``, a < b), ``sigma > 0``,
every number finite; ``choice(v1, v2, ...)`` (equally likely values, YAML scalars). A bad entry is an
:class:`InputError` naming the file and the key. ``cosim certify --uncertainty KEY=DIST(...)`` adds
or replaces an entry (:func:`with_entries`). Whether a key names something a run can set is checked
against the scenario's system when the certification starts (:func:`cosim.sweeps.grid.check_keys`).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any, Sequence

from cosim.errors import InputError

__all__ = ["Distribution", "ParameterSpec", "UncertaintySpec", "parse_distribution", "with_entries",
           "KINDS"]

#: distribution name -> its number of arguments (None: one or more)
KINDS = {"uniform": 2, "normal": 2, "lognormal": 2, "truncnormal": 4, "choice": None}
_CALL = re.compile(r"\s*([a-z_]+)\s*\((.*)\)\s*\Z", re.S)


@dataclass(frozen=True)
class Distribution:
    """One parsed distribution: its ``kind`` (:data:`KINDS`) and arguments, with its text."""
    kind: str
    args: tuple
    text: str


def parse_distribution(text: Any, where: str) -> Distribution:
    """``uniform(a, b)`` and the others of the module docstring, checked; ``where`` (the file and
    the key) starts every error."""
    from cosim.scenario.overrides import parse_scalar

    m = _CALL.match(text) if isinstance(text, str) else None
    if m is None:
        raise InputError(f"{where}: expected a distribution like uniform(a, b) "
                         f"({', '.join(KINDS)}), got {text!r}")
    kind, inner = m.group(1), m.group(2)
    if kind not in KINDS:
        raise InputError(f"{where}: unknown distribution {kind!r}; known: {', '.join(KINDS)}")
    parts = [p.strip() for p in inner.split(",")] if inner.strip() else []
    if any(not p for p in parts):
        raise InputError(f"{where}: {kind}: an empty argument in {text!r}")
    want = KINDS[kind]
    if want is None:
        if not parts:
            raise InputError(f"{where}: choice: needs at least one value")
        return Distribution(kind, tuple(parse_scalar(p) for p in parts), text.strip())
    if len(parts) != want:
        raise InputError(f"{where}: {kind}: expected {want} arguments, got {len(parts)} in {text!r}")
    args = []
    for p in parts:
        v = parse_scalar(p)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(f"{where}: {kind}: {p!r} is not a finite number")
        args.append(float(v))
    if kind in ("uniform",) and not args[0] < args[1]:
        raise InputError(f"{where}: uniform(a, b): needs a < b, got a = {args[0]:g}, b = {args[1]:g}")
    if kind in ("normal", "lognormal", "truncnormal") and not args[1] > 0:
        raise InputError(f"{where}: {kind}: sigma must be > 0, got {args[1]:g}")
    if kind == "truncnormal" and not args[2] < args[3]:
        raise InputError(f"{where}: truncnormal(mu, sigma, a, b): needs a < b, got a = {args[2]:g}, "
                         f"b = {args[3]:g}")
    return Distribution(kind, tuple(args), text.strip())


@dataclass
class ParameterSpec:
    """One uncertain parameter: its distribution and where the numbers come from."""
    dist: str                     #: e.g. ``uniform(0.05, 0.2)`` (module docstring)
    why: str = ""                 #: the source of the range (shown in certify.html)

    def validate(self, file, key):
        parse_distribution(self.dist, f"{file}: {key}.dist" if file else f"{key}.dist")


@dataclass
class UncertaintySpec:
    """The ``uncertainty:`` section: parameters with their distributions, the seeds drawn."""
    parameters: dict[str, ParameterSpec] = field(default_factory=dict)
    seeds: list[str] = field(default_factory=list)   #: --set keys of integer seeds, drawn per sample
    notes: str = ""

    def validate(self, file, key):
        for k in list(self.parameters) + list(self.seeds):
            if not k or any(c.isspace() for c in k) or "=" in k:
                raise InputError(f"{file}: {key}: {k!r} is not a dotted --set key")
        both = set(self.parameters) & set(self.seeds)
        if both:
            raise InputError(f"{file}: {key}.seeds: {sorted(both)[0]!r} is a parameter too")
        if len(set(self.seeds)) != len(self.seeds):
            raise InputError(f"{file}: {key}.seeds: a seed is listed twice")

    def distributions(self) -> dict[str, Distribution]:
        return {k: parse_distribution(p.dist, f"uncertainty.parameters.{k}.dist")
                for k, p in self.parameters.items()}


def with_entries(spec: UncertaintySpec | None, entries: Sequence[str]) -> UncertaintySpec:
    """``spec`` with ``--uncertainty KEY=DIST(...)`` entries added or replacing its own."""
    from cosim.scenario.overrides import split_assignment

    params = dict(spec.parameters) if spec is not None else {}
    seeds = list(spec.seeds) if spec is not None else []
    for e in entries:
        pair = split_assignment(e)
        if pair is None or not pair[0]:
            raise InputError(f"--uncertainty {e!r}: expected KEY=DIST(...), e.g. "
                             f"components.plant.parameters.tissue.friction=uniform(0.05, 0.2)")
        key, text = pair
        parse_distribution(text, f"--uncertainty {key}")
        params[key] = ParameterSpec(text.strip(), "--uncertainty")
        if key in seeds:
            seeds.remove(key)
    out = UncertaintySpec(params, seeds, spec.notes if spec is not None else "")
    out.validate("--uncertainty", "uncertainty")
    return out
