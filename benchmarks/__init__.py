"""Benchmarks of the co-simulation and its blocks; ``cosim bench`` (:mod:`benchmarks.cli`) prints
them. Nothing here is asserted by the tests beyond the report's lines (docs/design.md, "How
performance is measured").

One measurement per module:

``scenario``    one scenario's variants timed side by side, their ratios (``cosim bench``)
``variants``    the scenario loaded as each variant (blocks, plant FMU, every component as its FMU)
                and the master's timed loop over it
``monolithic``  the monolithic reference: plant and controller in one Exudyn solve
``replay``      components stepped alone on captured inputs; the plant's bare Exudyn step (the
                physics floor)
``overhead``    the master's own cost: an instrumented run, a hand-written loop, trivial components
``master``      the master against hand-written loops on trivial FMUs (``python -m benchmarks.master``)
``plant``       the plant's cost per step in process and through its FMU (``python -m benchmarks.plant``)
``controller``  the controller's per-sample cost, NumPy and compiled (``python -m benchmarks.controller``)
``profiling``   ``--profile``: own time per code area and function
``memory``      ``--memory``: RSS over a long run
``goals``       the goals printed beside the ratios
``trivial``     the trivial block of the overhead runs (also the simplest block of the tests)
"""
