"""Per-step timeout for components that run in this interpreter (``experiment.step_timeout_s``).

Mechanism: a daemon watchdog thread polls (every ``timeout/10``, at least 10 ms) the master's
"current call" marker ``(plan, t, start)`` that the master sets around each ``doStep``. When one
call has lasted longer than the timeout, the watchdog raises :class:`StepTimeout` *asynchronously in
the thread that runs the master* (``PyThreadState_SetAsyncExc``). The exception surfaces at the
next Python bytecode that thread executes: inside an in-process block's ``step`` (the
BlockComponent turns it into a failed step), inside a pythonfmu FMU's Python code (the FMU shell
turns it into a failed ``fmi2DoStep``), or in the master right after the call returns. The master
then ends the run as failed, naming the component, the step time and the timeout.

Limits: the host process is never killed and no child process is used, so a call that never
returns to Python bytecode (an endless loop in native code: a C FMU, an Exudyn solve, a blocking
``time.sleep``) is noticed only when it returns. For those, run ``cosim run`` under an external
timeout (``timeout -s TERM``): SIGTERM ends the run as failed with the results so far, and the
periodic checkpoint ``results.partial.parquet`` survives even SIGKILL.
"""
from __future__ import annotations

import ctypes
import threading
import time

__all__ = ["StepTimeout", "Watchdog"]


class StepTimeout(Exception):
    """A component call exceeded ``experiment.step_timeout_s`` (raised asynchronously)."""


class Watchdog:
    def __init__(self, master, timeout: float):
        self.master, self.timeout = master, float(timeout)
        self.target = threading.get_ident()
        self.fired: tuple[str, float, float] | None = None   # (component, t, elapsed)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="cosim-watchdog", daemon=True)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        # a StepTimeout set but not yet delivered must not hit the caller later: it is delivered
        # here, at the next bytecodes of this thread, and dropped (the run already reports the
        # timeout). It is not withdrawn with PyThreadState_SetAsyncExc(id, NULL): that leaves
        # CPython's eval breaker armed, and a profiler started later in the process never returns.
        try:
            self._stop.set()
            self._thread.join()
            if self.fired is not None:
                for _ in range(3):
                    pass
        except StepTimeout:
            pass
        return False

    def _loop(self):
        poll = max(0.01, self.timeout / 10)
        while not self._stop.wait(poll):
            cur = self.master._cur
            if cur is None or self.fired is not None:
                continue
            elapsed = time.perf_counter() - cur[2]
            if elapsed > self.timeout and self.master._cur is cur:
                self.fired = (cur[0].name, cur[1], elapsed)
                ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self.target),
                                                           ctypes.py_object(StepTimeout))
