"""The body surface drawn under the probe path (drawing only; the report never simulates).

Sources, first found wins:

1. ``surface.json`` in the run folder: ``{"x": [...], "z": [...]}`` (any two of x/y/z, m, W);
2. the scenario's ``report.surface`` section, same form;
3. the plant's tissue parameters in the resolved scenario (``tissue.environment`` and the geometry
   parameters of ``plant/tissue.py``): ``flat`` -> the line ``z = tissue.surface_height`` (x–z);
   ``abdomen`` -> the circle of ``tissue.abdomen_radius`` about ``tissue.abdomen_center`` (x–z);
   ``irregular`` -> the superellipse of ``tissue.object_axes`` / ``tissue.object_exponent`` about
   ``tissue.object_center`` (x–y); ``force_field`` -> the circle ``r = tissue.field_radius`` about
   ``tissue.field_center`` (x–y, the field's support).
"""
from __future__ import annotations

import math
import re
from typing import Any, Mapping

import numpy as np

from cosim.results.columns import flatten

# defaults of plant.tissue.TissueParams (used when a scenario leaves a geometry parameter out)
DEFAULTS = {"surface_height": 0.0, "field_radius": 2.0, "field_center": [0.0, 0.0],
            "object_axes": [0.27, 0.23], "object_exponent": 2.5, "object_center": [0.0, 0.0],
            "abdomen_center": [0.5, 0.0, -0.1], "abdomen_radius": 0.25}


def _polyline(obj: Any) -> dict[str, list[float]] | None:
    if not isinstance(obj, Mapping):
        return None
    out = {}
    for k in ("x", "y", "z"):
        v = obj.get(k)
        if isinstance(v, (list, tuple)) and all(isinstance(a, (int, float)) for a in v):
            out[k] = [float(a) for a in v]
    return out if len(out) >= 2 else None


def tissue_parameters(scenario: Mapping[str, Any] | None) -> dict[str, Any]:
    """``tissue.*`` parameters found anywhere in the scenario, by short name (arrays as lists)."""
    out: dict[str, Any] = {}
    arrays: dict[str, dict[int, float]] = {}
    for key, val in flatten(scenario or {}).items():
        m = re.search(r"tissue\.([A-Za-z_]+)(?:\[(\d+)\])?$", key)
        if not m:
            continue
        name, idx = m.group(1), m.group(2)
        if idx is not None:
            arrays.setdefault(name, {})[int(idx)] = val
        else:
            out[name] = val
    for name, items in arrays.items():
        out[name] = [items[i] for i in sorted(items)]
    return out


def from_tissue(scenario: Mapping[str, Any] | None, n: int = 361) -> dict[str, list[float]] | None:
    """The surface polyline implied by the tissue parameters, or ``None``."""
    tp = tissue_parameters(scenario)
    env = tp.get("environment")
    if not isinstance(env, str):
        return None
    g = {**DEFAULTS, **{k: v for k, v in tp.items() if k in DEFAULTS}}
    try:
        if env == "flat":
            h = float(g["surface_height"])
            return {"x": [-10.0, 10.0], "z": [h, h]}
        if env == "abdomen":
            cx, _, cz = (float(v) for v in list(g["abdomen_center"])[:3])
            r = float(g["abdomen_radius"])
            th = np.linspace(0.0, math.pi, n)
            return {"x": (cx + r * np.cos(th)).tolist(), "z": (cz + r * np.sin(th)).tolist()}
        if env == "irregular":
            a, b = (float(v) for v in list(g["object_axes"])[:2])
            m = float(g["object_exponent"])
            cx, cy = (float(v) for v in list(g["object_center"])[:2])
            nu = np.linspace(-math.pi, math.pi, n)
            rr = (np.abs(np.cos(nu) / a) ** m + np.abs(np.sin(nu) / b) ** m) ** (-1.0 / m)
            return {"x": (cx + rr * np.cos(nu)).tolist(), "y": (cy + rr * np.sin(nu)).tolist()}
        if env == "force_field":
            cx, cy = (float(v) for v in list(g["field_center"])[:2])
            r = float(g["field_radius"])
            nu = np.linspace(-math.pi, math.pi, n)
            return {"x": (cx + r * np.cos(nu)).tolist(), "y": (cy + r * np.sin(nu)).tolist()}
    except (TypeError, ValueError):
        return None
    return None


def find_surface(file_surface: Any, scenario: Mapping[str, Any] | None) -> tuple[dict | None, str]:
    """``(polyline or None, source description)``."""
    s = _polyline(file_surface)
    if s:
        return s, "surface.json"
    rep = (scenario or {}).get("report") if isinstance(scenario, Mapping) else None
    s = _polyline(rep.get("surface")) if isinstance(rep, Mapping) else None
    if s:
        return s, "scenario report.surface"
    s = from_tissue(scenario)
    if s:
        return s, f"tissue parameters ({tissue_parameters(scenario).get('environment')})"
    return None, "not recorded"
