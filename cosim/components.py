"""Components behind one interface: an FMI 2.0 CS FMU (fmpy ``FMU2Slave``) or an in-process Block.

Both are addressed by variable name -> value reference (for a Block the variable index, as in its
FMU). The master uses only this interface; it knows nothing of what a component computes.

Hot-loop calls take value-reference *handles* prepared once (:meth:`Component.real_port`):
for an FMU a pair of preallocated ctypes arrays, so a step allocates nothing on the FMI side.
"""
from __future__ import annotations

import importlib
import itertools
import os
from dataclasses import dataclass
from operator import itemgetter
from pathlib import Path
from typing import Any, Sequence

from cosim.errors import InputError

__all__ = ["VarInfo", "Component", "BlockComponent", "FMUComponent", "StepFailed",
           "extracted_fmu", "open_component"]


class StepFailed(Exception):
    """A component call failed; ``reason`` is the component's own logged message."""

    def __init__(self, component: str, call: str, reason: str):
        super().__init__(f"{component}: {call} failed: {reason}")
        self.component, self.call, self.reason = component, call, reason


@dataclass(frozen=True)
class VarInfo:
    name: str
    vr: int
    type: str            # Real | Integer | Boolean | String
    causality: str       # parameter | calculatedParameter | input | output | local | independent
    unit: str
    description: str
    start: Any
    depends_on: tuple[str, ...] | None   # outputs: inputs with direct feedthrough (None = all)


class Component:
    """Common interface. Subclasses: :class:`BlockComponent`, :class:`FMUComponent`."""

    kind = "?"
    #: FMI doStep's noSetFMUStatePriorToCurrentPoint (blocks ignore it); cleared by the adaptive
    #: master, which rolls rejected steps back with setFMUstate
    no_set_prior = True

    def __init__(self, name: str, variables: dict[str, VarInfo], source: str):
        self.name = name
        self.variables = variables
        self.source = source

    # -- names ------------------------------------------------------------------------------
    def var(self, name: str, key: str = "") -> VarInfo:
        try:
            return self.variables[name]
        except KeyError:
            raise InputError(f"{key + ': ' if key else ''}component {self.name!r} ({self.source}) "
                             f"has no variable {name!r}") from None

    def outputs(self) -> list[VarInfo]:
        return [v for v in self.variables.values() if v.causality == "output"]

    def inputs(self) -> list[VarInfo]:
        return [v for v in self.variables.values() if v.causality == "input"]

    # -- lifecycle ---------------------------------------------------------------------------
    def set_parameters(self, params: dict[str, Any], key: str = "") -> None:
        """Set start values by name, type-checked against the variable declarations.

        ``name[*]: [x1, x2, ...]`` sets a whole vector ``name[1]``, ``name[2]``, ... at once.
        """
        groups: dict[str, tuple[list[int], list[Any]]] = {}
        for n, x in self._expand_vectors(params, key).items():
            v = self.var(n, f"{key}.{n}" if key else "")
            where = f"{key}.{n}" if key else f"{self.name}.{n}"
            if v.causality not in ("parameter", "input", "local") and v.causality != "calculatedParameter":
                raise InputError(f"{where}: {v.causality} {n!r} cannot be set")
            if v.type == "String" and isinstance(x, (int, float)) and not isinstance(x, bool):
                x = str(x)  # e.g. --set ...force.setpoints=7 (a one-element list of numbers)
            ok = {"Real": isinstance(x, (int, float)) and not isinstance(x, bool),
                  "Integer": isinstance(x, int) and not isinstance(x, bool),
                  "Boolean": isinstance(x, bool),
                  "String": isinstance(x, str)}[v.type]
            if not ok:
                raise InputError(f"{where}: expected a {v.type} value, got {x!r}")
            vrs, vals = groups.setdefault(v.type, ([], []))
            vrs.append(v.vr)
            vals.append(float(x) if v.type == "Real" else x)
        for t, (vrs, vals) in groups.items():
            getattr(self, f"set_{t.lower()}")(vrs, vals)

    def _expand_vectors(self, params: dict[str, Any], key: str) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for n, x in params.items():
            if not n.endswith("[*]"):
                out[n] = x
                continue
            where = f"{key}.{n}" if key else f"{self.name}.{n}"
            base = n[:-3]
            size = 0
            while f"{base}[{size + 1}]" in self.variables:
                size += 1
            if size == 0:
                raise InputError(f"{where}: component {self.name!r} ({self.source}) has no "
                                 f"vector variable {base!r}")
            if not isinstance(x, (list, tuple)) or len(x) != size:
                raise InputError(f"{where}: expected a list of {size} values, got {x!r}")
            out.update({f"{base}[{i + 1}]": xi for i, xi in enumerate(x)})
        return out

    def setup(self, start_time: float, stop_time: float | None) -> None:
        raise NotImplementedError

    def enter_initialization(self) -> None:
        raise NotImplementedError

    def exit_initialization(self) -> None:
        raise NotImplementedError

    def do_step(self, t: float, h: float) -> None:
        raise NotImplementedError

    def get_state(self) -> Any:
        raise NotImplementedError

    def set_state(self, state: Any) -> None:
        raise NotImplementedError

    def free_state(self, state: Any) -> None:
        pass

    def terminate(self) -> None:
        pass

    # -- typed access (names of FMI) ------------------------------------------------------------
    def get_real(self, vrs: Sequence[int]) -> list[float]:
        raise NotImplementedError

    def set_real(self, vrs: Sequence[int], values: Sequence[float]) -> None:
        raise NotImplementedError

    get_integer = get_boolean = get_string = get_real
    set_integer = set_boolean = set_string = set_real

    def get_any(self, vrs_by_type: dict[str, list[int]]) -> dict[str, list]:
        return {t: getattr(self, f"get_{t.lower()}")(v) for t, v in vrs_by_type.items()}

    # -- hot loop -----------------------------------------------------------------------------
    def real_port(self, vrs: Sequence[int]):
        """Prepared handle for :meth:`read` / :meth:`write` of these Real value references."""
        return list(vrs)

    def read(self, port) -> Sequence[float]:
        return self.get_real(port)

    def write(self, port, values: Sequence[float]) -> None:
        self.set_real(port, values)


