"""The scenario file: schema (typed dataclasses), strict loading, ``--set`` overrides, resolution.

A scenario is a YAML file; a bare name resolves to ``cosim/scenarios/<name>.yaml``. Loading is strict
(docs/scenarios.md): an unknown key, a value of the wrong type or a missing required key is an
:class:`InputError` naming the file and the dotted key. Floats may be written ``1e-3`` (YAML 1.2).

Top level
---------
``name`` (str, default: file stem), ``description`` (str), ``system`` (required), ``experiment``
(required), ``record`` (list of patterns) and the registered free sections: ``metrics`` (validated by
:func:`cosim.results.metrics.load_config` when that module exists), ``safety``, ``report``, ``stability``,
``sweep``, ``notes`` (free mappings; ``safety`` is typed: :mod:`cosim.master.safety`). Another part adds its own with :func:`register_section`.

``system``
    ``components``: mapping name -> component (required, at least one)
        ``fmu``: path of an FMI 2.0 CS FMU (absolute, or relative to the scenario's folder, the
        working directory, then the repository root) | ``block``: ``package.module:Class`` |
        both (then ``use: fmu|block`` or ``cosim run --use fmu|block`` chooses; default block);
        ``block_kwargs``: constructor arguments; ``parameters``: FMI variable name -> start value
        (type-checked against the variable: Real/Integer/Boolean/String; names are dotted,
        ``tissue.stiffness``, ``probe.position_start[3]``); ``step_multiple`` (int >= 1, default 1)
        or ``step_size`` (s, an integer multiple of ``experiment.step_size``).
    ``connections``: list of ``{from: comp.output, to: comp.input, initial: <float, optional>}``
        (``comp.vec[*]`` on both ends connects a whole vector element by element; Real only; an input is fed at most once; ``initial`` is the input's value while its
        component initialises before its source has; default the input's start value).
    ``order``: list of all component names (Gauss-Seidel order and initialisation order;
        default: topological over the connections, declaration order breaking cycles).
    ``bonds``: list of ``{force: comp.output, velocity: comp.output, name: str}`` power bonds
        (each port must feed exactly one input); the energy residual is reported per bond.
``experiment``
    ``start_time`` (s, 0), ``stop_time`` (s, required), ``step_size`` (s, required, the base
    communication step), ``master`` (``gauss-seidel`` | ``jacobi``, default gauss-seidel),
    ``extrapolation`` (``constant`` | ``linear``), ``record_every`` (int, 1),
    ``step_timeout_s`` (wall s one doStep may take, none; :mod:`cosim.master.watchdog`),
    ``checkpoint_s`` (wall s between ``results.partial.parquet`` flushes, 10; 0 = off),
    ``adaptive``: {``enabled`` (false), ``tolerance`` (1e-4), ``energy_tolerance`` (J per step,
    none), ``h_min`` (s, default step_size), ``h_max`` (s, default 1000 h_min), ``h_initial``
    (s, default 2 h_min), ``safety`` (0.9), ``max_growth`` (2.0), ``variables`` (outputs in the
    error; default all connected)}.
``record``
    ``comp.var`` names or fnmatch patterns (``plant.contact.*``); empty or absent = every output.

Example (plant FMU at 1 ms, controller block at 100 Hz)::

    name: liver-scan-example
    description: Panda + probe on the abdomen, controller at 100 Hz.
    system:
      components:
        plant:
          fmu: fmus/PlantProbe.fmu
          step_multiple: 1
          parameters: {tissue.environment: abdomen, tissue.stiffness: 1200.0, plant.substeps: 2}
        controller:
          block: controller.block:ControllerBlock
          fmu: fmus/Controller.fmu          # optional second source: --use fmu
          step_size: 0.01                   # = step_multiple: 10
          parameters: {controller.mode: ideal, adapt.K_r: 0.2}
      connections:                          # '[*]' connects whole vectors element by element
        - {from: "plant.sensor.force[*]", to: "controller.sensor.force[*]"}
        - {from: "plant.probe.position[*]", to: "controller.probe.position[*]"}
        - {from: "plant.probe.velocity[*]", to: "controller.probe.velocity[*]"}
        - {from: "controller.probe.position_cmd[*]", to: "plant.probe.position_cmd[*]"}
        - {from: "controller.probe.velocity_cmd[*]", to: "plant.probe.velocity_cmd[*]"}
      order: [controller, plant]
      bonds:                                # force into the controller, velocity into the plant
        - {force: "plant.sensor.force[3]", velocity: "controller.probe.velocity_cmd[3]", name: probe_z}
    experiment: {start_time: 0.0, stop_time: 30.0, step_size: 0.001, master: gauss-seidel}
    record: [plant.*, controller.force.*]
    metrics: {}
    safety: {max_contact_force_N: 30.0}
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from cosim.errors import InputError
from cosim.master.schemes import DEFAULT_SCHEME, check_scheme
from cosim.paths import SCENARIO_DIR
from cosim.scenario.overrides import apply_overrides
from cosim.typed import check_range, check_yaml_readable, load_typed, read_yaml_file, to_plain

__all__ = ["Scenario", "ComponentSpec", "ConnectionSpec", "BondSpec", "SystemSpec",
           "ExperimentSpec", "AdaptiveSpec", "allow_local_plugins", "load_scenario",
           "resolve_scenario_path",
           "register_section", "SECTIONS"]

#: largest ``step_multiple`` of a component, and most base steps of one run: beyond them a run
#: allocates without bound or never ends, so they are refused as bad input up front
MAX_STEP_MULTIPLE = 100_000
MAX_STEPS = 1e10


#: a component's name: it starts every column name (``<component>.<variable>``), a ``--set`` key
#: and a connection end, and it is a name in the CSV, MAT and SSD the product writes, so it holds
#: none of the characters those split at (up to 200 characters)
COMPONENT_NAME = re.compile(r"(?=.{1,200}\Z)[^\s.\"',\[\]*=:/\\\x00-\x1f\x7f]"
                            r"(?:[^.\"',\[\]*=:/\\\x00-\x1f\x7f]*[^\s.\"',\[\]*=:/\\\x00-\x1f\x7f])?",
                            re.S)



def is_component_name(name: str) -> bool:
    """``name`` can name a component: :data:`COMPONENT_NAME`, every character printable (no line or
    paragraph separator that a reader could split at)."""
    return COMPONENT_NAME.fullmatch(name) is not None and name.isprintable()


#: free sections: top-level key -> type (``dict[str, Any]`` = free mapping, or a dataclass)
SECTIONS: dict[str, Any] = {k: dict[str, Any] for k in
                            ("metrics", "safety", "report", "stability", "sweep", "notes")}


def _register_own() -> None:
    from cosim.master.safety import SafetySpec
    from cosim.results.criteria import CriterionSpec
    from cosim.results.metrics.energy import PassivitySpec
    SECTIONS["safety"] = SafetySpec
    SECTIONS["criteria"] = list[CriterionSpec]   # acceptance criteria (cosim/results/criteria.py)
    SECTIONS["passivity"] = PassivitySpec        # port passivity signals (cosim/results/metrics/energy.py)
    SECTIONS["seeds"] = list[str]                # the noise seeds' --set keys (cosim/runs/seeds.py)
    from cosim.scenario.uncertainty import UncertaintySpec
    SECTIONS["uncertainty"] = UncertaintySpec    # the population of cosim certify (cosim/certification)


def register_section(name: str, tp: Any = dict[str, Any]) -> None:
    """Declare a top-level scenario section owned by another part (typed by ``tp``)."""
    SECTIONS[name] = tp


@dataclass
class ComponentSpec:
    """One component. Exactly one source is used: ``fmu`` (path) or ``block`` (``module:Class``).

    With both declared, ``use`` (or ``cosim run --use fmu|block``) selects; default block.
    """
    fmu: str | None = None                    #: path to an FMI 2.0 CS FMU (relative: scenario dir, then repo root)
    block: str | None = None                  #: in-process block ``package.module:Class``
    block_kwargs: dict[str, Any] = field(default_factory=dict)  #: constructor arguments of the block
    use: Literal["fmu", "block"] | None = None  #: which source when both are given
    parameters: dict[str, Any] = field(default_factory=dict)    #: variable name -> start value
    step_multiple: int = 1                    #: steps every ``step_multiple`` base steps
    step_size: float | None = None            #: alternative to step_multiple (s); must be a multiple of the base step

    def validate(self, file, key):
        if self.fmu is None and self.block is None:
            raise InputError(f"{file}: {key}: needs 'fmu' or 'block'")
        if self.block is not None and ":" not in self.block:
            raise InputError(f"{file}: {key}.block: expected 'module:Class', got {self.block!r}")
        check_range(file, f"{key}.step_multiple", self.step_multiple, ge=1, le=MAX_STEP_MULTIPLE)
        check_range(file, f"{key}.step_size", self.step_size, gt=0)
        if self.use == "fmu" and self.fmu is None or self.use == "block" and self.block is None:
            raise InputError(f"{file}: {key}.use: {self.use!r} selected but no {self.use!r} source given")


@dataclass
class ConnectionSpec:
    """``from: comp.var`` -> ``to: comp.var``; ``initial`` is the input's value during initialisation."""
    _aliases = {"from": "src", "to": "dst"}
    src: str
    dst: str
    initial: float | None = None


