"""Thin pythonfmu shell over a :class:`cosim.block.Block`, and a complete model description.

The shell forwards every FMI call to the block; it holds no physics. Value references are the
block's variable indices, so an FMU and the in-process block are addressed identically.

The linux64 binary is the project's runtime (:mod:`cosim.fmi.runtime`) when it compiles, else
pythonfmu's. Besides the shell's methods, the project's runtime reads and writes Real values
directly in ``shell.block.values`` (a list indexed by value reference); a NaN or an unknown
reference goes through the shell's ``set_real``, which records the error as on pythonfmu's binary.

pythonfmu's own modelDescription.xml lacks units, InitialUnknowns and output dependencies (fmpy's
validation rejects it and masters would see false algebraic loops), so :func:`build_fmu` replaces it
with one written from the block's declaration.
"""
from __future__ import annotations

import math

import importlib
import inspect
import shutil
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from typing import Any

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Causality, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Real, Integer, Boolean, String

from cosim.block import Block
from cosim.fmi import runtime as fmu_runtime
from cosim.atomic import atomic_path

_PYFMU_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
PROJECT_PACKAGES = ("cosim", "robots", "plant", "controller")
_ROOT = Path(__file__).resolve().parents[2]


class BlockSlave(Fmi2Slave):
    """Fmi2Slave forwarding to a block; subclasses set ``block_path`` and ``block_kwargs``."""

    block_path: str = ""
    block_kwargs: dict = {}
    requirements: tuple = ()

    def __init__(self, **fmi_kwargs):
        super().__init__(**fmi_kwargs)
        mod, cls = self.block_path.split(":")
        try:
            module = importlib.import_module(mod)
        except ImportError as exc:   # logged by the runtime as the instantiation's error
            import sys
            raise ImportError(f"{type(self).__name__}: the host Python ({sys.executable}, "
                              f"{sys.version.split()[0]}) lacks {exc.name or exc}; this FMU needs "
                              f"{', '.join(self.requirements) or 'its Python packages'} "
                              f"(resources/requirements.txt)") from None
        self.block: Block = getattr(module, cls)(**self.block_kwargs)
        self.start_inputs: dict[int, Any] | None = None    # an archive copy's, until its first step
        self._apply_start_values()
        self.pending_error: str | None = None
        self.last_error: str | None = None
        self.modelName = type(self).__name__
        self.description = self.block.description
        blk = self.block
        for i, v in enumerate(blk.variables):
            var = _PYFMU_TYPES[v.type](
                v.name, start=v.start, causality=getattr(Fmi2Causality, v.causality),
                variability=getattr(Fmi2Variability, v.variability), description=v.description,
                getter=(lambda i=i: blk.values[i]),
                setter=(lambda x, i=i: blk.values.__setitem__(i, x)))
            self.register_variable(var, nested=False)

    def _apply_start_values(self):
        """The start values an archive's copy of this FMU carries (``resources/start_values.json``,
        written by ``cosim export --ssp``): its scenario's parameters and its inputs' values at the
        start, so an importer that applies no SSD binding (fmpy's SSP simulator) starts the
        component as the scenario does. An importer's own settings come after and win."""
        import json
        import os

        path = os.path.join(self.resources or "", "start_values.json")
        if not self.resources or not os.path.isfile(path):
            return
        with open(path, encoding="utf-8") as f:
            values = json.load(f)
        blk = self.block
        self.start_inputs = {}
        for name, value in values.items():
            i = blk.vr.get(name)
            if i is None:
                continue
            kind = blk.variables[i].type
            if blk.variables[i].causality == "input":
                self.start_inputs[i] = value
            if kind == "Real":
                blk.set_real([i], [float(value)])
            elif kind == "Integer":
                blk.set_integer([i], [int(value)])
            elif kind == "Boolean":
                blk.set_boolean([i], [bool(value)])
            else:
                blk.set_string([i], [str(value)])

    # Fast paths: straight to the block's value list (and its NaN check), no per-variable lambdas.
    # In Initialization Mode a getter first brings the outputs to the current inputs (the native
    # runtime calls get_real instead of reading ``values`` then).
    def get_real(self, vrs):
        if self.block.in_initialization:
            self._initial_outputs()
        return self.block.get_real(vrs)

    def set_real(self, vrs, values):
        self._guard(self.block.set_real, vrs, values)

    def get_integer(self, vrs):
        if self.block.in_initialization:
            self._initial_outputs()
        return self.block.get_integer(vrs)

    def set_integer(self, vrs, values):
        self._guard(self.block.set_integer, vrs, values)

    def get_boolean(self, vrs):
        if self.block.in_initialization:
            self._initial_outputs()
        return self.block.get_boolean(vrs)

    def set_boolean(self, vrs, values):
        self._guard(self.block.set_boolean, vrs, values)

    def get_string(self, vrs):
        if self.block.in_initialization:
            self._initial_outputs()
        return self.block.get_string(vrs)

    def set_string(self, vrs, values):
        self._guard(self.block.set_string, vrs, values)

    def _initial_outputs(self):
        """The block's outputs in Initialization Mode; a failure is logged (the getter returns
        fmi2Error) and fails fmi2ExitInitializationMode."""
        if self.pending_error is None:
            self._guard(self.block.initial_outputs)
        else:
            self.log(self.pending_error, Fmi2Status.error)

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.block.setup_experiment(start_time, stop_time, tolerance)

    def enter_initialization_mode(self):
        self.block.enter_initialization_mode()

    def exit_initialization_mode(self):
        return self._guard(self.block.exit_initialization_mode)

    def _first_inputs(self):
        """Before an archive copy's first step: an importer that starts every connector at 0
        and sets the inputs from them (fmpy's SSP simulator) has set every input to 0 where the
        archive's start values, its outputs after cosim's initialisation, say otherwise; the
        inputs then keep those start values for the step, as an importer that exchanges the
        initial outputs sets them. Any other setting is the importer's and stands."""
        starts, self.start_inputs = self.start_inputs, None
        vals = self.block.values
        if any(vals[i] != 0 for i in starts) or all(v == 0 for v in starts.values()):
            return
        for i, v in starts.items():
            vals[i] = v

    def do_step(self, current_time, step_size):
        # the project's runtime (fmi2_pyslave.c, step_block) calls the block's do_step itself when
        # neither branch below applies, and hands an Exception to _failed alike
        if self.start_inputs:
            self._first_inputs()
        if self.pending_error is not None:
            return self._guard(self.block.do_step, current_time, step_size)
        try:   # _guard written out: this is the per-step call
            self.block.do_step(current_time, step_size)
            return True
        except Exception as exc:  # noqa: BLE001 - everything must become an FMI status
            return self._failed(exc)

    def terminate(self):
        self.block.terminate()

    def _guard(self, fn, *args):
        """Turn an exception into a failed FMI call with a logged one-line reason.

        An exception crossing pythonfmu's C boundary becomes fmi2Fatal and leaves the instance
        unusable (the importer may crash on the next call), so nothing is re-raised: a bad
        set_* is remembered and fails the next doStep / exitInitializationMode.
        """
        if self.pending_error is not None and fn in (self.block.do_step,
                                                     self.block.exit_initialization_mode):
            self.log(self.pending_error, Fmi2Status.error)   # the deferred reason, unchanged
            return False
        try:
            fn(*args)
            return True
        except Exception as exc:  # noqa: BLE001 - everything must become an FMI status
            return self._failed(exc)

    def _failed(self, exc):
        """Log a failed call's one-line reason and remember the first one; returns False."""
        msg = f"{type(exc).__name__}: {exc}"
        self.last_error = msg
        if self.pending_error is None:
            self.pending_error = msg
        self.log(msg, Fmi2Status.error)
        return False

    # The whole block state (Exudyn coordinates, learned weights), not only registered variables.
    def _get_fmu_state(self):
        return {"block": self.block.get_state()}

    def _set_fmu_state(self, state):
        self.block.set_state(state["block"])

    # Data only, with a version header (cosim.fmi.state_codec): a saved state is never code.
    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        from cosim.fmi.state_codec import encode_state
        return encode_state(state)

    @staticmethod
    def _fmu_state_from_bytes(data: bytes):
        from cosim.fmi.state_codec import decode_state
        return decode_state(data)


