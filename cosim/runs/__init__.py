"""One run of a scenario, end to end: load and override it, build its system, run the master,
write the run folder (:mod:`.scenario`, :mod:`.folder`), and the run's exit code (:mod:`.exit`)."""
from cosim.runs.scenario import run_scenario

__all__ = ["run_scenario"]
