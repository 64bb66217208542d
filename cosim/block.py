"""The block contract: declared ports plus a step, shaped like an FMI 2.0 co-simulation slave.

A block (plant, controller, test mock) declares its variables once, in order; the position of a
variable in ``variables`` is its value reference, both in-process and in the exported FMU, so the
master addresses a Python block and its FMU identically.

Lifecycle, mirroring FMI 2.0 CS::

    blk = SomeBlock()                  # fmi2Instantiate
    blk.set_real / set_string ...      # parameters, initial inputs
    blk.setup_experiment(t0)           # fmi2SetupExperiment
    blk.enter_initialization_mode()
    blk.initial_outputs()              # optional: outputs at t0 read in Initialization Mode
    blk.exit_initialization_mode()     # -> blk.initialize(t0): build the model from parameters
    blk.do_step(t, h)                  # fmi2DoStep, repeatedly
    s = blk.get_state(); blk.set_state(s)
    blk.terminate()

Subclasses implement ``initialize(t0)``, ``step(t, h)`` and, when they hold state outside
``values`` (an Exudyn system, learned weights), ``get_internal_state``/``set_internal_state``.
A subclass whose plain steps run in one C call sets ``native_step`` (``(block, t, h) -> bool``:
True where it took the step, False, having changed nothing, where ``step`` is to take it).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, Container, Iterable, Sequence

__all__ = ["Variable", "Block", "BlockError", "real_vector", "vector_base", "vector_elements",
           "safety_message"]


class BlockError(ValueError):
    """Bad parameter or input of a block; the message names the variable and the value."""


_TYPES = ("Real", "Integer", "Boolean", "String")
_CAUSALITIES = ("parameter", "input", "output", "local")


@dataclass(frozen=True)
class Variable:
    """One scalar port or parameter.

    Parameters
    ----------
    name : dotted Modelica-style name, e.g. ``probe.position[3]``.
    causality : ``parameter`` | ``input`` | ``output`` | ``local``.
    type : ``Real`` | ``Integer`` | ``Boolean`` | ``String``.
    start : start value (required for parameters and inputs).
    unit : SI unit symbol of a Real (``m``, ``N``, ``m/s``, ``N.m``, ``1``).
    description : what it is, with its frame.
    depends_on : for outputs, the names of inputs that feed through *directly* (within the same
        communication point). ``()`` means none: the output depends on state only.
        ``None`` means unknown (all inputs), which a master must treat as feedthrough.
    variability : FMI variability; derived from causality and type when not given.
    """

    name: str
    causality: str
    type: str = "Real"
    start: Any = 0.0
    unit: str = ""
    description: str = ""
    depends_on: tuple[str, ...] | None = ()
    variability: str | None = None
    minimum: float | None = None
    maximum: float | None = None

    def __post_init__(self):
        if self.type not in _TYPES:
            raise BlockError(f"variable {self.name!r}: unknown type {self.type!r}")
        if self.causality not in _CAUSALITIES:
            raise BlockError(f"variable {self.name!r}: unknown causality {self.causality!r}")
        if self.variability is None:
            if self.causality == "parameter":
                var = "fixed"
            elif self.type == "Real":
                var = "continuous"
            else:
                var = "discrete"
            object.__setattr__(self, "variability", var)


def real_vector(prefix: str, n: int, causality: str, unit: str, description: str,
                start: Sequence[float] | float = 0.0, depends_on: tuple[str, ...] | None = (),
                **kw) -> list[Variable]:
    """``prefix[1] .. prefix[n]`` as Real variables (1-based, as Modelica arrays)."""
    starts = [start] * n if isinstance(start, (int, float)) else list(start)
    if len(starts) != n:
        raise BlockError(f"{prefix}: {len(starts)} start values for {n} elements")
    return [Variable(f"{prefix}[{i + 1}]", causality, "Real", float(starts[i]), unit,
                     f"{description} (component {i + 1})", depends_on, **kw)
            for i in range(n)]


def vector_base(name: str) -> str | None:
    """``prefix`` of a whole-vector name ``prefix[*]``; ``None`` for any other name."""
    return name[:-3] if name.endswith("[*]") else None


def vector_elements(prefix: str, names: Container[str]) -> list[str]:
    """The element names ``prefix[1]``, ``prefix[2]``, ... present in ``names``, up to the first gap.

    What ``prefix[*]`` means in a port list or a connection: the run of 1-based elements that
    :func:`real_vector` declares; ``[]`` means there is no such vector.
    """
    out: list[str] = []
    while f"{prefix}[{len(out) + 1}]" in names:
        out.append(f"{prefix}[{len(out) + 1}]")
    return out


def safety_message(signal: str, value: float, bound: float, t: float) -> str:
    """``safety: <signal> = <value> > max <bound> at t=<t> s`` (``< min`` when ``value < bound``):
    the form of the master's safety stops, which a block that stops itself (a robot's reflex)
    raises too, so that the master records it as a safety event."""
    op, kind = (">", "max") if value > bound else ("<", "min")
    return f"safety: {signal} = {value:.6g} {op} {kind} {bound:g} at t={t:.9g} s"


class Block:
    """Base class of every steppable block. See the module docstring for the lifecycle."""

    #: model name used for the FMU (modelIdentifier); letters, digits and underscores.
    model_name: ClassVar[str] = "Block"
    description: ClassVar[str] = ""
    #: the plain steps in one C call, set by a subclass after initialisation (module docstring)
    native_step = None

    def __init__(self, variables: Iterable[Variable]):
        self.variables: tuple[Variable, ...] = tuple(variables)
        names = [v.name for v in self.variables]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise BlockError(f"{self.model_name}: duplicate variable names {sorted(dup)}")
        self.vr: dict[str, int] = {n: i for i, n in enumerate(names)}
        self.values: list[Any] = [v.start for v in self.variables]
        #: per value reference, 1 if set_real may write it (a Real that is not an output): FMI
        #: setters write inputs and parameters only (the native runtime reads this too)
        self.settable_real = bytes(int(v.type == "Real" and v.causality != "output")
                                   for v in self.variables)
        self.time = 0.0
        self.initialized = False
        self.in_initialization = False
        self._settable = [i for i, v in enumerate(self.variables) if v.causality in ("parameter", "input")]
        self._initialized_from = None   # (t0, inputs and parameters) of the last initialize

    # -- naming helpers used by subclasses --------------------------------------------------
    def vrs(self, *names: str) -> list[int]:
        """Value references of ``names``; a ``prefix[*]`` name expands to the whole vector."""
        out: list[int] = []
        for n in names:
            base = vector_base(n)
            if base is not None:
                elements = vector_elements(base, self.vr)
                if not elements:
                    raise BlockError(f"{self.model_name}: no vector variable {base!r}")
                out += [self.vr[e] for e in elements]
            else:
                try:
                    out.append(self.vr[n])
                except KeyError:
                    raise BlockError(f"{self.model_name}: unknown variable {n!r}") from None
        return out

    def param(self, name: str) -> Any:
        return self.values[self.vr[name]]

    # -- FMI-shaped access -------------------------------------------------------------------
    def get_real(self, vrs: Sequence[int]) -> list[float]:
        v = self.values
        return [v[i] for i in vrs]

    def set_real(self, vrs: Sequence[int], values: Sequence[float]) -> None:
        v, ok = self.values, self.settable_real
        if len(values) != len(vrs):
            raise BlockError(f"{self.model_name}: {len(values)} Real values for {len(vrs)} references")
        for i, x in zip(vrs, values):
            if not (0 <= i < len(ok) and ok[i]):
                raise BlockError(self._not_settable(i, "Real"))
            x = float(x)
            if math.isnan(x):
                raise BlockError(f"{self.model_name}: NaN given for {self.variables[i].name!r}")
            v[i] = x

    def _not_settable(self, i, typ: str) -> str:
        if not (isinstance(i, int) and 0 <= i < len(self.variables)):
            return f"{self.model_name}: no variable with value reference {i!r}"
        var = self.variables[i]
        return (f"{self.model_name}: {var.name!r} is a {var.type} {var.causality}; "
                f"set{typ} writes {typ} inputs and parameters only")

    get_integer = get_boolean = get_string = get_real

    def set_integer(self, vrs, values):
        self._set_typed("Integer", int, vrs, values)

    def set_boolean(self, vrs, values):
        self._set_typed("Boolean", bool, vrs, values)

    def set_string(self, vrs, values):
        self._set_typed("String", str, vrs, values)

    def _set_typed(self, typ: str, convert, vrs, values) -> None:
        """``set_real``'s checks for the other types: as many values as references, each an input
        or parameter of type ``typ``; nothing is written unless every reference and every value
        passes."""
        if len(values) != len(vrs):
            raise BlockError(f"{self.model_name}: {len(values)} {typ} values for {len(vrs)} references")
        var = self.variables
        for i in vrs:
            if not (0 <= i < len(var) and var[i].type == typ and var[i].causality != "output"):
                raise BlockError(self._not_settable(i, typ))
        xs = [convert(x) for x in values]
        v = self.values
        for i, x in zip(vrs, xs):
            v[i] = x

    def set_by_name(self, **values: Any) -> None:
        """Convenience for tests and scripts: ``blk.set_by_name(**{"tissue.stiffness": 900.0})``."""
        for name, x in values.items():
            i = self.vrs(name)[0]
            self.values[i] = type(self.variables[i].start)(x) if self.variables[i].type != "Real" else float(x)

    def get_by_name(self, *names: str) -> list[Any]:
        return [self.values[i] for i in self.vrs(*names)]

    # -- lifecycle ---------------------------------------------------------------------------
    def setup_experiment(self, start_time: float = 0.0, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        self.time = float(start_time)

    def enter_initialization_mode(self) -> None:
        self.in_initialization = True

    def initial_outputs(self) -> None:
        """Make the outputs at the start time those of the current inputs and parameters.

        FMI 2.0 lets a master read outputs in Initialization Mode and propagate them before
        fmi2ExitInitializationMode (libcosim does); they must be the values the FMU starts from.
        ``initialize`` runs again only when an input, a parameter or the start time changed since
        it last ran, so a master that reads nothing before exiting runs it exactly once.
        """
        v = self.values
        key = (self.time, [v[i] for i in self._settable])
        if key != self._initialized_from:
            self.initialize(self.time)
            self._initialized_from = key

    def exit_initialization_mode(self) -> None:
        self.initial_outputs()
        self.in_initialization = False
        self._initialized_from = None
        self.initialized = True

    def do_step(self, current_time: float, step_size: float) -> bool:
        if not self.initialized:
            raise BlockError(f"{self.model_name}: do_step before initialization")
        if not step_size > 0.0:
            raise BlockError(f"{self.model_name}: step size must be positive, got {step_size!r}")
        native = self.native_step
        if native is None or not native(self, current_time, step_size):
            self.step(current_time, step_size)
        self.time = current_time + step_size
        return True

    #: do_step under a second name: where a class's ``do_step`` is this one, the master's C loop
    #: and the FMU runtime run its body in C (cosim/fmi/native/block_do_step.h, which makes the
    #: same reads, calls and write); a class that overrides ``do_step`` has its own called
    plain_do_step = do_step

    def terminate(self) -> None:
        pass

    # -- state for rollback ------------------------------------------------------------------
    def get_state(self) -> Any:
        return (list(self.values), self.time, self.get_internal_state())

    def set_state(self, state: Any) -> None:
        values, t, internal = state
        self.values = list(values)
        self.time = t
        self.set_internal_state(internal)

    def get_internal_state(self) -> Any:
        """Everything a subclass keeps outside ``values`` (must be a snapshot, not a live reference)."""
        return None

    def set_internal_state(self, state: Any) -> None:
        pass

    @classmethod
    def parameter_sources(cls, parameters: dict[str, Any]) -> dict[str, tuple[Any, str, str]]:
        """Where the numbers of a component of this class come from, for the scenario's
        ``parameters`` (name -> value): ``name -> (value, unit, source)`` for the parameters
        whose value the block takes from a table of its own (a named model's datasheet) or whose
        source it can name. The run records them in ``provenance.json`` and the report's
        parameter table shows them; the default names none. Raises ValueError for a value the
        block refuses."""
        return {}

    # -- to implement ------------------------------------------------------------------------
    def initialize(self, t0: float) -> None:
        """Build the model from the parameter values; compute outputs at t0."""

    def step(self, t: float, h: float) -> None:
        """Advance from t to t + h with the inputs now in ``values``; write outputs."""
        raise NotImplementedError