# --------------------------------------------------------------------------------------------
def model_description(block: Block, model_name: str, guid: str,
                      runtime: str = "cosim") -> ET.Element:
    """A complete FMI 2.0 CS modelDescription for ``block``; ``runtime`` names the linux64 binary
    (``cosim``: :mod:`cosim.fmi.runtime`, ``pythonfmu``: pythonfmu's own)."""
    from cosim.fmi import metadata as fmu_meta

    reqs = fmu_meta.requirements()
    needs = (f"Needs a {fmu_meta.python_requirement()} host with {', '.join(reqs)} "
             f"(resources/requirements.txt).")
    root = ET.Element("fmiModelDescription", dict(
        fmiVersion="2.0", modelName=model_name, guid=guid,
        description=f"{block.description.rstrip('. ')}. {needs}" if block.description else needs, **fmu_meta.header_attributes(),
        generationTool=f"cosim (pythonfmu shell, {runtime} runtime)", variableNamingConvention="structured",
        numberOfEventIndicators="0"))
    ET.SubElement(root, "CoSimulation", dict(
        modelIdentifier=model_name, needsExecutionTool="true",
        canHandleVariableCommunicationStepSize="true", canInterpolateInputs="false",
        canBeInstantiatedOnlyOncePerProcess="false", canGetAndSetFMUstate="true",
        canSerializeFMUstate="true", canNotUseMemoryManagementFunctions="true"))
    ud = fmu_meta.unit_definitions(v.unit for v in block.variables if v.type == "Real")
    if ud is not None:
        root.append(ud)
    cats = ET.SubElement(root, "LogCategories")
    for c in ("logStatusWarning", "logStatusError", "logAll"):
        ET.SubElement(cats, "Category", name=c)
    ET.SubElement(root, "DefaultExperiment", startTime="0.0",
                  stepSize=repr(float(getattr(block, "default_step_size", 1e-3))))
    tool = ET.SubElement(ET.SubElement(root, "VendorAnnotations"), "Tool", name="cosim")
    host = ET.SubElement(tool, "PythonHost", python=fmu_meta.python_requirement())
    for r in reqs:
        ET.SubElement(host, "Requirement", spec=r)
    mv = ET.SubElement(root, "ModelVariables")
    index = {}
    for i, v in enumerate(block.variables):
        index[v.name] = i + 1
        attrs = dict(name=v.name, valueReference=str(i), causality=v.causality,
                     variability=v.variability)
        unit = fmu_meta.fmi_unit(v.unit) if v.type == "Real" else None
        desc = v.description
        if v.type == "Real" and v.unit and unit is None and v.unit not in desc:
            desc = f"{desc} [{v.unit}]".strip()     # a unit without SI base exponents: stated here
        if desc:
            attrs["description"] = desc
        if v.causality == "output":
            attrs["initial"] = "calculated"
        elif v.causality in ("parameter", "input"):
            if v.causality == "parameter":
                attrs["initial"] = "exact"
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        tattrs: dict[str, str] = {}
        if v.causality != "output":
            tattrs["start"] = _fmt(v.start, v.type)
        if unit:
            tattrs["unit"] = unit
        if v.minimum is not None:
            tattrs["min"] = _fmt(v.minimum, v.type)
        if v.maximum is not None:
            tattrs["max"] = _fmt(v.maximum, v.type)
        ET.SubElement(sv, v.type, tattrs)
    ms = ET.SubElement(root, "ModelStructure")
    outs = [v for v in block.variables if v.causality == "output"]
    inputs = [v.name for v in block.variables if v.causality == "input"]
    if outs:
        on = ET.SubElement(ms, "Outputs")
        iu = ET.SubElement(ms, "InitialUnknowns")
        for v in outs:
            deps = inputs if v.depends_on is None else list(v.depends_on)
            a = dict(index=str(index[v.name]))
            a["dependencies"] = " ".join(str(index[d]) for d in deps)
            ET.SubElement(on, "Unknown", a)
            ET.SubElement(iu, "Unknown", dict(a))
    ET.indent(root)
    return root


