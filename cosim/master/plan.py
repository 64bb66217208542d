"""The master's plan of a :class:`~cosim.system.System`, prepared once before the run.

The plan decides where every exchanged value lives and in which order components step; it holds
no simulation state except each slot's held inputs and step count.

* Signal vector ``y``: per component a contiguous slice ``y[a:b]`` with every Real output the
  master must read from it (connection sources, watched safety signals, bond signals, recorded
  Reals), read through one port per component.
* :class:`Slot`: per component its slice, its input port, where its inputs come from and its
  step multiple.
* Schedule: the step order, the initialisation order and, for multi-rate systems, the due
  components per residue of the base step index modulo the least common multiple of the
  multiples.
* Bonds: per power bond the signal positions and the input positions whose held values enter the
  energy residual.
* Record layout: how a recorded row is gathered from ``y`` (and from non-Real getters).
"""
from __future__ import annotations

from fnmatch import fnmatchcase
from math import gcd
from operator import itemgetter
from typing import Callable, NamedTuple, Sequence

from cosim.errors import InputError
from cosim.results.recorder import Column
from cosim.system import System

__all__ = ["Slot", "Bond", "Plan", "select_columns"]

#: longest multi-rate pattern (base steps) the master tabulates
MAX_PERIOD = 1_000_000


def select_columns(system: System, patterns: Sequence[str], file: str = "") -> list[tuple[str, str]]:
    """(component, variable) pairs matching ``comp.var`` fnmatch patterns; empty = all outputs."""
    out: list[tuple[str, str]] = []
    if not patterns:
        for n, c in system.components.items():
            out += [(n, v.name) for v in c.outputs() if v.type != "String"]
        return out
    seen = set()
    for i, p in enumerate(patterns):
        hit = False
        for n, c in system.components.items():
            for v in c.variables.values():
                if v.type == "String":
                    continue
                full = f"{n}.{v.name}"
                if full == p or (any(ch in p for ch in "*?[") and fnmatchcase(full, p)
                                 and v.causality != "parameter"):
                    hit = True
                    if full not in seen:
                        seen.add(full)
                        out.append((n, v.name))
        if not hit:
            raise InputError(f"{file + ': ' if file else ''}record[{i}]: {p!r} matches no variable")
    return out


class Slot:
    """One component as the master drives it.

    Attributes
    ----------
    name, comp, index : the component's name, object and position in ``system.components``.
    m : step multiple; the component steps ``m * h`` every ``m`` base steps.
    a, b : its outputs occupy ``y[a:b]``, read through ``read_port`` (None if nothing is read).
    in_port : port of its connected Real inputs (None without inputs).
    in_vars, in_slots, in_src : per input the variable name, the position of its source in ``y``
        and the source component's index.
    in_get : ``in_get(y)`` gathers the input values from ``y`` (a tuple).
    held : the input values last written, held over the step (zero-order hold).
    int_vrs : recorded non-Real outputs as (name, variable info).
    steps : doStep calls so far (including rejected trial steps).
    """
    __slots__ = ("name", "comp", "index", "m", "a", "b", "read_port", "in_port", "in_slots",
                 "in_get", "in_src", "in_vars", "held", "int_vrs", "steps")


class Bond(NamedTuple):
    """A power bond: force ``F`` out of one component into another, velocity ``v`` back.

    ``force``/``velocity`` are the positions of the two outputs in ``y``; the held input values
    ``force_in.held[force_j]`` and ``velocity_in.held[velocity_j]`` are what the receivers saw.
    """
    name: str
    force: int
    velocity: int
    force_in: Slot
    force_j: int
    velocity_in: Slot
    velocity_j: int


def _input_getter(in_slots: list[int]) -> Callable | None:
    """A callable returning the inputs' values from ``y`` as a tuple (C-level gather)."""
    if len(in_slots) == 1:
        s0 = in_slots[0]
        return lambda y, s0=s0: (y[s0],)
    if in_slots:
        return itemgetter(*in_slots)
    return None


