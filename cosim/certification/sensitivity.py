"""Which uncertain parameters move the run margin: Sobol indices (SALib) over a Saltelli design
(``--design sobol``), else Spearman rank correlations of each parameter with the run margin
(docs/design.md, Certification). The answer names its method and why it was chosen.

Rank correlation needs no design (any independent samples do), is unaffected by a monotone
rescaling of a parameter or of the margin, and is honest with few runs: its p-value says when a
correlation is not distinguishable from none. Sobol indices also see non-monotone effects and
interactions, but need the Saltelli design's ``N (2 d + 2)`` runs for ``d`` parameters.
"""
from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np

__all__ = ["sensitivity", "ranked"]

MIN_RUNS = 5     #: fewer samples than this give no rank correlation worth reporting


def _numeric(col) -> np.ndarray | None:
    try:
        x = np.asarray(col, float)
    except (TypeError, ValueError):
        return None
    return x


def sensitivity(table, keys: Sequence[str], dists: Mapping[str, Any], design: str,
                points: np.ndarray | None) -> dict:
    """``{"method", "why", "parameters": [{"key", ...}]}`` sorted by influence, most first."""
    y = _numeric(table["margin"]) if len(table) else None
    if y is None or len(y) == 0 or not np.isfinite(y).all():
        return {"method": None, "why": "no run margin for every sample (a run without criteria)",
                "parameters": []}
    if design == "sobol" and points is not None:
        from SALib.analyze import sobol as salib_sobol

        problem = {"num_vars": len(keys), "names": list(keys), "bounds": [[0.0, 1.0]] * len(keys)}
        res = salib_sobol.analyze(problem, y, calc_second_order=True, print_to_console=False,
                                  seed=0)
        rows = [{"key": k, "S1": float(res["S1"][j]), "S1_conf": float(res["S1_conf"][j]),
                 "ST": float(res["ST"][j]), "ST_conf": float(res["ST_conf"][j])}
                for j, k in enumerate(keys)]
        rows.sort(key=lambda r: -r["ST"])
        return {"method": "sobol", "why": f"--design sobol: a Saltelli design of {len(y)} runs "
                f"(N = {len(y) // (2 * len(keys) + 2)}); first-order S1 and total ST indices of the "
                f"run margin, with 95 % bootstrap half-widths", "parameters": rows}
    if len(y) < MIN_RUNS:
        return {"method": None, "why": f"{len(y)} samples: fewer than {MIN_RUNS}, no rank correlation",
                "parameters": []}
    from scipy.stats import spearmanr

    rows = []
    for k in keys:
        x = _numeric(table[k])
        if x is None or not np.isfinite(x).all() or np.ptp(x) == 0 or np.ptp(y) == 0:
            rows.append({"key": k, "spearman": None, "p_value": None})
            continue
        r = spearmanr(x, y)
        rho, p = float(r.statistic), float(r.pvalue)
        rows.append({"key": k, "spearman": rho if math.isfinite(rho) else None,
                     "p_value": p if math.isfinite(p) else None})
    rows.sort(key=lambda r: -abs(r["spearman"] or 0.0))
    return {"method": "spearman", "why": "independent Monte-Carlo samples: Spearman rank correlation "
            "of each parameter with the run margin (monotone effects; Sobol indices need "
            "--design sobol's Saltelli design)", "parameters": rows}


def ranked(sens: dict) -> list[str]:
    """The parameters, most influential first."""
    return [r["key"] for r in sens.get("parameters") or []]