def _fmt(x: Any, typ: str) -> str:
    if typ == "Real":
        x = float(x)
        if x != x or x in (math.inf, -math.inf):   # xs:double's spellings (repr gives 'nan', 'inf')
            return "NaN" if x != x else ("INF" if x > 0 else "-INF")
        return repr(x)
    if typ == "Boolean":
        return "true" if x else "false"
    return str(x)


_SHELL_HEADER = '''"""Generated FMU entry point: a thin shell over {block_path}."""
import importlib
import os as _os
import sys as _sys


def _forget_removed_packages():
    """The project packages an earlier instance imported from its own resources folder, since
    removed (fmpy's SSP simulator deletes an FMU's folder once it is freed), are imported again
    from this FMU's copy: what stays in memory of them would look for the rest in the folder
    that is gone."""
    for name in {packages!r}:
        where = getattr(_sys.modules.get(name), "__file__", None)
        if where and not _os.path.exists(where):
            root = _os.path.dirname(_os.path.dirname(where))
            for key in [k for k in _sys.modules if k == name or k.startswith(name + ".")]:
                del _sys.modules[key]
            _sys.path[:] = [p for p in _sys.path if p != root]


_forget_removed_packages()

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Causality, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real, String

from cosim.block import Block

_PYFMU_TYPES = {{"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}}


'''


