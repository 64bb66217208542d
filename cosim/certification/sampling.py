"""The samples of a certification: independent Monte-Carlo draws (``design="mc"``) or a Saltelli
design for Sobol indices (``design="sobol"``), each a run of the sweep engine
(``{"id", "set", "values"}``, as :func:`cosim.sweeps.grid.make_runs` makes them).

Sample ``i`` of seed ``s`` draws its uniforms from ``numpy.random.default_rng([s, i])``: the same
seed gives the same samples, and sample ``i`` is the same whatever ``--samples`` is, so a larger
certification into the same folder reuses the smaller one's runs. Each parameter's value is the
inverse CDF of its uniform (:func:`cosim.certification.distributions.ppf`); each seed an integer in
``[0, 2**31)``.
"""
from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from cosim.certification.distributions import ppf, set_text
from cosim.errors import InputError
from cosim.scenario.uncertainty import Distribution
from cosim.sweeps.grid import _run_id

__all__ = ["DESIGNS", "make_samples", "run_of", "saltelli_base", "SEED_HIGH"]

DESIGNS = ("mc", "sobol")
SEED_HIGH = 2 ** 31          #: seeds are drawn in [0, SEED_HIGH)


def run_of(i: int, values: Mapping[str, Any], prefix: str = "") -> dict:
    """The sweep engine's run for parameter values (``--set`` texts exact: ``repr`` of a float)."""
    st = {k: set_text(v) for k, v in values.items()}
    rid = _run_id(i, st)
    return {"id": prefix + rid, "set": st, "values": dict(values)}


def _seeds(rng: np.random.Generator, seeds: Sequence[str]) -> dict[str, int]:
    return {k: int(rng.integers(0, SEED_HIGH)) for k in seeds}


def saltelli_base(n: int, d: int) -> int:
    """The base size of a Saltelli design of at most ``n`` runs over ``d`` parameters
    (``N (2 d + 2)`` runs, ``N`` a power of two): 0 when not even ``N = 2`` fits."""
    per = 2 * d + 2
    base = 1
    while base * 2 * per <= n:
        base *= 2
    return base if base >= 2 else 0


def make_samples(dists: Mapping[str, Distribution], seeds: Sequence[str], n: int, seed: int,
                 design: str = "mc") -> tuple[list[dict], np.ndarray | None]:
    """The runs, and for ``sobol`` the design's points in [0, 1)^d (rows in run order) that
    :func:`cosim.certification.sensitivity.sobol` reads back."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise InputError(f"--samples: must be an integer >= 1, got {n!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"--seed: must be an integer >= 0, got {seed!r}")
    if design not in DESIGNS:
        raise InputError(f"--design: expected one of {', '.join(DESIGNS)}, got {design!r}")
    keys = list(dists)
    if design == "mc":
        runs = []
        for i in range(n):
            rng = np.random.default_rng([seed, i])
            u = rng.random(len(keys))
            vals: dict[str, Any] = {k: ppf(dists[k], float(x)) for k, x in zip(keys, u)}
            vals.update(_seeds(rng, seeds))
            runs.append(run_of(i, vals))
        return runs, None
    if not keys:
        raise InputError("--design sobol: the uncertainty set has no parameters")
    base = saltelli_base(n, len(keys))
    if base == 0:
        raise InputError(f"--design sobol: --samples {n} is fewer than the {4 * (2 * len(keys) + 2)} "
                         f"runs the smallest Saltelli design over {len(keys)} parameters needs")
    from SALib.sample import sobol as salib_sobol

    problem = {"num_vars": len(keys), "names": keys, "bounds": [[0.0, 1.0]] * len(keys)}
    pts = salib_sobol.sample(problem, base, calc_second_order=True, scramble=True, seed=seed)
    pts = np.clip(pts, 0.0, np.nextafter(1.0, 0.0))
    runs = []
    for i, u in enumerate(pts):
        rng = np.random.default_rng([seed, i])
        vals = {k: ppf(dists[k], float(x)) for k, x in zip(keys, u)}
        vals.update(_seeds(rng, seeds))
        runs.append(run_of(i, vals))
    return runs, pts
