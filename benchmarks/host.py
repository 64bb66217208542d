"""How busy the host is while the bench runs: a pure-Python loop of additions, timed before and
after the variants. The bench's times move with the host's load; this loop moves with it, so two
benches compare by it (docs/design.md, How performance is measured)."""
from __future__ import annotations

import time

__all__ = ["LOOP_ADDITIONS", "python_loop_s"]

#: additions in the loop
LOOP_ADDITIONS = 10 ** 7

# run as a script's top level runs it (global names), the form the design record's figures use
_LOOP = compile("s = 0\nfor i in range(n):\n    s += i\n", "<host loop>", "exec")


def python_loop_s(n: int = LOOP_ADDITIONS) -> float:
    """Wall seconds of ``n`` integer additions in a top-level Python ``for`` loop."""
    t0 = time.perf_counter()
    exec(_LOOP, {"n": n})
    return time.perf_counter() - t0