def shell_source(model_name: str, block_path: str, block_kwargs: dict[str, Any]) -> str:
    """Source of the FMU's entry module: :class:`BlockSlave` itself, renamed and configured.

    pythonfmu's loader mishandles a slave class inherited from another module (the process
    crashes from the third instantiation on), so the class body is embedded, not imported.
    """
    body = inspect.getsource(BlockSlave).replace("class BlockSlave(Fmi2Slave):",
                                                 f"class {model_name}(Fmi2Slave):", 1)
    body = body.replace('    block_path: str = ""', f"    block_path = {block_path!r}", 1)
    body = body.replace("    block_kwargs: dict = {}", f"    block_kwargs = {block_kwargs!r}", 1)
    from cosim.fmi.metadata import requirements

    body = body.replace("    requirements: tuple = ()", f"    requirements = {tuple(requirements())!r}", 1)
    return _SHELL_HEADER.format(block_path=block_path, packages=PROJECT_PACKAGES) + body


def _resource_sources(block_module: str, stage_dir: Path) -> list[Path]:
    """The project packages, and the block's own module where it lies outside them (a block of
    the tests or the examples): that module with only the ``__init__.py`` of its parent packages."""
    srcs = [_stage(_ROOT / pkg, stage_dir) for pkg in PROJECT_PACKAGES]
    name = block_module.split(".")[0]
    if name in PROJECT_PACKAGES:
        # by name: once an FMU is loaded, its resources folder is on sys.path (appended), and a
        # project package first imported after that comes from the FMU's copy, not from _ROOT
        return srcs
    origin = Path(importlib.import_module(block_module).__file__).resolve()
    if origin.name == "__init__.py":
        origin = origin.parent
    parts = block_module.split(".")
    if len(parts) == 1:
        return srcs + [_stage(origin, stage_dir)]
    base = origin.parents[len(parts) - 1]          # the folder that holds the top-level package
    for i in range(1, len(parts)):                   # each parent package, with its __init__.py only
        rel = Path(*parts[:i])
        (stage_dir / rel).mkdir(parents=True, exist_ok=True)
        if (base / rel / "__init__.py").is_file():
            shutil.copy2(base / rel / "__init__.py", stage_dir / rel / "__init__.py")
    _stage(origin, stage_dir / Path(*parts[:-1]))
    return srcs + [stage_dir / parts[0]]