# ================================================================================================
class _BlockPort(list):
    """Value references of a block port plus a prepared gather (``get(values) -> tuple``)."""

    def __init__(self, vrs):
        super().__init__(vrs)
        if len(self) == 1:
            i = self[0]
            self.get = lambda v, i=i: (v[i],)
        elif self:
            self.get = itemgetter(*self)
        else:
            self.get = lambda v: ()


class BlockComponent(Component):
    """An in-process :class:`cosim.block.Block`."""

    kind = "block"

    def __init__(self, name: str, block_path: str, block_kwargs: dict | None = None, key: str = ""):
        mod, _, cls = block_path.partition(":")
        try:
            klass = getattr(importlib.import_module(mod), cls)
        except (ImportError, AttributeError) as exc:
            raise InputError(f"{key or name}.block: cannot import {block_path!r}: {exc}") from None
        try:
            self.block = klass(**(block_kwargs or {}))
        except (TypeError, ValueError) as exc:
            raise InputError(f"{key or name}.block: {block_path}({block_kwargs}): {exc}") from None
        variables = {v.name: VarInfo(v.name, i, v.type, v.causality, v.unit, v.description, v.start,
                                     v.depends_on) for i, v in enumerate(self.block.variables)}
        super().__init__(name, variables, block_path)
        b = self.block
        self.get_real = b.get_real
        self.set_real = b.set_real
        self.get_integer = b.get_integer
        self.set_integer = b.set_integer
        self.get_boolean = b.get_boolean
        self.set_boolean = b.set_boolean
        self.get_string = b.get_string
        self.set_string = b.set_string
        self.write = b.set_real

    def real_port(self, vrs):
        return _BlockPort(vrs)

    def read(self, port):
        # a prepared port gathers with one C-level itemgetter (the block's values list may be
        # replaced by set_state, so it is looked up per call); a plain list goes through get_real
        g = getattr(port, "get", None)
        return g(self.block.values) if g is not None else self.block.get_real(port)

    def _call(self, call, fn, *args):
        try:
            return fn(*args)
        except Exception as exc:  # noqa: BLE001 - any block error fails the run, with the reason
            raise StepFailed(self.name, call, f"{type(exc).__name__}: {exc}") from exc

    def setup(self, start_time, stop_time):
        self._call("setup_experiment", self.block.setup_experiment, start_time, stop_time)

    def enter_initialization(self):
        self._call("enter_initialization_mode", self.block.enter_initialization_mode)

    def exit_initialization(self):
        self._call("exit_initialization_mode", self.block.exit_initialization_mode)

    def do_step(self, t, h):
        try:
            self.block.do_step(t, h)
        except Exception as exc:  # noqa: BLE001
            raise StepFailed(self.name, f"do_step(t={t:.9g}, h={h:.9g})",
                             f"{type(exc).__name__}: {exc}") from exc

    def get_state(self):
        return self.block.get_state()

    def set_state(self, state):
        self.block.set_state(state)

    def terminate(self):
        self._call("terminate", self.block.terminate)


