"""libcosim on the same FMUs: the variant's system exported as an SSP archive
(:func:`cosim.interop.ssp_export.export_ssp`, every component the FMU the main job runs) and stepped
by libcosim's fixed-step algorithm (libcosimpy) in this process, timed as the master's loop is:
loading, initialisation and the first step excluded. libcosimpy is in the ``test`` extra; without
it the result is a note.
"""
from __future__ import annotations

import gc
import tempfile
import time
from pathlib import Path

__all__ = ["time_libcosim"]

_now = time.perf_counter


def time_libcosim(scenario, overrides: dict, steps: int, step_size: float) -> dict:
    """``{"wall_s", "steps"}`` of ``steps - 1`` libcosim steps of ``step_size`` (s) after its
    first, on scenario ``scenario`` with ``overrides`` (the all-FMU variant's); ``{"skipped":
    why}`` without libcosimpy; ``{"error": ...}`` if a step fails."""
    try:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    except ImportError:
        return {"skipped": "libcosimpy not installed (pip install '.[test]')"}
    from cosim.interop.ssp_export import export_ssp

    log_output_level(CosimLogLevel.ERROR)
    with tempfile.TemporaryDirectory(prefix="cosim-bench-libcosim-") as d:
        ssp = Path(d) / "system.ssp"
        export_ssp(scenario, ssp, overrides)
        ex = CosimExecution.from_ssp_file(str(ssp), step_size=round(step_size * 1e9))   # ns
        try:
            if not ex.step(1):
                return {"error": f"libcosim's first step failed: {ex.status()}"}
            gc.collect()
            t0 = _now()
            ok = ex.step(steps - 1)
            wall = _now() - t0
            if not ok:
                return {"error": f"libcosim failed within {steps} steps: {ex.status()}"}
        finally:
            del ex
    return {"wall_s": wall, "steps": steps - 1}
