"""The prediction made before a run starts: the predictors of the entry-point group
``cosim.predictors`` (docs/design.md, Predicted before the run).

The framework knows no physics: a predictor is a function ``predictor(data, file) -> dict`` that
receives the resolved scenario as plain data (:meth:`Scenario.to_dict`) and its file name, and
returns plain JSON data. The shape this module accepts:

* ``applicable`` (bool) -- always;
* not applicable: ``reason`` (str);
* applicable: ``stable`` (bool), ``spectral_radius`` (number >= 0 or null), ``summary`` (one
  line, str), and any further keys whose values are JSON data (finite numbers, strings, booleans,
  null, lists, objects with string keys).

The predictors are tried in name order; the first applicable answer is the run's prediction (the
entry point's name under ``predictor``; nothing measured, so the metrics of a run stay
deterministic). A predictor that
raises or answers another shape gives a one-line warning and counts as not applicable: the
prediction is advice and never fails a run.
"""
from __future__ import annotations

import copy
import math
import sys
from typing import Any, Callable

__all__ = ["GROUP", "PredictionError", "line", "predict", "predictors", "validate", "warn_if_unstable"]

GROUP = "cosim.predictors"


class PredictionError(ValueError):
    """A predictor's answer has not the accepted shape."""


_INSTALLED: list = []     # the group's entry points, scanned once per process


def predictors() -> list[tuple[str, Callable[[dict, str], dict]]]:
    """``(name, loader)`` of the installed predictors, by name; ``loader()`` returns the function.
    The installed distributions are scanned once per process (a sweep worker asks for every run)."""
    if not _INSTALLED:
        from importlib.metadata import entry_points

        _INSTALLED.append(sorted(entry_points(group=GROUP), key=lambda e: e.name))
    return [(ep.name, ep.load) for ep in _INSTALLED[0]]


def _json_data(v: Any, where: str) -> Any:
    if v is None or isinstance(v, (bool, str)):
        return v
    if isinstance(v, (int, float)):
        if not math.isfinite(float(v)):
            raise PredictionError(f"{where}: {v!r} is not finite (use null)")
        return v
    if isinstance(v, (list, tuple)):
        return [_json_data(x, f"{where}[{i}]") for i, x in enumerate(v)]
    if isinstance(v, dict):
        out = {}
        for k, x in v.items():
            if not isinstance(k, str):
                raise PredictionError(f"{where}: key {k!r} is not a string")
            out[k] = _json_data(x, f"{where}.{k}")
        return out
    raise PredictionError(f"{where}: {type(v).__name__} is not JSON data")


def validate(answer: Any, name: str = "predictor") -> dict:
    """``answer`` as plain JSON data, or :class:`PredictionError` naming what is wrong."""
    if not isinstance(answer, dict):
        raise PredictionError(f"{name}: returned {type(answer).__name__}, expected a dict")
    out = _json_data(answer, name)
    if not isinstance(out.get("applicable"), bool):
        raise PredictionError(f"{name}: 'applicable' must be true or false")
    if not out["applicable"]:
        if not isinstance(out.get("reason"), str):
            raise PredictionError(f"{name}: not applicable without a 'reason' string")
        return out
    if not isinstance(out.get("stable"), bool):
        raise PredictionError(f"{name}: 'stable' must be true or false")
    r = out.get("spectral_radius")
    if r is not None and (isinstance(r, bool) or not isinstance(r, (int, float)) or r < 0):
        raise PredictionError(f"{name}: 'spectral_radius' must be a number >= 0 or null")
    if not isinstance(out.get("summary"), str) or "\n" in out["summary"]:
        raise PredictionError(f"{name}: 'summary' must be a one-line string")
    return out


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def predict(data: dict, file: str, found: Callable[[], list] | None = None) -> dict:
    """The run's prediction from the installed predictors (``found`` lists them, default
    :func:`predictors`); ``{"applicable": false, "reason": ...}`` when none applies."""
    try:
        entries = (found or predictors)()
    except Exception as exc:  # noqa: BLE001 - a broken installation must not fail the run
        print(f"warning: prediction skipped: entry points {GROUP}: {_first_line(exc)}", file=sys.stderr)
        return {"applicable": False, "reason": f"entry points {GROUP}: {_first_line(exc)}"}
    if not entries:
        return {"applicable": False, "reason": f"no predictor installed (entry-point group {GROUP})"}
    reasons = []
    for name, load in entries:
        try:
            answer = validate(load()(copy.deepcopy(data), str(file)), name)
        except Exception as exc:  # noqa: BLE001 - the prediction is advice; the run goes on
            msg = _first_line(exc)
            print(f"warning: prediction {name} failed ({msg}); the run goes on without it", file=sys.stderr)
            reasons.append(f"{name} failed: {msg}")
            continue
        if answer["applicable"]:
            answer["predictor"] = name
            return answer
        reasons.append(f"{name}: {answer['reason']}")
    return {"applicable": False, "reason": "; ".join(reasons)}


def warn_if_unstable(pred: dict | None) -> bool:
    """Print the warning (stderr) when ``pred`` predicts instability; True if it did."""
    if not pred or not pred.get("applicable") or pred.get("stable"):
        return False
    print(f"warning: predicted UNSTABLE ({pred.get('summary', '')}); the run proceeds: "
          "the prediction is advice, the run's own metrics decide", file=sys.stderr)
    return True


def line(pred: dict | None) -> str | None:
    """The one line ``cosim run`` prints before the master starts; None when not applicable."""
    if not pred or not pred.get("applicable"):
        return None
    return f"predicted: {pred['summary']}"
