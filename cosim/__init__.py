"""cosim: the co-simulation framework (no physics; imports neither ``plant`` nor ``controller``).

Modules
-------
``scenario``
    Scenario schema and strict typed loading (``schema``, ``typed``), ``--set`` overrides, SSP.
``system``
    Components, connections and loop detection of one scenario.
``block``
    The block contract (declared variables plus ``step(t, h)``) that plants and controllers implement.
``components``
    The component interface the master drives: a block in process or an FMU through fmpy.
``master``
    The communication-step plan, the fixed-step and adaptive algorithms, the monitors the loop
    calls (safety limits, step watchdog), and ``run_scenario``.
``results``
    Recorder, atomic writes, the run folder, metrics (``metrics.json``) and provenance.
``fmi``
    FMU export (pythonfmu shell, complete model description), the native FMI runtime, the catalog
    of FMUs that ``cosim build`` makes (entry points ``cosim.fmus``).
``report``
    Run and comparison pages from saved results (Jinja templates in ``templates/``).
``ops``, ``codegen``
    One law evaluated on NumPy and on CasADi symbols; C code generation and its compiled cache.
``sweeps``
    Parameter grids and Monte-Carlo samples on Dask.
``certification``
    Certification over a population of patients (``cosim certify``): the Clopper-Pearson bound,
    the worst case, falsification, sensitivity.
``cli``
    The ``cosim`` command; packages above the framework add commands (entry points
    ``cosim.commands``).
``api``
    The Python API below, which the command line is built on (docs/python.md).

Python API
----------
``run(scenario, set=..., step_size=..., master=..., use=..., out=None) -> Run``;
``load_run(folder) -> Run``; ``compare(runs, labels, out=...)``; ``scenarios()``;
``sweep(scenario, grid, workers=...) -> Sweep``; ``stability(scenario, ...) -> dict``;
``certify(scenario, samples, ...) -> Certification``.
Errors: ``InputError`` (bad input), ``RunFailed`` (failed run), ``CriteriaFailed`` (failed criteria),
``SimulationFailed`` (their base for a failed simulation). ``dir(cosim)`` lists these names
(docs/python.md)::

    import cosim
    run = cosim.run("liver-scan")      # a notebook cell ending in `run` shows its verdict
    run.metrics["scan_force_rms_error_N"]

The layering and the data flow of a run are drawn in ``docs/architecture.md``.
"""

__all__ = ["run", "load_run", "compare", "scenarios", "sweep", "stability", "certify", "Run", "Sweep", "RunFailed",
           "CriteriaFailed", "InputError", "SimulationFailed", "__version__"]


def __dir__() -> list[str]:
    # the public names load on first use (below), so they are listed here for dir() and completion
    return sorted(set(globals()) | set(__all__))


def __getattr__(name: str):
    # the API loads on first use, so that ``import cosim`` (and the CLI's start) stays light
    if name == "__version__":
        from importlib.metadata import version
        return version("cosim-tissue")
    if name in ("InputError", "SimulationFailed"):
        from cosim import errors
        return getattr(errors, name)
    if name in __all__:
        from cosim import api
        return getattr(api, name)
    raise AttributeError(f"module 'cosim' has no attribute {name!r}")