# ================================================================================================
_EXTRACTED: dict[tuple[str, float], str] = {}
_MODEL_DESC: dict[str, Any] = {}


def extracted_fmu(path: Path) -> tuple[str, Any]:
    """``(unzip_dir, model_description)``: each FMU file is extracted once per process.

    pythonfmu FMUs run in the host interpreter, so every instance of one FMU file must share
    one extraction (the cache key is the resolved path and its modification time).
    """
    from fmpy import extract, read_model_description

    p = str(Path(path).resolve())
    key = (p, os.path.getmtime(p))
    d = _EXTRACTED.get(key)
    if d is None:
        d = extract(p)
        _EXTRACTED[key] = d
        _MODEL_DESC[d] = read_model_description(p)
    return d, _MODEL_DESC[d]


def exit_process(code: int) -> None:
    """End a command-line process with ``code``.

    When pythonfmu FMUs were loaded, the interpreter's own finalisation can abort in their native
    library (SIGABRT, heap corruption while tearing down the Python objects it hosts), turning a
    finished run's exit code into -6. Every result file is already written atomically at this
    point, so the process flushes its streams and leaves without finalisation.
    """
    import sys

    if _EXTRACTED:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


_LOG_ENV = itertools.count(1)
_LOG_TARGETS: dict[int, list[str]] = {}     # componentEnvironment -> that instance's messages
_LOG_ADDRESS: list[int] = []


def _log_dispatch(env: int, status: int, category: str, message: str) -> None:
    if status >= 2:    # discard, error, fatal
        target = _LOG_TARGETS.get(env)
        if target is not None:
            target.append(message)


def _log_dispatch_address(fast) -> int:
    if not _LOG_ADDRESS:
        _LOG_ADDRESS.append(fast.set_log_dispatch(_log_dispatch))
    return _LOG_ADDRESS[0]


class _PortArrays:
    __slots__ = ("vr", "val", "n", "doubles", "vr_addr", "val_addr")

    def __init__(self, vrs):
        from ctypes import addressof
        from fmpy.fmi2 import fmi2Real, fmi2ValueReference

        self.n = len(vrs)
        self.vr = (fmi2ValueReference * self.n)(*vrs)
        self.val = (fmi2Real * self.n)()
        # a typed view of the same memory: tolist() is C-speed (ctypes' own slice goes per element)
        self.doubles = memoryview(self.val).cast("B").cast("d")
        self.vr_addr, self.val_addr = addressof(self.vr), addressof(self.val)


