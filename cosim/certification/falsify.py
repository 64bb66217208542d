"""Falsification: CMA-ES (the ``cma`` package) searches the uncertainty set's box for the lowest
run margin in a budget of runs (docs/design.md, Certification).

Each parameter maps to an interval (:func:`cosim.certification.distributions.box`: the support of a
bounded distribution, quantiles 0.001-0.999 of an unbounded one, the index range of a
``choice``), scaled to [0, 1]; CMA-ES runs on that unit box with its bounds handling, from the
worst Monte-Carlo sample (step size 0.3 of the box), seeded by the certification's seed, each
generation one batch of runs on the sweep engine. The seeds stay at the worst sample's: the search
is over the patient, not the noise. CMA-ES needs two coordinates at least; a set of one parameter
gets a second that no run reads. The search is deterministic for a seed, and resumes as the
samples do (a run already complete is not run again).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from cosim.certification.distributions import from_box, to_box
from cosim.certification.results import read_samples, replay_command
from cosim.certification.sampling import run_of
from cosim.results.criteria import UNMEASURED_MARGIN

__all__ = ["falsify", "SIGMA0"]

SIGMA0 = 0.3          #: CMA-ES's initial step, in units of the box


def _f(v) -> float:
    return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else UNMEASURED_MARGIN


def falsify(dists: Mapping[str, Any], seeds: Sequence[str], samples, budget: int, seed: int,
            batch: Callable[[list[dict], list[dict]], dict], folder: Path, keys: Sequence[str], *,
            scenario: str, sets: Sequence[str], stop_time: float | None) -> dict:
    """Search for the lowest run margin in ``budget`` runs; ``batch(runs, index)`` executes runs
    (``index``: every run so far, for ``sweep.json``). Returns ``budget``, ``runs``, ``violation``
    (a run below margin 0 or failing a criterion), ``worst`` (as the samples' worst),
    ``crashed``, ``history`` (the best margin after each generation)."""
    import cma

    names = list(dists)
    if not names:
        return {"budget": budget, "runs": 0, "violation": False, "worst": None, "crashed": 0,
                "history": [], "method": None, "why": "no uncertain parameter to search"}
    start = samples.loc[samples["margin"].astype(float).idxmin()] if len(samples) and \
        samples["margin"].notna().any() else None
    fixed = {k: (int(start[k]) if start is not None else 0) for k in seeds}
    x0 = [to_box(dists[k], start[k]) if start is not None else 0.5 for k in names]
    pad = len(names) == 1
    if pad:
        x0.append(0.5)
    es = cma.CMAEvolutionStrategy(x0, SIGMA0, {"bounds": [0.0, 1.0], "seed": seed + 1,
                                               "verbose": -9, "maxfevals": budget})
    done: list[dict] = []
    history: list[float] = []
    best = math.inf
    while len(done) < budget:
        xs = es.ask()
        xs = xs[: budget - len(done)]
        runs = []
        for j, x in enumerate(xs):
            vals: dict[str, Any] = {k: from_box(dists[k], float(x[i])) for i, k in enumerate(names)}
            vals.update(fixed)
            runs.append(run_of(len(done) + j, vals, prefix="f"))
        index = [{"id": r["id"], "set": r["set"]} for r in done + runs]
        batch(runs, index)
        table = read_samples(folder, runs, keys)
        ys = [_f(v) for v in table["margin"]]
        done += runs
        best = min([best] + ys)
        history.append(best)
        if len(xs) == es.popsize:
            es.tell(xs, ys)
        if es.stop() and "maxfevals" not in es.stop():
            break
    table = read_samples(folder, done, keys)
    i = int(np.argmin([_f(v) for v in table["margin"]]))
    row = table.iloc[i]
    values = {k: (row[k].item() if hasattr(row[k], "item") else row[k]) for k in keys}
    worst = {"margin": _f(row["margin"]), "criterion": row["worst_criterion"], "run_id": row["run_id"],
             "parameters": values, "run": row["run"], "met": bool(row["met"]),
             "replay": replay_command(scenario, sets, values, stop_time)}
    return {"budget": budget, "runs": len(done), "method": "cma-es",
            "why": f"CMA-ES on the unit box of {len(names)} parameter(s), from the worst sample, "
                   f"step {SIGMA0}, population {es.popsize}" + (" (a padded second coordinate)" if pad else ""),
            "violation": bool(not row["met"] or worst["margin"] < 0), "worst": worst,
            "crashed": int((table["status"] != "ok").sum()), "history": history,
            "table": str(Path(folder) / "sweep.parquet")}
