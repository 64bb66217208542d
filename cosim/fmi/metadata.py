"""What an FMU's model description says about itself beyond its variables: tool, version, author,
licence, generation time, the Python host it needs, and its units' SI base exponents.

The FMUs are Python FMUs: their binary runs the shell in the host process's Python (or one it
starts), which must have the packages of :func:`requirements` (written to
``resources/requirements.txt`` and into the description).
"""
from __future__ import annotations

import os
import sys
import time
import xml.etree.ElementTree as ET
from importlib.metadata import PackageNotFoundError, metadata, version

from cosim.fmi.units import base_unit

__all__ = ["DIST", "FMU_PACKAGES", "requirements", "header_attributes", "unit_definitions",
           "fmi_unit", "COSIM_RESOURCES"]

DIST = "cosim-tissue"
#: the third-party packages the FMUs import when they run (the shell, the blocks, their laws)
FMU_PACKAGES = ("numpy", "scipy", "casadi", "exudyn", "pythonfmu")
#: the parts of the ``cosim`` package an FMU runs (the block contract, the law backends, the C
#: code cache, the phase codes); the CLI, sweeps, reports, scenarios and the master stay out of
#: its resources
COSIM_RESOURCES = ("__init__.py", "block.py", "ops.py", "codegen.py", "compile_cache.py", "errors.py",
                   "atomic.py", "phases.py")


def requirements() -> list[str]:
    """``name==version`` of :data:`FMU_PACKAGES` as installed where the FMU is built."""
    out = []
    for name in FMU_PACKAGES:
        try:
            out.append(f"{name}=={version(name)}")
        except PackageNotFoundError:
            out.append(name)
    return out


def python_requirement() -> str:
    return f"Python {sys.version_info.major}.{sys.version_info.minor}"


def _meta(key: str, default: str) -> str:
    try:
        value = metadata(DIST).get(key)
    except PackageNotFoundError:
        value = None
    return value or default


def header_attributes() -> dict[str, str]:
    """author, version, copyright/licence and generationDateAndTime (UTC; ``SOURCE_DATE_EPOCH``
    pins it for reproducible builds)."""
    try:
        v = version(DIST)
    except PackageNotFoundError:
        v = "0"
    stamp = float(os.environ.get("SOURCE_DATE_EPOCH", time.time()))
    author = _meta("Author", "") or _meta("Author-email", "cosim-tissue maintainers").split("<")[0].strip()
    licence = _meta("License-Expression", "") or _meta("License", "") or "not declared by the distribution"
    return {"author": author or "cosim-tissue maintainers", "version": v,
            "license": licence,
            "generationDateAndTime": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(stamp))}


def fmi_unit(unit: str) -> str | None:
    """The unit name written in the model description: the block's own string when it has SI base
    exponents (:func:`cosim.fmi.units.base_unit`), else None (no ``unit`` attribute)."""
    return unit if unit and base_unit(unit) is not None else None


def unit_definitions(units) -> ET.Element | None:
    """``<UnitDefinitions>`` with a ``<BaseUnit>`` (SI exponents and factor) per unit."""
    names = sorted({u for u in units if fmi_unit(u)})
    if not names:
        return None
    ud = ET.Element("UnitDefinitions")
    for u in names:
        factor, exps = base_unit(u)
        attrs = {k: str(v) for k, v in exps.items()}
        if factor != 1.0:
            attrs["factor"] = repr(factor)
        ET.SubElement(ET.SubElement(ud, "Unit", name=u), "BaseUnit", attrs)
    return ud
