"""The certified fraction: the exact one-sided Clopper-Pearson lower bound on the probability that
a sample meets every criterion, and how many runs a claimed level needs (docs/design.md,
Certification)."""
from __future__ import annotations

import math

__all__ = ["lower_bound", "runs_needed"]


def _check(confidence: float) -> float:
    if isinstance(confidence, bool) or not isinstance(confidence, (int, float)) \
            or not 0 < confidence < 1:
        from cosim.errors import InputError

        raise InputError(f"--confidence: must be in (0, 1), got {confidence!r}")
    # alpha as the confidence is written (1 - 0.95 is 0.05, not 0.050000000000000044)
    from decimal import Decimal

    return float(1 - Decimal(repr(float(confidence))))


def lower_bound(k: int, n: int, confidence: float = 0.95) -> float:
    """The one-sided lower ``confidence`` bound on p from ``k`` successes in ``n`` independent
    trials: ``beta.ppf(alpha, k, n - k + 1)`` (0 for k = 0, ``alpha ** (1 / n)`` for k = n, its
    closed form)."""
    alpha = _check(confidence)
    if not 0 <= k <= n or n < 1:
        raise ValueError(f"need 0 <= k <= n and n >= 1, got k={k}, n={n}")
    if k == 0:
        return 0.0
    if k == n:
        return alpha ** (1.0 / n)
    from scipy.stats import beta

    return float(beta.ppf(alpha, k, n - k + 1))


def runs_needed(level: float, confidence: float = 0.95) -> int:
    """The fewest runs, all meeting every criterion, whose :func:`lower_bound` reaches ``level``:
    the smallest n with ``alpha ** (1 / n) >= level``."""
    alpha = _check(confidence)
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level!r}")
    n = max(1, math.ceil(math.log(alpha) / math.log(level)))
    while alpha ** (1.0 / n) < level:     # the float rounding of the logarithms' ratio
        n += 1
    while n > 1 and alpha ** (1.0 / (n - 1)) >= level:
        n -= 1
    return n
