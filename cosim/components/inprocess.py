"""An in-process :class:`cosim.block.Block` behind the :class:`~cosim.components.base.Component`
interface, addressed by the same value references as its FMU (the block's variable indices)."""
from __future__ import annotations

import importlib
from operator import itemgetter

from cosim.block import Block
from cosim.components.base import Component, StepFailed, VarInfo
from cosim.errors import InputError
from cosim.fmi.runtime import call_module

__all__ = ["BlockComponent", "block_class"]


class _BlockPort(list):
    """Value references of a block port plus a prepared gather (``get(values) -> tuple``);
    ``real_inputs``: every reference is a Real input of the block (set by :meth:`BlockComponent.real_port`)."""

    real_inputs = False
    #: the port's consecutive references as (destination slice, first, last + 1 position in the
    #: port), for a port of Real inputs
    runs: list = []
    #: ``cosim_fmi2_call.put_inputs`` (the same write in C), or None: :meth:`BlockComponent.write`
    #: then writes in Python
    put = None

    def __init__(self, vrs):
        super().__init__(vrs)
        if len(self) == 1:
            i = self[0]
            self.get = lambda v, i=i: (v[i],)
        elif self:
            self.get = itemgetter(*self)
        else:
            self.get = lambda v: ()


def block_class(block_path: str, key: str) -> type:
    """The :class:`cosim.block.Block` subclass ``block_path`` (``module:Class``) names; InputError
    naming ``key`` when it does not import or is no Block subclass (checked before anything is
    called: a scenario names a block class, not any callable)."""
    mod, _, cls = block_path.partition(":")
    try:
        klass = getattr(importlib.import_module(mod), cls)
    except (ImportError, AttributeError) as exc:
        raise InputError(f"{key}.block: cannot import {block_path!r}: {exc}") from None
    if not (isinstance(klass, type) and issubclass(klass, Block)):
        raise InputError(f"{key}.block: {block_path!r} is not a cosim.block.Block "
                         f"subclass ({type(klass).__name__} {klass!r:.80})")
    return klass


class BlockComponent(Component):
    """An in-process :class:`cosim.block.Block`."""

    kind = "block"

    def __init__(self, name: str, block_path: str, block_kwargs: dict | None = None, key: str = ""):
        klass = block_class(block_path, key or name)
        try:
            self.block = klass(**(block_kwargs or {}))
        except (TypeError, ValueError) as exc:
            raise InputError(f"{key or name}.block: {block_path}({block_kwargs}): {exc}") from None
        variables = {v.name: VarInfo(v.name, i, v.type, v.causality, v.unit, v.description, v.start,
                                     v.depends_on, v.minimum, v.maximum)
                     for i, v in enumerate(self.block.variables)}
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

    def real_port(self, vrs):
        port = _BlockPort(vrs)
        var, n = self.block.variables, len(self.block.variables)
        port.real_inputs = all(isinstance(i, int) and 0 <= i < n and var[i].causality == "input"
                               and var[i].type == "Real" for i in port)
        if port.real_inputs:
            port.runs, a = [], 0
            for k in range(1, len(port) + 1):
                if k == len(port) or port[k] != port[k - 1] + 1:
                    port.runs.append((slice(port[a], port[a] + k - a), a, k))
                    a = k
            mod = call_module()
            port.put = None if mod is None else mod.put_inputs
        return port

    def write(self, port, vals):
        """``set_real(port, vals)``; a port of Real inputs (always settable) skips the per-value
        reference check, and a NaN among the values still goes to ``set_real``'s error."""
        if port.__class__ is _BlockPort and port.real_inputs:
            put = port.put
            if put is not None:
                if put(self.block.values, port.runs, vals, len(port)):
                    return
            else:
                xs = list(map(float, vals))
                s = sum(xs)
                if s == s and len(xs) == len(port):  # no NaN (NaN != NaN; +inf and -inf sum to NaN)
                    v = self.block.values
                    for dst, a, b in port.runs:
                        v[dst] = xs[a:b]
                    return
        self.block.set_real(port, vals)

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
            raise self.step_failed(t, h, exc) from exc

    def step_failed(self, t, h, exc: Exception) -> StepFailed:
        """The failed step ``[t, t + h]`` (s) whose block's ``do_step`` raised ``exc``."""
        return StepFailed(self.name, f"do_step(t={t:.9g}, h={h:.9g})", f"{type(exc).__name__}: {exc}")

    def get_state(self):
        return self.block.get_state()

    def set_state(self, state):
        self.block.set_state(state)

    def terminate(self):
        self._call("terminate", self.block.terminate)