class FMUComponent(Component):
    """An FMI 2.0 co-simulation FMU through fmpy's ``FMU2Slave``; in the hot loop the per-step
    calls go through ``cosim_fmi2_call`` (:mod:`cosim.fmi.runtime`), else raw ctypes."""

    kind = "fmu"

    def __init__(self, name: str, path: Path, key: str = ""):
        from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
        from fmpy import calloc, free

        path = Path(path)
        if not path.is_file():
            raise InputError(f"{key or name}.fmu: FMU file {str(path)!r} not found "
                             f"(build it with `cosim build`)")
        try:
            unzip, md = extracted_fmu(path)
        except Exception as exc:  # noqa: BLE001 - corrupt file
            raise InputError(f"{key or name}.fmu: cannot read {str(path)!r}: {exc}") from None
        if md.coSimulation is None:
            raise InputError(f"{key or name}.fmu: {str(path)!r} is not a co-simulation FMU")
        self.md = md
        index = {i + 1: v for i, v in enumerate(md.modelVariables)}
        deps = {o.variable.name: o.dependencies for o in md.outputs}
        variables = {}
        for v in md.modelVariables:
            d: tuple[str, ...] | None = ()
            if v.causality == "output":
                dl = deps.get(v.name)
                d = None if dl is None else tuple(x.name for x in dl
                                                  if x.causality == "input")
            start = v.start
            if start is not None and v.type in ("Real",):
                start = float(start)
            variables[v.name] = VarInfo(v.name, v.valueReference, v.type, v.causality, v.unit or "",
                                        v.description or "", start, d)
        super().__init__(name, variables, str(path))
        del index
        self.messages: list[str] = []   # discard / error / fatal messages of this instance
        from cosim.fmi.runtime import call_module

        fast = call_module()
        cb = fmi2CallbackFunctions()
        # Not fmpy's logger proxy: it keeps one global target, so with several FMUs every message
        # went to the last instance's logger (and to a freed callback once that one was gone).
        if fast is not None:        # formatted in C, routed by componentEnvironment
            self._env = next(_LOG_ENV)
            _LOG_TARGETS[self._env] = self.messages
            cb.logger = fmi2CallbackLoggerTYPE(_log_dispatch_address(fast))
            cb.componentEnvironment = self._env
        else:                       # per instance; printf arguments of a message stay unformatted
            def _logger(env, instance, status, category, message):
                if status >= 2:
                    self.messages.append(message.decode("utf-8", "replace") if message else "")

            self._logger = _logger
            cb.logger = fmi2CallbackLoggerTYPE(_logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._callbacks = cb        # keep alive
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                               modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        try:
            self.slave.instantiate(callbacks=cb, loggingOn=True)
        except Exception as exc:  # noqa: BLE001
            raise StepFailed(name, "instantiate", self._reason(exc)) from exc
        f = self.slave._functions
        self._c = self.slave.component
        self._getReal, self._setReal, self._doStep = f["fmi2GetReal"], f["fmi2SetReal"], f["fmi2DoStep"]
        if fast is not None:    # the hot calls from C: read / write / do_step rebound per instance
            from ctypes import c_void_p, cast

            c = self._c
            get_fn, set_fn, step_fn = (cast(fn, c_void_p).value
                                       for fn in (self._getReal, self._setReal, self._doStep))
            get_real, set_real, do_step = fast.get_real, fast.set_real, fast.do_step

            def read(port):
                out = get_real(get_fn, c, port.vr_addr, port.val_addr, port.n)
                if out.__class__ is int:
                    raise StepFailed(self.name, "getReal", self._reason())
                return out

            def write(port, values):
                if set_real(set_fn, c, port.vr_addr, port.val_addr, port.n, values) > 1:
                    raise StepFailed(self.name, "setReal", self._reason())

            def step(t, h):
                if do_step(step_fn, c, t, h, self.no_set_prior) > 1:
                    raise StepFailed(self.name, f"doStep(t={t:.9g}, h={h:.9g})", self._reason())

            self.read, self.write, self.do_step = read, write, step
        self._alive = True

    def _reason(self, exc: BaseException | None = None) -> str:
        if self.messages:
            return self.messages[-1]
        return str(exc) if exc is not None else "no message logged"

    def _fmi(self, call, fn, *args):
        try:
            return fn(*args)
        except Exception as exc:  # noqa: BLE001 - fmpy raises FMICallException on status > warning
            raise StepFailed(self.name, call, self._reason(exc)) from exc

    # typed access (not in the hot loop)
    def get_real(self, vrs):
        return self._fmi("getReal", self.slave.getReal, list(vrs))

    def set_real(self, vrs, values):
        self._fmi("setReal", self.slave.setReal, list(vrs), [float(x) for x in values])

    def get_integer(self, vrs):
        return self._fmi("getInteger", self.slave.getInteger, list(vrs))

    def set_integer(self, vrs, values):
        self._fmi("setInteger", self.slave.setInteger, list(vrs), [int(x) for x in values])

    def get_boolean(self, vrs):
        return [bool(x) for x in self._fmi("getBoolean", self.slave.getBoolean, list(vrs))]

    def set_boolean(self, vrs, values):
        self._fmi("setBoolean", self.slave.setBoolean, list(vrs), [bool(x) for x in values])

    def get_string(self, vrs):
        return [s.decode() if isinstance(s, bytes) else s
                for s in self._fmi("getString", self.slave.getString, list(vrs))]

    def set_string(self, vrs, values):
        self._fmi("setString", self.slave.setString, list(vrs), [str(x) for x in values])

    # hot loop: preallocated ctypes arrays, raw function pointers, own status check
    def real_port(self, vrs):
        return _PortArrays(list(vrs))

    def read(self, port):
        if self._getReal(self._c, port.vr, port.n, port.val) > 1:
            raise StepFailed(self.name, "getReal", self._reason())
        # a list: assigning the ctypes array itself into a list slice converts element by element
        # through ctypes (8 us for 35 values; 0.5 us as val[:], 0.3 us through the typed view)
        return port.doubles.tolist()

    def write(self, port, values):
        port.val[:] = values
        if self._setReal(self._c, port.vr, port.n, port.val) > 1:
            raise StepFailed(self.name, "setReal", self._reason())

    def setup(self, start_time, stop_time):
        self._fmi("setupExperiment", self.slave.setupExperiment, None, start_time, stop_time)

    def enter_initialization(self):
        self._fmi("enterInitializationMode", self.slave.enterInitializationMode)

    def exit_initialization(self):
        self._fmi("exitInitializationMode", self.slave.exitInitializationMode)

    def do_step(self, t, h):
        if self._doStep(self._c, t, h, self.no_set_prior) > 1:
            raise StepFailed(self.name, f"doStep(t={t:.9g}, h={h:.9g})", self._reason())

    def get_state(self):
        return self._fmi("getFMUstate", self.slave.getFMUstate)

    def set_state(self, state):
        self._fmi("setFMUstate", self.slave.setFMUstate, state)

    def free_state(self, state):
        self._fmi("freeFMUstate", self.slave.freeFMUstate, state)

    def terminate(self):
        if not self._alive:
            return
        self._alive = False
        try:
            self.slave.terminate()
        except Exception:  # noqa: BLE001 - a failed instance may refuse; free it anyway
            pass
        try:
            # free the instance but keep the shared library loaded: pythonfmu's library hosts Python
            # objects of this interpreter, and unloading it (fmpy's freeInstance -> freeLibrary)
            # can corrupt the heap at exit. The extraction is cached per process anyway.
            self.slave.fmi2FreeInstance(self.slave.component)
        except Exception:  # noqa: BLE001
            pass
        _LOG_TARGETS.pop(getattr(self, "_env", None), None)


def open_component(name: str, spec, scenario_dir: Path | None, prefer: str | None = None,
                   key: str = "") -> Component:
    """Instantiate the component of a :class:`cosim.scenario.schema.ComponentSpec`.

    ``prefer`` (``fmu`` | ``block``) picks the source when both are declared (CLI ``--controller``);
    otherwise ``spec.use``, otherwise the block.
    """
    use = spec.use
    if spec.fmu is not None and spec.block is not None:
        use = prefer or use or "block"
    elif spec.fmu is not None:
        use = "fmu"
    else:
        use = "block"
    if use == "fmu":
        return FMUComponent(name, resolve_fmu_path(spec.fmu, scenario_dir), key=key)
    return BlockComponent(name, spec.block, spec.block_kwargs, key=key)


def resolve_fmu_path(p: str, scenario_dir: Path | None) -> Path:
    from cosim.scenario.schema import ROOT

    q = Path(os.path.expandvars(os.path.expanduser(p)))
    if q.is_absolute():
        return q
    for base in ([scenario_dir] if scenario_dir else []) + [Path.cwd(), ROOT]:
        if (base / q).is_file():
            return base / q
    return (scenario_dir or ROOT) / q
