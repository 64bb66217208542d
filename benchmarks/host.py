"""How busy the host is while the bench runs: a pure-Python loop of additions, timed before and
after the variants. The bench's times move with the host's load; this loop moves with it, so two
benches compare by it (docs/design.md, How performance is measured)."""
from __future__ import annotations

import time

__all__ = ["LOOP_ADDITIONS", "python_loop_s"]

#: additions in the loop
LOOP_ADDITIONS = 10 ** 7


def python_loop_s(n: int = LOOP_ADDITIONS) -> float:
    """Wall seconds of ``n`` integer additions in a Python ``for`` loop."""
    t0 = time.perf_counter()
    s = 0
    for i in range(n):
        s += i
    return time.perf_counter() - t0