def _stage(src: Path, dest_dir: Path) -> Path:
    dst = dest_dir / src.name
    if src.is_dir() and src == _ROOT / "cosim":      # only the parts an FMU runs
        from cosim.fmi.metadata import COSIM_RESOURCES

        for rel in COSIM_RESOURCES:
            (dst / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src / rel, dst / rel)
    elif src.is_dir():
        shutil.copytree(src, dst, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.so", "*.so.sha1"))
    else:
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dst)
    return dst


def build_fmu(model_name: str, block_path: str, block_kwargs: dict[str, Any] | None,
              dest_dir: Path) -> Path:
    """Build ``dest_dir/model_name.fmu`` from a block, with the project packages as resources.

    Warns (:func:`cosim.fmi.runtime.check_pythonfmu`) if the installed pythonfmu is not a version
    the shell's and the runtime's reliance on its internals was checked against.
    """
    from pythonfmu.builder import FmuBuilder

    fmu_runtime.check_pythonfmu()

    dest_dir = Path(dest_dir)
    dest_dir.mkdir(parents=True, exist_ok=True)
    mod, cls = block_path.split(":")
    block = getattr(importlib.import_module(mod), cls)(**(block_kwargs or {}))
    with tempfile.TemporaryDirectory(prefix="cosim_fmu_") as tmp:
        tmp = Path(tmp)
        script = tmp / f"{model_name}.py"
        script.write_text(shell_source(model_name, block_path, block_kwargs or {}))
        staged = _resource_sources(mod, tmp / "pkgs")
        from cosim.fmi.metadata import python_requirement, requirements

        reqs = tmp / "pkgs" / "requirements.txt"
        reqs.write_text(f"# {model_name}.fmu runs in the host's Python ({python_requirement()}); "
                        f"it needs:\n" + "".join(f"{r}\n" for r in requirements()))
        staged.append(reqs)
        built = Path(FmuBuilder.build_FMU(script, dest=tmp / "out", project_files=staged,
                                          canGetAndSetFMUstate=True, canSerializeFMUstate=True))
        runtime = fmu_runtime.runtime_library()
        replace = {}
        if runtime is not None:
            replace[f"binaries/linux64/{model_name}.so"] = runtime.read_bytes()
        with zipfile.ZipFile(built) as zin:
            guid = ET.fromstring(zin.read("modelDescription.xml")).get("guid") or str(uuid.uuid4())
            md = model_description(block, model_name, guid,
                                   runtime="cosim" if runtime is not None else "pythonfmu")
            replace["modelDescription.xml"] = ET.tostring(md, encoding="UTF-8", xml_declaration=True)
            target = dest_dir / f"{model_name}.fmu"
            binary = f"binaries/linux64/{model_name}.so"
            if binary not in zin.namelist() and binary not in replace:
                import pythonfmu
                raise RuntimeError(f"{model_name}: pythonfmu ({pythonfmu.__file__}) packed no "
                                   f"{binary} and the project's runtime did not compile "
                                   f"({fmu_runtime.last_reason})")
            # atomic: a half-written FMU never carries the final name
            with atomic_path(target) as part, zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as zout:
                for item in zin.infolist():
                    zout.writestr(item, replace.pop(item.filename, None) or zin.read(item))
                for name, data in replace.items():     # a binary pythonfmu did not pack
                    zout.writestr(name, data)
    return target
