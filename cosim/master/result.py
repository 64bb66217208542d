"""The outcome of a run: status, counters, timings and the recorded table."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.results.recorder import Recorder

__all__ = ["RunResult"]


@dataclass
class RunResult:
    """What :meth:`cosim.master.Master.run` returns (times in s, energies in J)."""
    status: str                          # "ok" | "failed"
    master: str
    step_size_s: float
    sim_time_s: float                    # simulated time reached
    wall_time_s: float
    realtime_factor: float | None
    steps: int                           # accepted communication steps (base grid points advanced)
    rejected_steps: int = 0
    component_steps: dict[str, int] = field(default_factory=dict)   # doStep calls (incl. trials)
    energy_residual_J: dict[str, float] = field(default_factory=dict)  # sum over steps of |residual|
    energy_residual_signed_J: dict[str, float] = field(default_factory=dict)
    adaptive: bool = False
    h_used_min_s: float | None = None
    h_used_max_s: float | None = None
    failed_time_s: float | None = None
    failed_component: str | None = None
    reason: str | None = None
    safety_events: list = field(default_factory=list)   # breaches: {time_s, signal, value, ...}
    recorder: Recorder | None = None
    out_dir: Path | None = None
    scenario: Any = None                 # the resolved Scenario the run was made from
    fmus: dict[str, str] = field(default_factory=dict)   # component -> FMU path, for provenance
    prediction: dict | None = None       # cosim.prediction's answer before the run; None = not asked
    parameters: list = field(default_factory=list)   # cosim.system.parameter_rows of the run
    setup_wall_s: float | None = None    # loading and building before Master.run (cosim.runs.scenario)

    def stats(self) -> dict[str, Any]:
        keys = ("status", "master", "step_size_s", "sim_time_s", "wall_time_s", "realtime_factor",
                "steps", "rejected_steps", "component_steps", "energy_residual_J",
                "energy_residual_signed_J", "adaptive", "h_used_min_s", "h_used_max_s",
                "failed_time_s", "failed_component", "reason", "safety_events", "setup_wall_s")
        return {k: getattr(self, k) for k in keys}

    def data(self) -> dict:
        """Recorded columns as NumPy arrays (``time`` plus ``comp.var``)."""
        return self.recorder.data() if self.recorder is not None else {}
