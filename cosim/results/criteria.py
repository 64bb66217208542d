"""Acceptance criteria: the scenario's ``criteria:`` section and the run's verdict.

Schema (a list; strict keys, :func:`cosim.typed.load_typed`)::

    criteria:
      - {metric: force_rms_error_N, max: 1.0, why: "paper: error within 1 N"}
      - {metric: barrier_margin_min_m, min: 0.0}
      - {metric: passivity_verdict, equals: passive}

``metric`` is any key of :data:`cosim.results.metrics.definitions.METRIC_KEYS` (an unknown key is an input
error naming the file and the key); a criterion has ``min`` and/or ``max`` (numbers, inclusive
bounds) or ``equals`` (a string or number, compared exactly). A list-valued metric
(``force_settle_time_s``) passes when every entry passes.

Verdict (``metrics.json``): ``verdict`` is ``"pass"`` when every criterion holds, ``"fail"`` when
one does not, and ``None`` when the scenario has no criteria or they were skipped
(``cosim run --no-criteria``; ``criteria`` is then ``None`` too). A failed run (``status`` not
``ok``) fails: its first row is ``status == ok``. A criterion whose metric is ``null`` (or a list with a ``null``
entry) fails: what cannot be measured is not shown to hold. ``criteria`` lists every criterion
with its value, its bounds, ``passed`` and its ``margin`` (:func:`margin`); the run-level
``margin`` is its worst criterion's (:func:`run_margin`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from cosim.errors import InputError
from cosim.results.metrics.definitions import METRIC_KEYS

__all__ = ["CriterionSpec", "evaluate", "judge", "describe", "margin", "run_margin", "margin_words",
           "report_verdict", "UNMEASURED_MARGIN"]


#: the keys the criteria write themselves: no criterion judges them
_NOT_JUDGED = ("verdict", "criteria", "margin")


@dataclass
class CriterionSpec:
    """One acceptance criterion on a metric of ``metrics.json``."""
    metric: str
    min: float | None = None
    max: float | None = None
    equals: str | float | None = None
    why: str = ""                               #: the claim or bound it encodes (shown in the report)

    def validate(self, file, key):
        if self.metric not in METRIC_KEYS or self.metric in _NOT_JUDGED:
            raise InputError(f"{file}: {key}.metric: unknown metric {self.metric!r}; known: "
                             f"{', '.join(k for k in METRIC_KEYS if k not in _NOT_JUDGED)}")
        for n in ("min", "max"):
            v = getattr(self, n)
            if v is not None and not math.isfinite(v):
                raise InputError(f"{file}: {key}.{n}: must be a finite number, got {v!r}")
        if self.equals is not None and (self.min is not None or self.max is not None):
            raise InputError(f"{file}: {key}: 'equals' excludes 'min' and 'max'")
        if self.equals is None and self.min is None and self.max is None:
            raise InputError(f"{file}: {key}: needs 'min', 'max' or 'equals'")
        if self.min is not None and self.max is not None and self.min > self.max:
            raise InputError(f"{file}: {key}: min {self.min!r} exceeds max {self.max!r}")


def _spec(c: Any) -> CriterionSpec:
    if isinstance(c, CriterionSpec):
        return c
    return CriterionSpec(**dict(c))


def _holds(value: Any, c: CriterionSpec) -> bool:
    if value is None or isinstance(value, (list, tuple, dict)):
        return False
    if c.equals is not None:
        return value == c.equals
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        return False
    return (c.min is None or value >= c.min) and (c.max is None or value <= c.max)


def evaluate(metrics: Mapping[str, Any], criteria: Sequence[Any] | None) -> tuple[str | None, list[dict] | None]:
    """The verdict and the per-criterion rows for ``metrics`` under ``criteria``.

    An empty list-valued metric (``force_settle_time_s == []``: no setpoint change) passes: there is
    no change to settle after.
    """
    if not criteria:
        return None, None
    rows = []
    status = metrics.get("status")
    if status not in (None, "ok"):   # a failed run fails its criteria, whatever it measured
        rows.append({"metric": "status", "value": status, "min": None, "max": None, "equals": "ok",
                     "why": "the run completed", "passed": False})
    for c in map(_spec, criteria):
        value = metrics.get(c.metric)
        if isinstance(value, (list, tuple)):
            passed = all(_holds(v, c) for v in value)
        else:
            passed = _holds(value, c)
        rows.append({"metric": c.metric, "value": value, "min": c.min, "max": c.max,
                     "equals": c.equals, "why": c.why, "passed": bool(passed)})
    for r in rows:
        r["margin"] = margin(r)
    return ("pass" if all(r["passed"] for r in rows) else "fail"), rows


def judge(metrics: dict[str, Any], scenario: Mapping[str, Any] | None) -> dict[str, Any]:
    """``metrics`` with ``verdict`` and ``criteria`` set by the scenario's ``criteria:`` section
    (both ``None`` without one); the section is loaded strictly (an unknown metric is an
    :class:`~cosim.errors.InputError` naming it)."""
    from cosim.results.metrics import to_json_safe
    from cosim.typed import load_typed

    section = scenario.get("criteria") if isinstance(scenario, Mapping) else None
    specs = load_typed(list[CriterionSpec], section or [], "scenario", "criteria")
    metrics["verdict"], metrics["criteria"] = evaluate(to_json_safe(metrics), specs)
    metrics["margin"] = run_margin(metrics["criteria"])
    return metrics


def describe(row: Mapping[str, Any]) -> str:
    """One line for a criterion row: ``force_rms_error_N = 0.12 <= 1 (pass)``."""
    def f(v):
        if isinstance(v, float):
            return f"{v:.4g}"
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(f(x) for x in v) + "]"
        return "null" if v is None else str(v)
    if row.get("equals") is not None:
        bound = f"== {f(row['equals'])}"
    else:
        parts = []
        if row.get("min") is not None:
            parts.append(f">= {f(row['min'])}")
        if row.get("max") is not None:
            parts.append(f"<= {f(row['max'])}")
        bound = " and ".join(parts)
    return f"{row['metric']} = {f(row.get('value'))} {bound} ({'pass' if row.get('passed') else 'FAIL'})"


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def margin(row: Mapping[str, Any]) -> float | None:
    """A criterion row's signed, normalised margin: 0 at its bound, positive inside, in units of
    the bound (the distance itself where the bound is 0); the nearer side of a range, the worst
    entry of a list-valued metric. None for an ``equals`` criterion or a value that is no number."""
    if row.get("equals") is not None:
        return None
    vals = row.get("value")
    vals = list(vals) if isinstance(vals, (list, tuple)) else [vals]
    if not vals or not all(_number(v) for v in vals):
        return None
    out = []
    for v in vals:
        for side, sign in (("min", 1.0), ("max", -1.0)):
            b = row.get(side)
            if _number(b):
                out.append(sign * (v - b) / (abs(b) if b != 0 else 1.0))
    return min(out) + 0.0 if out else None      # + 0.0: no -0 at a bound


#: the margin of a criterion that fails without a number to measure it by (an ``equals`` criterion,
#: a metric that is null, a failed run): one bound beyond, so a search for the lowest margin finds it
UNMEASURED_MARGIN = -1.0


def run_margin(rows: Sequence[Mapping[str, Any]] | None) -> float | None:
    """A run's margin: its worst criterion's :func:`margin` (0 at the bound, positive when every
    criterion holds inside its bound). A criterion that fails without a margin counts as
    :data:`UNMEASURED_MARGIN`; one that holds without a margin (``equals``) does not count. None
    without criteria."""
    if not rows:
        return None
    ms = []
    for r in rows:
        m = margin(r)
        if m is None and not r.get("passed"):
            m = UNMEASURED_MARGIN
        if m is not None:
            ms.append(m)
    return min(ms) if ms else None


def margin_words(row: Mapping[str, Any]) -> str:
    """How far inside or outside its bound a criterion row's value is, in words:
    ``88 % inside its bound``, ``0.012 beyond its bound`` (a bound of 0)."""
    m = margin(row)
    if m is None:
        return ""
    zero = all(not _number(row.get(s)) or row.get(s) == 0 for s in ("min", "max"))
    size = f"{abs(m):.3g}" if zero else f"{100 * abs(m):.3g} %"
    if m == 0:
        return "at its bound"
    return f"{size} {'inside' if m > 0 else 'beyond'} its bound"


def report_verdict(run_dir) -> str | None:
    """Print the verdict of the run folder's ``metrics.json`` criterion by criterion (stdout) and
    return it (``"pass"``, ``"fail"`` or ``None``)."""
    import json
    from pathlib import Path

    try:
        m = json.loads((Path(run_dir) / "metrics.json").read_text())
    except (OSError, ValueError):
        return None
    verdict = m.get("verdict")
    if verdict is None:
        return None
    rows = m.get("criteria") or []
    print(f"verdict: {verdict.upper()} ({sum(bool(r.get('passed')) for r in rows)}/{len(rows)} criteria)")
    for r in rows:
        print(f"  {describe(r)}")
    return verdict
