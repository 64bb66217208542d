"""The runs of a sweep: a grid (the Cartesian product of ``NAME=v1,v2,...`` over dotted ``--set``
keys, e.g. ``components.controller.parameters.adapt.K_r`` or ``experiment.step_size``) or
Monte-Carlo samples (``NAME=low:high`` uniform ranges, ``samples`` draws from
``numpy.random.default_rng(seed)``; integer bounds without a decimal point draw integers in
``[low, high]``). Every run gets a stable id (``<index>-<hash of its parameters>``).
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from typing import Any, Sequence

from cosim.errors import InputError
from cosim.scenario.overrides import parse_scalar, split_assignment

__all__ = ["Param", "parse_grid", "make_runs"]


@dataclass
class Param:
    """One swept key: grid values (text as given, parsed value) or a Monte-Carlo range."""
    key: str
    values: list[tuple[str, Any]] = field(default_factory=list)
    low: float | None = None
    high: float | None = None
    integer: bool = False

    @property
    def is_range(self) -> bool:
        return self.low is not None


def parse_grid(specs: Sequence[str], *, ranges: bool = False) -> list[Param]:
    """``NAME=v1,v2,...`` (grid) or ``NAME=low:high`` (``ranges``); :class:`InputError` names the spec."""
    out: list[Param] = []
    seen = set()
    for spec in specs:
        where = f"--grid {spec!r}"
        name, rest = split_assignment(spec) or ("", "")
        if not name or not rest.strip() or any(c.isspace() for c in name):
            raise InputError(f"{where}: expected NAME=v1,v2,... (or NAME=low:high with --samples)")
        if name in seen:
            raise InputError(f"{where}: {name!r} is swept twice")
        seen.add(name)
        if ranges:
            lo_s, colon, hi_s = rest.partition(":")
            try:
                lo, hi = float(lo_s), float(hi_s)
            except ValueError:
                lo = hi = None
            if not colon or lo is None or not (math.isfinite(lo) and math.isfinite(hi)) or not lo < hi:
                raise InputError(f"{where}: with --samples expected NAME=low:high with low < high")
            integer = all(s.strip().lstrip("+-").isdigit() for s in (lo_s, hi_s))
            out.append(Param(name, low=lo, high=hi, integer=integer))
        else:
            texts = [t.strip() for t in rest.split(",")]
            if any(not t for t in texts):
                raise InputError(f"{where}: empty value in the list")
            if any(":" in t for t in texts) and len(texts) == 1:
                raise InputError(f"{where}: a low:high range needs --samples N")
            out.append(Param(name, values=[(t, parse_scalar(t)) for t in texts]))
    if not out:
        raise InputError("--grid: at least one NAME=... is required")
    return out


def _run_id(i: int, params: dict[str, str]) -> str:
    h = hashlib.sha1(json.dumps(params, sort_keys=True).encode()).hexdigest()[:10]
    return f"{i:04d}-{h}"


def make_runs(params: Sequence[Param], samples: int | None = None, seed: int = 0) -> list[dict]:
    """The runs: ``[{"id", "set": {key: text}, "values": {key: value}}]`` (grid or Monte-Carlo)."""
    runs = []
    if samples is None:
        if any(p.is_range for p in params):
            raise InputError("--grid: low:high ranges need --samples N")
        for i, combo in enumerate(itertools.product(*[p.values for p in params])):
            st = {p.key: t for p, (t, _) in zip(params, combo)}
            runs.append({"id": _run_id(i, st), "set": st,
                         "values": {p.key: v for p, (_, v) in zip(params, combo)}})
        return runs
    import numpy as np

    if samples < 1:
        raise InputError(f"--samples: must be >= 1, got {samples}")
    if not all(p.is_range for p in params):
        raise InputError("--samples: every --grid must be NAME=low:high")
    rng = np.random.default_rng(seed)
    for i in range(samples):
        st, vals = {}, {}
        for p in params:
            if p.integer:
                v: Any = int(rng.integers(int(p.low), int(p.high) + 1))
                st[p.key] = str(v)
            else:
                v = float(rng.uniform(p.low, p.high))
                st[p.key] = repr(v)
            vals[p.key] = v
        runs.append({"id": _run_id(i, st), "set": st, "values": vals})
    return runs
