"""An FMI 2.0 co-simulation FMU through fmpy's ``FMU2Slave`` behind the
:class:`~cosim.components.base.Component` interface.

The master's per-step calls (fmi2SetReal, fmi2DoStep, fmi2GetReal) take one of two call paths,
fixed per instance by its class: :class:`FMUComponent` calls the FMU's function pointers through
ctypes; :class:`CCallPath` calls them from C through ``cosim_fmi2_call``
(:func:`cosim.fmi.runtime.call_module`). ``FMUComponent(...)`` returns a :class:`CCallPath` when
that module is available. Both take the same preallocated ports (:class:`_PortArrays`) and give
the same values bit for bit.
"""
from __future__ import annotations

import itertools
import os
from pathlib import Path
from typing import Any

from cosim.components.base import Component, StepFailed, VarInfo
from cosim.errors import InputError
from cosim import process
from cosim.fmi import runtime as fmu_runtime

__all__ = ["FMUComponent", "CCallPath", "extracted_fmu"]

_EXTRACTED: dict[tuple[str, float], str] = {}
_MODEL_DESC: dict[str, Any] = {}


def extracted_fmu(path: Path, label: str = "") -> tuple[str, Any]:
    """``(unzip_dir, model_description)``: each FMU file is extracted once per process (bounded:
    :func:`cosim.fmi.archive.extract_members`), checked (:mod:`cosim.fmi.archive`; InputError
    naming ``label``) and removed when the process ends.

    pythonfmu FMUs run in the host interpreter, so every instance of one FMU file must share
    one extraction (the cache key is the resolved path and its modification time).
    """
    import tempfile

    from fmpy import read_model_description

    p = str(Path(path).resolve())
    key = (p, os.path.getmtime(p))
    d = _EXTRACTED.get(key)
    if d is None:
        from cosim.fmi.archive import check_extracted, extract_members

        d = tempfile.mkdtemp()
        process.remove_at_exit(d)        # the extracted copy goes when the process ends
        try:
            extract_members(p, d, None, label or p)     # bounded, every member inside ``d``
            md = read_model_description(p)
            check_extracted(d, md, label or p)   # before any of its code is loaded
        except BaseException:
            process.remove_now(d)
            raise
        _EXTRACTED[key] = d
        _MODEL_DESC[d] = md
        process.note_fmu_opened()
    return d, _MODEL_DESC[d]


def _bound(v, which: str, key: str) -> float | None:
    """The declared ``min`` or ``max`` of a model-description variable, as a number (None if not
    declared); a bound that is no number is bad input naming the FMU's variable."""
    text = getattr(v, which, None)
    if text is None:
        return None
    try:
        return float(text)
    except (TypeError, ValueError):
        raise InputError(f"{key}.fmu: variable {v.name!r}: {which}={text!r:.40} is not a number") from None


# -- FMI log messages ---------------------------------------------------------------------------
# Not fmpy's logger proxy: it keeps one global target, so with several FMUs every message would go
# to the last instance's logger (and to a freed callback once that one is gone). With the C call
# module, one logger formats each message in C and routes it by componentEnvironment to the
# instance's list; without it, each instance has its own ctypes logger.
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


# -- ports --------------------------------------------------------------------------------------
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


# -- the component ------------------------------------------------------------------------------
class FMUComponent(Component):
    """An FMI 2.0 co-simulation FMU through fmpy's ``FMU2Slave``; the per-step calls go through
    ctypes here and from C in the subclass :class:`CCallPath`, which construction picks when the
    call module is available."""

    kind = "fmu"

    def __new__(cls, name: str, path: Path, key: str = ""):
        if cls is FMUComponent and fmu_runtime.call_module() is not None:
            cls = CCallPath
        return super().__new__(cls)

    def __init__(self, name: str, path: Path, key: str = ""):
        from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions)
        from fmpy import calloc, free

        path = Path(path)
        if not path.is_file():
            from cosim.fmi.catalog import missing_fmu

            raise InputError(f"{key or name}.fmu: FMU file {str(path)!r} not found; {missing_fmu(path)}")
        try:
            unzip, md = extracted_fmu(path, f"{key or name}.fmu: {str(path)!r}")
        except InputError:
            raise
        except Exception as exc:  # noqa: BLE001 - corrupt file
            raise InputError(f"{key or name}.fmu: cannot read {str(path)!r}: {exc}") from None
        if md.coSimulation is None:
            raise InputError(f"{key or name}.fmu: {str(path)!r} is not a co-simulation FMU")
        self.md = md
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
                                        v.description or "", start, d, _bound(v, "min", key),
                                        _bound(v, "max", key))
        super().__init__(name, variables, str(path))
        self.messages: list[str] = []   # discard / error / fatal messages of this instance
        cb = fmi2CallbackFunctions()
        self._set_logger(cb)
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
        self._alive = True

    def _set_logger(self, cb) -> None:
        """A ctypes logger of this instance; printf arguments of a message stay unformatted."""
        from fmpy.fmi2 import fmi2CallbackLoggerTYPE

        def _logger(env, instance, status, category, message):
            if status >= 2:
                self.messages.append(message.decode("utf-8", "replace") if message else "")

        self._logger = _logger
        cb.logger = fmi2CallbackLoggerTYPE(_logger)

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
        # through ctypes; the typed view's tolist() does it in C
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


class CCallPath(FMUComponent):
    """An :class:`FMUComponent` whose per-step calls go through ``cosim_fmi2_call``: the function
    pointers, the component and the port buffers are passed as addresses, and the module's logger
    formats messages in C.

    The module's functions and the raw addresses are instance attributes bound once, so a hot call
    is one Python frame around one C call, as on the ctypes path.
    """

    def __init__(self, name: str, path: Path, key: str = ""):
        super().__init__(name, path, key)
        from ctypes import c_void_p, cast

        fast = fmu_runtime.call_module()
        self._get_fn, self._set_fn, self._step_fn = (
            cast(fn, c_void_p).value for fn in (self._getReal, self._setReal, self._doStep))
        self._c_get_real, self._c_set_real, self._c_do_step = fast.get_real, fast.set_real, fast.do_step
        #: the FMU is the project's runtime (fmi2_pyslave.c), which runs its block in this process's
        #: Python and takes the GIL in each call: its doStep is called holding the GIL
        lib = getattr(self.slave, "dll", None)
        self.in_python = getattr(lib, "cosim_runs_in_callers_python", None) is not None

    def _set_logger(self, cb) -> None:
        """The call module's logger, routed to this instance by its componentEnvironment."""
        from fmpy.fmi2 import fmi2CallbackLoggerTYPE

        self._env = next(_LOG_ENV)
        _LOG_TARGETS[self._env] = self.messages
        cb.logger = fmi2CallbackLoggerTYPE(_log_dispatch_address(fmu_runtime.call_module()))
        cb.componentEnvironment = self._env

    def read(self, port):
        out = self._c_get_real(self._get_fn, self._c, port.vr_addr, port.val_addr, port.n)
        if out.__class__ is int:
            raise StepFailed(self.name, "getReal", self._reason())
        return out

    def write(self, port, values):
        if self._c_set_real(self._set_fn, self._c, port.vr_addr, port.val_addr, port.n, values) > 1:
            raise StepFailed(self.name, "setReal", self._reason())

    def do_step(self, t, h):
        if self._c_do_step(self._step_fn, self._c, t, h, self.no_set_prior, self.in_python) > 1:
            raise StepFailed(self.name, f"doStep(t={t:.9g}, h={h:.9g})", self._reason())
