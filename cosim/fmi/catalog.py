"""The FMUs ``cosim build`` makes: model name -> (block class path, constructor arguments).

Packages declare their FMUs as entry points of the group ``cosim.fmus`` (in ``pyproject.toml``:
``PlantPanda = "plant.block:PandaPlant"``), so the framework names no physics package.
"""
from __future__ import annotations

from importlib.metadata import entry_points

__all__ = ["fmus"]


def fmus() -> dict[str, tuple[str, dict]]:
    """Every declared FMU, sorted by the order of declaration."""
    return {ep.name: (ep.value, {}) for ep in entry_points(group="cosim.fmus")}