@dataclass
class BondSpec:
    """A power bond: a force port and a velocity port (``comp.var``; outputs of the two sides).

    The master finds the inputs they are connected to; residual = |integral (P_out - P_in) dt|.
    """
    force: str
    velocity: str
    name: str | None = None


@dataclass
class SystemSpec:
    components: dict[str, ComponentSpec]
    connections: list[ConnectionSpec] = field(default_factory=list)
    order: list[str] | None = None            #: Gauss-Seidel order (default: from the connection graph)
    init_order: list[str] | None = None       #: initialisation order (default: ``order``); sources first lets a block start from its inputs
    bonds: list[BondSpec] = field(default_factory=list)

    def validate(self, file, key):
        if not self.components:
            raise InputError(f"{file}: {key}.components: at least one component is required")
        for name in self.components:
            if not is_component_name(name):
                raise InputError(f"{file}: {key}.components: {name[:60]!r} is not a component name "
                                 f"(printable, without '.', quotes, commas, brackets, '*', '=', ':' "
                                 f"or slashes, no surrounding spaces)")


@dataclass
class AdaptiveSpec:
    """Adaptive communication step (step doubling + energy residual at the bonds)."""
    enabled: bool = False
    tolerance: float = 1e-4                   #: step-doubling error bound on the connected outputs (rtol=atol)
    energy_tolerance: float | None = None     #: bound on the bond energy residual per step (J)
    h_min: float | None = None                #: smallest step (s; default step_size); the counted grid unit
    h_max: float | None = None                #: largest step (s; default 1000 h_min)
    h_initial: float | None = None            #: first macro step (s; default 2 h_min)
    safety: float = 0.9
    max_growth: float = 2.0
    variables: list[str] | None = None        #: outputs entering the error (default: all connected outputs)

    def validate(self, file, key):
        for n in ("tolerance", "h_min", "h_max", "h_initial", "energy_tolerance"):
            check_range(file, f"{key}.{n}", getattr(self, n), gt=0)
        check_range(file, f"{key}.safety", self.safety, gt=0, le=1)
        check_range(file, f"{key}.max_growth", self.max_growth, gt=1, le=100)
        if self.h_min is not None and self.h_max is not None and self.h_max < self.h_min:
            raise InputError(f"{file}: {key}.h_max: must be >= h_min ({self.h_min!r}), got {self.h_max!r}")


