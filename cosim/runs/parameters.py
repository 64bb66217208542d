"""Where a run's numbers come from: the parameters each component's block class names a source
for (:meth:`cosim.block.Block.parameter_sources`: the values it takes from a named model's table,
a datasheet), recorded in ``provenance.json`` under ``parameters`` and shown in the report's
parameter table beside the scenario's own values."""
from __future__ import annotations

import sys
from typing import Any

from cosim.components.inprocess import block_class
from cosim.errors import InputError

__all__ = ["parameter_sources"]


def parameter_sources(scenario) -> dict[str, dict[str, Any]]:
    """``system.components.<name>.parameters.<parameter> -> {"value", "unit", "source"}`` for
    every component of the resolved ``scenario`` that names a block class with sources. A class
    that does not import or refuses its parameters names none, with a one-line warning: the run
    is over, and what it recorded stands."""
    out: dict[str, dict[str, Any]] = {}
    for name, comp in scenario.system.components.items():
        if not comp.block:
            continue
        try:
            rows = block_class(comp.block, name).parameter_sources(dict(comp.parameters))
        except (InputError, ValueError) as exc:
            print(f"warning: {name}: no parameter sources ({type(exc).__name__}: {exc})", file=sys.stderr)
            continue
        for param, (value, unit, source) in rows.items():
            out[f"system.components.{name}.parameters.{param}"] = {
                "value": value, "unit": str(unit), "source": str(source)}
    return out
