"""Helpers on a results table held as columns: ``time`` (s) and ``<component>.<variable>`` arrays.

Every metric family, the report and the exports read the table through these, so they import
nothing of the project.
"""
from __future__ import annotations

import math
import re
from typing import Any, Mapping

import numpy as np

__all__ = ["as_columns", "vector_columns", "vector", "flatten", "finite_or_none", "is_number"]


def as_columns(results: Any) -> dict[str, np.ndarray]:
    """Results (dict of arrays or a ``pyarrow.Table``) as a dict of float arrays where possible."""
    if hasattr(results, "column_names") and hasattr(results, "column"):
        out = {}
        for name in results.column_names:
            out[name] = _to_array(results.column(name).to_numpy(zero_copy_only=False))
        return out
    return {str(k): _to_array(np.asarray(v)) for k, v in dict(results).items()}


def _to_array(a: np.ndarray) -> np.ndarray:
    if a.dtype.kind in "biuf":
        return a.astype(float)
    return a


def vector_columns(cols: Mapping[str, np.ndarray], prefix: str) -> list[str]:
    """Columns ``<prefix>[1]``, ``<prefix>[2]``, ... present in ``cols``, in index order."""
    pat = re.compile(re.escape(prefix) + r"\[(\d+)\]$")
    found = sorted((int(m.group(1)), name) for name in cols if (m := pat.match(name)))
    return [name for _, name in found]


def vector(cols: Mapping[str, np.ndarray], prefix: str, n: int) -> np.ndarray | None:
    """The columns ``<prefix>[1..n]`` side by side (samples x n), or None unless all are present."""
    names = [f"{prefix}[{i}]" for i in range(1, n + 1)]
    if not all(c in cols for c in names):
        return None
    return np.column_stack([np.asarray(cols[c], dtype=float) for c in names])


def flatten(obj: Any, prefix: str = "") -> dict[str, Any]:
    """Flatten nested mappings/lists to ``{"a.b.0": value}``; list items get their 0-based index."""
    out: dict[str, Any] = {}
    if isinstance(obj, Mapping):
        if not obj and prefix:
            out[prefix] = {}
        for k, v in obj.items():
            out.update(flatten(v, f"{prefix}.{k}" if prefix else str(k)))
    elif isinstance(obj, (list, tuple)) and any(isinstance(v, (Mapping, list, tuple)) for v in obj):
        for i, v in enumerate(obj):
            out.update(flatten(v, f"{prefix}.{i}" if prefix else str(i)))
    elif isinstance(obj, (list, tuple)):
        out[prefix] = list(obj)  # a flat list of scalars stays one value
    else:
        out[prefix] = obj
    return out


def finite_or_none(x: float | None) -> float | None:
    """``float(x)`` if finite, else None."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def is_number(v: Any) -> bool:
    """An int or float that is not a bool."""
    return isinstance(v, (int, float)) and not isinstance(v, bool)