class Plan:
    """Slots, ports, schedule, bonds and record layout of a system (see the module docstring).

    Parameters
    ----------
    system : the components and connections.
    record_pairs : (component, variable) pairs to record, in column order.
    watched : (component, variable) Real outputs the master must read besides connections,
        bonds and records (safety limits).
    """

    def __init__(self, system: System, record_pairs: Sequence[tuple[str, str]],
                 watched: Sequence[tuple[str, str]] = ()):
        comps = system.components
        reads, int_rec = self._reads(system, record_pairs, watched)
        self.slots: list[Slot] = []
        self.index: dict[tuple[str, str], int] = {}     # (component, variable) -> position in y
        pos = 0
        for i, n in enumerate(comps):
            p = Slot()
            p.name, p.comp, p.index, p.m, p.steps = n, comps[n], i, system.multiples[n], 0
            vrs = [comps[n].var(v).vr for v in reads[n]]
            p.a, p.b = pos, pos + len(vrs)
            for j, v in enumerate(reads[n]):
                self.index[(n, v)] = pos + j
            pos += len(vrs)
            p.read_port = comps[n].real_port(vrs) if vrs else None
            p.int_vrs = [(v, comps[n].var(v)) for v in int_rec[n]]
            self.slots.append(p)
        self.size = pos
        #: per position in y: (slot, variable name)
        self.owner = [(p, v) for p in self.slots for v in reads[p.name]]
        self.by_name = {n: i for i, n in enumerate(comps)}
        for p in self.slots:
            self._plan_inputs(system, p)
        self._plan_schedule(system)
        self.bonds = [self._bond(b) for b in system.bonds]
        self._plan_record(system, record_pairs)

    @staticmethod
    def _reads(system, record_pairs, watched):
        """Per component the Real outputs to read (first use decides the order) and the recorded
        non-Real outputs."""
        names = list(system.components)
        reads: dict[str, list[str]] = {n: [] for n in names}

        def need(n, v):
            if v not in reads[n]:
                reads[n].append(v)

        for c in system.connections:
            need(c.src, c.src_var)
        for c, v in watched:
            need(c, v)
        for b in system.bonds:
            need(*b.force)
            need(*b.velocity)
        int_rec: dict[str, list[str]] = {n: [] for n in names}
        rec_real: dict[str, list[str]] = {n: [] for n in names}
        for n, v in record_pairs:
            if system.components[n].var(v).type == "Real":
                need(n, v)
                rec_real[n].append(v)
            else:
                int_rec[n].append(v)
        for n in names:
            # a component whose every read is recorded is read in column order: when the columns
            # follow the components' order the row is the signal vector itself (no gather per row)
            if len(rec_real[n]) == len(reads[n]) and set(rec_real[n]) == set(reads[n]):
                reads[n] = rec_real[n]
        return reads, int_rec

    def _plan_inputs(self, system: System, p: Slot) -> None:
        ins = [c for c in system.connections if c.dst == p.name]
        p.in_vars = [c.dst_var for c in ins]
        p.in_slots = [self.index[(c.src, c.src_var)] for c in ins]
        p.in_src = [self.by_name[c.src] for c in ins]
        p.in_port = p.comp.real_port([p.comp.var(c.dst_var).vr for c in ins]) if ins else None
        p.in_get = _input_getter(p.in_slots)
        p.held = [c.initial if c.initial is not None else p.comp.var(c.dst_var).start or 0.0
                  for c in ins]

    def _plan_schedule(self, system: System) -> None:
        self.order = [self.slots[self.by_name[n]] for n in system.order]
        self.init_order = [self.slots[self.by_name[n]] for n in (system.init_order or system.order)]
        L = 1
        for m in system.multiples.values():
            L = L * m // gcd(L, m)
        if L > MAX_PERIOD:   # the table below has L entries
            raise InputError(f"system: the step multiples {dict(system.multiples)} repeat only every "
                             f"{L} base steps (at most {MAX_PERIOD}); pick multiples with a smaller "
                             f"common multiple")
        #: base steps after which the multi-rate pattern repeats
        self.period = L
        #: per residue k mod period: the components due at base step k, in step order
        self.due = [[p for p in self.order if k % p.m == 0] for k in range(L)]

    def _bond(self, b) -> Bond:
        pf = self.slots[self.by_name[b.force_in[0]]]      # velocity side receives the force
        pv = self.slots[self.by_name[b.velocity_in[0]]]   # force side receives the velocity
        return Bond(b.name, self.index[b.force], self.index[b.velocity],
                    pf, pf.in_vars.index(b.force_in[1]), pv, pv.in_vars.index(b.velocity_in[1]))

    def _plan_record(self, system: System, record_pairs) -> None:
        comps = system.components
        self.columns = []
        real_idx = []
        self.int_cols = []   # (column index, slot, variable info)
        for j, (n, v) in enumerate(record_pairs):
            vi = comps[n].var(v)
            self.columns.append(Column(f"{n}.{v}", vi.unit, vi.description, vi.type))
            if vi.type == "Real":
                real_idx.append((j, self.index[(n, v)]))
            else:
                self.int_cols.append((j, self.slots[self.by_name[n]], vi))
        self.rec_slots = [s for _, s in real_idx]
        self.real_pos = [j for j, _ in real_idx]
        #: the row is y itself (every Real read is recorded, in order)
        self.all_real_in_order = not self.int_cols and self.rec_slots == list(range(self.size))
        ncols = len(self.columns)
        #: all-Real records in column order (the usual case): one C-level gather per row
        self.rec_get = (itemgetter(*self.rec_slots)
                        if not self.int_cols and len(self.rec_slots) > 1
                        and self.real_pos == list(range(ncols)) else None)
