"""SSP 1.0 system structure (``.ssd``) export and import of a scenario's ``system``.

FMU components become ``application/x-fmu-sharedlibrary`` components; in-process blocks are written
with type ``application/x-cosim-block`` and ``source="module:Class"`` (other SSP tools will not run
them). Connectors are the connected ports; parameters are inline ``ssv:ParameterSet`` bindings.
Master settings that SSP has no element for (step multiples, Gauss-Seidel order, bonds, initial
values of connections) go into an ``ssc:Annotation`` of type ``org.cosim.master`` as JSON.
"""
from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

from cosim.scenario.typed import to_plain
from cosim.errors import InputError
from cosim.results.atomic import atomic_path

__all__ = ["export_ssd", "import_ssd"]

NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
      "cosim": "urn:cosim:master"}
for _p, _u in NS.items():
    ET.register_namespace(_p, _u)
FMU_TYPE = "application/x-fmu-sharedlibrary"
BLOCK_TYPE = "application/x-cosim-block"
ANNOTATION = "org.cosim.master"


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _ptype(x: Any) -> str:
    return "Boolean" if isinstance(x, bool) else "Integer" if isinstance(x, int) else \
        "Real" if isinstance(x, float) else "String"


def export_ssd(scenario, path: Path) -> Path:
    """Write the scenario's system (and default experiment) as an SSP 1.0 ``.ssd`` file."""
    sysd = scenario.system
    root = ET.Element(_q("ssd", "SystemStructureDescription"), version="1.0", name=scenario.name or "system")
    system = ET.SubElement(root, _q("ssd", "System"), name=scenario.name or "system")
    elements = ET.SubElement(system, _q("ssd", "Elements"))
    kinds: dict[tuple[str, str], str] = {}
    for c in sysd.connections:
        for ref, kind in ((c.src, "output"), (c.dst, "input")):
            comp, _, var = ref.partition(".")
            kinds[(comp, var)] = kind
    extra: dict[str, Any] = {"components": {}, "order": sysd.order,
                             "bonds": [to_plain(b) for b in sysd.bonds],
                             "initial": {f"{c.src}->{c.dst}": c.initial for c in sysd.connections
                                         if c.initial is not None}}
    for name, spec in sysd.components.items():
        is_fmu = spec.fmu is not None and (spec.block is None or spec.use == "fmu")
        el = ET.SubElement(elements, _q("ssd", "Component"), name=name,
                           type=FMU_TYPE if is_fmu else BLOCK_TYPE,
                           source=spec.fmu if is_fmu else spec.block)
        cons = ET.SubElement(el, _q("ssd", "Connectors"))
        for (comp, var), kind in kinds.items():
            if comp == name:
                ET.SubElement(ET.SubElement(cons, _q("ssd", "Connector"), name=var, kind=kind), _q("ssc", "Real"))
        if spec.parameters:
            pb = ET.SubElement(ET.SubElement(el, _q("ssd", "ParameterBindings")), _q("ssd", "ParameterBinding"))
            ps = ET.SubElement(ET.SubElement(pb, _q("ssd", "ParameterValues")), _q("ssv", "ParameterSet"),
                               version="1.0", name=f"{name}-parameters")
            params = ET.SubElement(ps, _q("ssv", "Parameters"))
            for k, v in spec.parameters.items():
                t = _ptype(v)
                val = ("true" if v else "false") if t == "Boolean" else repr(v) if t == "Real" else str(v)
                ET.SubElement(ET.SubElement(params, _q("ssv", "Parameter"), name=k), _q("ssv", t), value=val)
        extra["components"][name] = {k: v for k, v in (("step_multiple", spec.step_multiple),
                                                       ("step_size", spec.step_size),
                                                       ("fmu", spec.fmu), ("block", spec.block),
                                                       ("use", spec.use),
                                                       ("block_kwargs", spec.block_kwargs or None))
                                     if v is not None}
    conns = ET.SubElement(system, _q("ssd", "Connections"))
    for c in sysd.connections:
        (sc, _, sv), (dc, _, dv) = c.src.partition("."), c.dst.partition(".")
        ET.SubElement(conns, _q("ssd", "Connection"), startElement=sc, startConnector=sv,
                      endElement=dc, endConnector=dv)
    ann = ET.SubElement(ET.SubElement(system, _q("ssd", "Annotations")), _q("ssc", "Annotation"), type=ANNOTATION)
    ET.SubElement(ann, _q("cosim", "Master")).text = json.dumps(extra)
    ex = scenario.experiment
    ET.SubElement(root, _q("ssd", "DefaultExperiment"), startTime=repr(ex.start_time), stopTime=repr(ex.stop_time))
    ET.indent(root)
    path = Path(path)
    with atomic_path(path) as part:
        ET.ElementTree(root).write(part, encoding="UTF-8", xml_declaration=True)
    return path


def import_ssd(path: Path) -> dict[str, Any]:
    """Read an ``.ssd`` into a scenario mapping ``{name, system, experiment}`` (plain data, to be
    completed with ``experiment.step_size`` and loaded by :func:`cosim.scenario.schema.load_scenario`)."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise InputError(f"{path}: cannot read SSD: {exc}") from None
    system = root.find("ssd:System", NS)
    if system is None:
        raise InputError(f"{path}: no ssd:System element")
    extra: dict[str, Any] = {}
    for ann in system.findall("ssd:Annotations/ssc:Annotation", NS):
        el = ann.find("cosim:Master", NS)
        if ann.get("type") == ANNOTATION and el is not None and el.text:
            extra = json.loads(el.text)
    comps: dict[str, Any] = {}
    for el in system.findall("ssd:Elements/ssd:Component", NS):
        name, typ, src = el.get("name"), el.get("type", FMU_TYPE), el.get("source")
        spec: dict[str, Any] = dict(extra.get("components", {}).get(name, {}))
        if not spec:
            spec = {"block": src} if typ == BLOCK_TYPE else {"fmu": src}
        params = {}
        for p in el.findall(".//ssv:Parameter", NS):
            for t, conv in (("Real", float), ("Integer", int), ("String", str),
                            ("Boolean", lambda s: s == "true")):
                v = p.find(f"ssv:{t}", NS)
                if v is not None:
                    params[p.get("name")] = conv(v.get("value"))
        if params:
            spec["parameters"] = params
        comps[name] = spec
    init = extra.get("initial", {})
    conns = []
    for c in system.findall("ssd:Connections/ssd:Connection", NS):
        src = f"{c.get('startElement')}.{c.get('startConnector')}"
        dst = f"{c.get('endElement')}.{c.get('endConnector')}"
        d = {"from": src, "to": dst}
        if f"{src}->{dst}" in init:
            d["initial"] = init[f"{src}->{dst}"]
        conns.append(d)
    sysmap: dict[str, Any] = {"components": comps, "connections": conns}
    if extra.get("order"):
        sysmap["order"] = extra["order"]
    if extra.get("bonds"):
        sysmap["bonds"] = [{k: v for k, v in b.items() if v is not None} for b in extra["bonds"]]
    out: dict[str, Any] = {"name": root.get("name", path.stem), "system": sysmap}
    de = root.find("ssd:DefaultExperiment", NS)
    if de is not None:
        out["experiment"] = {k: float(de.get(a)) for k, a in (("start_time", "startTime"),
                                                               ("stop_time", "stopTime")) if de.get(a)}
    return out
