"""The scenario's ``safety:`` section and the master's generic limit monitor (no physics here).

Schema (strict keys, :func:`cosim.typed.load_typed`; forces in N, lengths in m, times in s)::

    safety:
      enabled: true                       # false = section kept but nothing watched
      max_contact_force_N: 30.0           # shorthand: {signal: <contact_force_signal>, max: 30.0}
      contact_force_signal: plant.contact.force_normal
      barrier_margin_min_m: 0.0           # shorthand: {signal: <barrier_signal>, min: 0.0}
      barrier_signal: controller.blf.margin
      limits:                             # any recorded-or-not Real output, 'component.variable'
        - {signal: plant.contact.force_normal, max: 25.0}
        - {signal: controller.blf.margin, min: 0.0}
      action: stop                        # stop | retract
      retract_input: controller.safety.retract   # input set to 1 on breach (action: retract)
      retract_time_s: 0.5                 # keep running this long after the breach, then stop

The master checks every limit after every communication step (the values it has just read).
A breach (value above ``max`` or below ``min``; a NaN is a failure of its component, handled
separately) is a *safety stop*: the run ends with ``status: "failed"``, ``reason: "safety: ..."``,
``failed_component`` = the component owning the signal, exit code 1, and ``metrics.json`` gets
``safety_events`` (list of ``{time_s, signal, value, limit, bound, action}``). With ``retract`` the
master first sets ``retract_input`` to 1 and continues for ``retract_time_s`` (the controller
withdraws along the measured outward normal), then stops the same way. The row at the breach is
recorded. ``safety_events`` is ``[]`` for a run without breach.

A component may stop itself (a robot's reflex): its failure reason in the same form,
``safety: <variable> = <value> > max <bound> at t=<t> s; <action>: ...``, is logged as a safety
event of that component (:func:`component_safety_event`) beside the failed run's reason.

The limits are checked on every communication step the master does, so in adaptive mode also on
trial steps that are then rejected (conservative). Only the first breach of each signal is logged.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Literal

from cosim.block import safety_message
from cosim.errors import InputError
from cosim.master.observers import Observer

__all__ = ["LimitSpec", "SafetySpec", "SafetyStop", "SafetyMonitor", "resolved_limits",
           "component_safety_event"]

#: a component's own safety stop, in the form of the monitor's messages:
#: ``safety: <variable> = <value> > max <bound> at t=<t> s; <action>: <detail>``
_COMPONENT_SAFETY = re.compile(
    r"safety: (?P<var>\S+) = (?P<value>\S+) [<>] (?P<kind>max|min) (?P<bound>\S+) at t=(?P<t>\S+) s"
    r"(?:; (?P<action>\w+))?")


def component_safety_event(component: str, reason: str) -> dict | None:
    """The safety event of a component that stopped itself (a robot's reflex, say): its failure
    ``reason`` carries the monitor's message form; None if it does not."""
    m = _COMPONENT_SAFETY.search(reason or "")
    if m is None:
        return None
    try:
        value, bound, t = float(m["value"]), float(m["bound"]), float(m["t"])
    except ValueError:
        return None
    return dict(time_s=t, signal=f"{component}.{m['var']}", value=value, limit=m["kind"],
                bound=bound, action=m["action"] or "stop")


def _finite(file, key, name, v):
    if v is not None and not math.isfinite(v):
        raise InputError(f"{file}: {key}.{name}: must be a finite number, got {v!r}")


def _signal(file, key, s):
    comp, dot, var = s.partition(".")
    if not dot or not comp or not var:
        raise InputError(f"{file}: {key}: expected 'component.variable', got {s!r}")


@dataclass
class LimitSpec:
    """One watched signal: ``min <= value <= max`` (either bound may be absent, not both)."""
    signal: str
    min: float | None = None
    max: float | None = None

    def validate(self, file, key):
        _signal(file, f"{key}.signal", self.signal)
        _finite(file, key, "min", self.min)
        _finite(file, key, "max", self.max)
        if self.min is None and self.max is None:
            raise InputError(f"{file}: {key}: needs 'min' or 'max'")
        if self.min is not None and self.max is not None and self.min > self.max:
            raise InputError(f"{file}: {key}: min {self.min!r} exceeds max {self.max!r}")


@dataclass
class SafetySpec:
    """``safety:`` section of a scenario (see the module docstring)."""
    enabled: bool = True
    max_contact_force_N: float | None = None
    contact_force_signal: str = "plant.contact.force_normal"
    barrier_margin_min_m: float | None = None
    barrier_signal: str = "controller.blf.margin"
    limits: list[LimitSpec] = field(default_factory=list)
    action: Literal["stop", "retract"] = "stop"
    retract_input: str = "controller.safety.retract"
    retract_time_s: float = 0.5

    def validate(self, file, key):
        _finite(file, key, "max_contact_force_N", self.max_contact_force_N)
        _finite(file, key, "barrier_margin_min_m", self.barrier_margin_min_m)
        if self.max_contact_force_N is not None and not self.max_contact_force_N > 0:
            raise InputError(f"{file}: {key}.max_contact_force_N: must be positive, "
                             f"got {self.max_contact_force_N!r}")
        _signal(file, f"{key}.contact_force_signal", self.contact_force_signal)
        _signal(file, f"{key}.barrier_signal", self.barrier_signal)
        _signal(file, f"{key}.retract_input", self.retract_input)
        if not (math.isfinite(self.retract_time_s) and self.retract_time_s >= 0):
            raise InputError(f"{file}: {key}.retract_time_s: must be >= 0, got {self.retract_time_s!r}")


def resolved_limits(spec: SafetySpec | None) -> list[LimitSpec]:
    """All limits of a section: the shorthands first, then ``limits`` (empty if disabled)."""
    if spec is None or not spec.enabled:
        return []
    out = []
    if spec.max_contact_force_N is not None:
        out.append(LimitSpec(spec.contact_force_signal, max=spec.max_contact_force_N))
    if spec.barrier_margin_min_m is not None:
        out.append(LimitSpec(spec.barrier_signal, min=spec.barrier_margin_min_m))
    return out + list(spec.limits)


class SafetyStop(Exception):
    """Raised inside the master when a safety limit ends the run (after the row is recorded)."""

    def __init__(self, component: str, reason: str):
        super().__init__(reason)
        self.component, self.reason = component, reason


class SafetyMonitor(Observer):
    """The limits of a ``safety:`` section, checked on the values the master has just read: an
    observer of every communication step (:meth:`step_done`).

    Parameters
    ----------
    spec : the section (or None: nothing watched).
    components : the system's components by name (to validate the signals).
    step_size : the master's base step in s (tolerance of the retract deadline).

    Attributes
    ----------
    spec : ``spec`` if it watches any signal, else None.
    signals : watched (component, variable) pairs.
    events : breaches logged so far, ``{time_s, signal, value, limit, bound, action}``.
    breach_t : communication time in s of the row that ends the run, once a stop is raised.
    """

    def __init__(self, spec: SafetySpec | None, components: dict, step_size: float):
        watched = []
        for lim in resolved_limits(spec):
            c, _, v = lim.signal.partition(".")
            key = f"safety: limit on {lim.signal!r}"
            if c not in components:
                raise InputError(f"{key}: unknown component {c!r}; known: {', '.join(components)}")
            vi = components[c].var(v, key)
            if vi.type != "Real":
                raise InputError(f"{key}: {vi.type} variable; only Real signals can be watched")
            watched.append((c, v, lim))
        self.spec = spec if watched else None
        self.signals = [(c, v) for c, v, _ in watched]
        self.events: list[dict] = []
        self.breach_t: float | None = None
        self._watched = watched
        self._limits: list = []
        self._h = step_size
        self._retract_until: float | None = None
        if self.spec is not None and spec.action == "retract":
            c, _, v = spec.retract_input.partition(".")
            key = f"safety.retract_input: {spec.retract_input!r}"
            if c not in components:
                raise InputError(f"{key}: unknown component {c!r}; known: {', '.join(components)}")
            vi = components[c].var(v, key)
            if vi.causality not in ("input", "parameter") or vi.type != "Real":
                raise InputError(f"{key}: must be a Real input, is a {vi.type} {vi.causality}")
            self._retract = (components[c], vi.vr)

    def bind(self, index: dict[tuple[str, str], int]) -> list:
        """Locate the watched signals in the master's signal vector (``index``: pair -> position);
        returns the limits as checked (empty: nothing to check)."""
        self._limits = [(index[(c, v)], lim.min, lim.max, lim.signal, c) for c, v, lim in self._watched]
        return self._limits

    def step_done(self, master, t: float, h: float) -> None:
        self.check(master.y, t + h)

    def check(self, y, t: float) -> None:
        """Check ``y`` at the new communication point ``t`` (s); raise :class:`SafetyStop` to end
        the run (at once for ``stop``, ``retract_time_s`` after the first breach for ``retract``)."""
        sf = self.spec
        for s, lo, hi, sig, comp in self._limits:
            x = y[s]
            if (hi is not None and x > hi) or (lo is not None and x < lo):
                if any(e["signal"] == sig for e in self.events):
                    continue
                kind, bound = ("max", hi) if hi is not None and x > hi else ("min", lo)
                self.events.append(dict(time_s=t, signal=sig, value=x, limit=kind,
                                        bound=bound, action=sf.action))
                msg = safety_message(sig, x, bound, t)
                if sf.action == "stop":
                    self.breach_t = t
                    raise SafetyStop(comp, msg)
                if self._retract_until is None:
                    comp_, vr = self._retract
                    comp_.set_real([vr], [1.0])
                    self._retract_until = t + sf.retract_time_s
                    self._retract_msg, self._retract_comp = msg, comp
        if self._retract_until is not None and t >= self._retract_until - 1e-9 * self._h:
            self.breach_t = t
            raise SafetyStop(self._retract_comp, f"{self._retract_msg}; retracted "
                             f"({sf.retract_input} = 1) for {sf.retract_time_s:g} s, then stopped")
