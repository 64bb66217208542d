"""Where the project's own files are: the folder the ``cosim`` package was installed from (the
repository in a checkout or an editable install) and the named scenarios shipped with it.

Relative FMU paths in a scenario fall back to :data:`ROOT`, and sweep workers start there, so a
scenario that names ``fmus/PlantPanda.fmu`` finds what ``cosim build`` wrote in a checkout.
"""
from __future__ import annotations

from pathlib import Path

__all__ = ["ROOT", "SCENARIO_DIR"]

#: the folder above the ``cosim`` package (the repository root in a checkout)
ROOT = Path(__file__).resolve().parents[1]
#: the named scenarios (``cosim run NAME``)
SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"