@dataclass
class ExperimentSpec:
    stop_time: float
    step_size: float                          #: base communication step (s)
    start_time: float = 0.0
    master: str = DEFAULT_SCHEME              #: coupling scheme (cosim.master.schemes)
    extrapolation: Literal["constant", "linear"] = "constant"
    adaptive: AdaptiveSpec = field(default_factory=AdaptiveSpec)
    record_every: int = 1                     #: record every n-th communication point
    step_timeout_s: float | None = None       #: wall seconds one doStep may take (cosim.master.watchdog)
    checkpoint_s: float = 10.0                #: wall seconds between results.partial.parquet flushes (0 = off)

    def validate(self, file, key):
        k = f"{key}." if key else ""
        check_scheme(self.master, f"{file}: {k}master")
        for n in ("start_time", "stop_time"):
            if not math.isfinite(getattr(self, n)):
                raise InputError(f"{file}: {k}{n}: must be finite, got {getattr(self, n)!r}")
        if self.step_timeout_s is not None and not (self.step_timeout_s > 0
                                                    and math.isfinite(self.step_timeout_s)):
            raise InputError(f"{file}: {k}step_timeout_s: must be positive, got {self.step_timeout_s!r}")
        if not (self.checkpoint_s >= 0 and math.isfinite(self.checkpoint_s)):
            raise InputError(f"{file}: {k}checkpoint_s: must be >= 0, got {self.checkpoint_s!r}")
        if not (self.step_size > 0 and math.isfinite(self.step_size)):
            raise InputError(f"{file}: {k}step_size: must be positive, got {self.step_size!r}")
        if not self.stop_time > self.start_time:
            raise InputError(f"{file}: {k}stop_time: must exceed start_time ({self.start_time}), "
                             f"got {self.stop_time!r}")
        span = self.stop_time - self.start_time
        # one step must fit (within the master's relative tolerance of 1e-9 steps: the span of
        # t0 + n h - t0 rounds)
        check_range(file, f"{k}step_size", self.step_size, gt=0, le=span + 1e-9 * self.step_size,
                    what=f"must be in (0, stop_time - start_time = {span:g} s]")
        n = span / self.step_size
        if not n <= MAX_STEPS:
            raise InputError(f"{file}: {k}step_size: {self.step_size!r} s makes {n:.3g} steps from "
                             f"{self.start_time:g} to {self.stop_time:g} s (at most {MAX_STEPS:.0e})")
        check_range(file, f"{k}record_every", self.record_every, ge=1)


@dataclass
class Scenario:
    system: SystemSpec
    experiment: ExperimentSpec
    name: str = ""
    description: str = ""
    record: list[str] = field(default_factory=list)   #: 'comp.var' patterns (fnmatch); empty = all outputs
    sections: dict[str, Any] = field(default_factory=dict)  #: free sections (metrics, safety, ...)
    path: Path | None = None                  #: the file it came from (not part of the schema)
    #: the connectors an SSD declares per component (:class:`cosim.scenario.ssd.Connector`),
    #: checked against the components when the system is built (not part of the schema)
    connectors: dict[str, dict[str, Any]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        d = {"name": self.name, "description": self.description,
             "system": to_plain(self.system), "experiment": to_plain(self.experiment),
             "record": list(self.record)}
        for k, v in self.sections.items():
            d[k] = to_plain(v)
        return d


_CORE = ("name", "description", "system", "experiment", "record")
_register_own()   # typed ``safety:`` section (cosim/master/safety.py)


def allow_local_plugins(scenario: Scenario) -> None:
    """Put the scenario's folder on ``sys.path`` so ``block: module:Class`` and ``module:function``
    plug-ins (own DS f(xi), own tissue geometry) can live next to the scenario file (SECURITY.md:
    a scenario is code you trust)."""
    import sys

    if scenario.path is not None:
        folder = str(Path(scenario.path).parent)
        if folder not in sys.path:
            sys.path.append(folder)


def resolve_scenario_path(path_or_name: str | Path) -> Path:
    p = Path(path_or_name)
    if p.suffix in (".yaml", ".yml", ".ssd", ".ssp") or p.exists():
        if not p.is_file():
            raise InputError(f"scenario file {str(p)!r} not found")
        return p
    cand = SCENARIO_DIR / f"{path_or_name}.yaml"
    if not cand.is_file():
        import difflib

        known = sorted(q.stem for q in SCENARIO_DIR.glob("*.yaml"))
        close = difflib.get_close_matches(str(path_or_name), known, n=1, cutoff=0.6)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise InputError(f"unknown scenario {str(path_or_name)!r}{hint} (known: {', '.join(known)})")
    return cand


def load_scenario(path_or_name: str | Path, overrides: dict[str, Any] | list[str] | None = None) -> Scenario:
    """Load, override and type-check a scenario. Errors are :class:`InputError` naming file and key."""
    path = resolve_scenario_path(path_or_name)
    file = str(path)
    connectors: dict[str, dict[str, Any]] = {}
    if path.suffix in (".ssd", ".ssp"):   # SSP 1.0 system structure (cosim.scenario.ssd)
        if path.suffix == ".ssp":
            from cosim.scenario.ssp_archive import import_ssp

            data, connectors = import_ssp(path)
        else:
            from cosim.scenario.ssd import read_ssd

            data, connectors = read_ssd(path)
    else:
        data = read_yaml_file(path, "scenario") or {}
    if not isinstance(data, dict):
        raise InputError(f"{file}: top level must be a mapping")
    data = apply_overrides(data, overrides, file)
    for k in data:
        if k not in _CORE and k not in SECTIONS:
            raise InputError(f"{file}: {k}: unknown key; known keys: "
                             f"{', '.join(list(_CORE) + list(SECTIONS))}")
    for req in ("system", "experiment"):
        if req not in data:
            raise InputError(f"{file}: {req}: missing required key")
    if data.get("metrics") is not None:   # the metrics part validates its own section early
        from cosim.results.metrics.config import load_config as metrics_config

        metrics_config(data["metrics"], source=file)
    sc = Scenario(
        system=load_typed(SystemSpec, data["system"], file, "system"),
        experiment=load_typed(ExperimentSpec, data["experiment"], file, "experiment"),
        name=load_typed(str, data.get("name", path.stem), file, "name"),
        description=load_typed(str, data.get("description", ""), file, "description"),
        record=load_typed(list[str], data.get("record", []) or [], file, "record"),
        sections={k: load_typed(SECTIONS[k], data[k], file, k) for k in data if k in SECTIONS},
        path=path.resolve(), connectors=connectors)
    # the run folder's resolved.yaml is read back with the same limits (cosim report)
    check_yaml_readable(sc.to_dict(), file, "resolved.yaml")
    return sc
