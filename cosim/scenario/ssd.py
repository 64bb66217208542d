"""SSP 1.0 system structure (``.ssd``), read and written as data: a scenario's ``system`` to and
from the XML, and an ``.ssp`` archive's SSD with its FMUs extracted.

FMU components are ``application/x-fmu-sharedlibrary`` components; in-process blocks are written
with type ``application/x-cosim-block`` and ``source="module:Class"`` (other SSP tools will not run
them). Connectors are the connected ports; parameters are inline ``ssv:ParameterSet`` bindings.
Master settings that SSP has no element for (step multiples, Gauss-Seidel order, bonds, initial
values of connections) go into an ``ssc:Annotation`` of type ``org.cosim.master`` as JSON.
Nothing here builds or runs a system: the export that initialises one to bind the inputs' start
values is :mod:`cosim.interop.ssp_export`.
"""
from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

from cosim.errors import InputError
from cosim.typed import to_plain

__all__ = ["FMU_TYPE", "BLOCK_TYPE", "ssd_tree", "import_ssd", "import_ssp"]

NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
      "cosim": "urn:cosim:master",
      "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations"}
for _p, _u in NS.items():
    ET.register_namespace(_p, _u)
FMU_TYPE = "application/x-fmu-sharedlibrary"
BLOCK_TYPE = "application/x-cosim-block"
ANNOTATION = "org.cosim.master"
OSP_ANNOTATION = "com.opensimulationplatform"   # libcosim reads each component's osp:StepSizeHint


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _ptype(x: Any) -> str:
    return "Boolean" if isinstance(x, bool) else "Integer" if isinstance(x, int) else \
        "Real" if isinstance(x, float) else "String"


def _value(v: Any, typ: str) -> tuple[str, str]:
    if typ == "Real" and isinstance(v, (int, float)) and not isinstance(v, bool):
        return "Real", repr(float(v))
    if typ == "Integer" and isinstance(v, int) and not isinstance(v, bool):
        return "Integer", str(v)
    t = _ptype(v)
    return t, ("true" if v else "false") if t == "Boolean" else repr(v) if t == "Real" else str(v)


def _use(spec, typ: str) -> str | None:
    """``use`` as written back: the scenario's own when it selects the exported source."""
    chosen = "fmu" if typ == FMU_TYPE else "block"
    if spec.fmu is None or spec.block is None:
        return spec.use
    return spec.use if (spec.use or "block") == chosen else chosen


def ssd_tree(scenario, sources: dict[str, tuple[str, str]], variables, connections,
              starts: dict[str, dict[str, float]]) -> ET.Element:
    """The SSD of ``scenario``: ``sources`` maps component -> (type, source); connectors are every
    input and output (scalars); connections are scalar."""
    sysd = scenario.system
    root = ET.Element(_q("ssd", "SystemStructureDescription"), version="1.0", name=scenario.name or "system")
    system = ET.SubElement(root, _q("ssd", "System"), name=scenario.name or "system")
    if scenario.description:
        system.set("description", scenario.description)
    elements = ET.SubElement(system, _q("ssd", "Elements"))
    plain = scenario.to_dict()
    extra: dict[str, Any] = {"components": {}, "order": sysd.order, "init_order": sysd.init_order,
                             "bonds": [to_plain(b) for b in sysd.bonds],
                             "initial": {f"{c.src}.{c.src_var}->{c.dst}.{c.dst_var}": c.initial
                                         for c in connections if c.initial is not None},
                             "experiment": plain["experiment"], "record": plain.get("record") or [],
                             "sections": {k: v for k, v in plain.items()
                                          if k not in ("name", "description", "system", "experiment", "record")}}
    for name, spec in sysd.components.items():
        typ, src = sources[name]
        el = ET.SubElement(elements, _q("ssd", "Component"), name=name, type=typ, source=src)
        cons = ET.SubElement(el, _q("ssd", "Connectors"))
        for v in variables[name].values():
            if v.causality in ("input", "output"):
                ET.SubElement(ET.SubElement(cons, _q("ssd", "Connector"), name=v.name, kind=v.causality),
                              _q("ssc", v.type if v.type in ("Real", "Integer", "Boolean", "String") else "Real"))
        inputs = {k: v for k, v in starts.get(name, {}).items() if k not in (spec.parameters or {})}
        if spec.parameters or inputs:
            pb = ET.SubElement(ET.SubElement(el, _q("ssd", "ParameterBindings")), _q("ssd", "ParameterBinding"))
            ps = ET.SubElement(ET.SubElement(pb, _q("ssd", "ParameterValues")), _q("ssv", "ParameterSet"),
                               version="1.0", name=f"{name}-parameters")
            params = ET.SubElement(ps, _q("ssv", "Parameters"))
            for k, v in list((spec.parameters or {}).items()) + list(inputs.items()):
                var = variables[name].get(k)
                t, val = _value(v, var.type if var is not None else _ptype(v))
                ET.SubElement(ET.SubElement(params, _q("ssv", "Parameter"), name=k), _q("ssv", t), value=val)
            if inputs:
                extra.setdefault("input_starts", {})[name] = sorted(inputs)
        base = scenario.experiment.step_size
        h = spec.step_size if spec.step_size is not None else (spec.step_multiple or 1) * base
        osp = ET.SubElement(ET.SubElement(el, _q("ssd", "Annotations")), _q("ssc", "Annotation"),
                            type=OSP_ANNOTATION)
        ET.SubElement(osp, _q("osp", "StepSizeHint"), value=repr(float(h)))
        extra["components"][name] = {k: v for k, v in (("step_multiple", spec.step_multiple),
                                                       ("step_size", spec.step_size),
                                                       ("fmu", src if typ == FMU_TYPE else spec.fmu),
                                                       ("block", spec.block),
                                                       ("use", _use(spec, typ)),
                                                       ("block_kwargs", spec.block_kwargs or None))
                                     if v is not None}
    conns = ET.SubElement(system, _q("ssd", "Connections"))
    for c in connections:
        ET.SubElement(conns, _q("ssd", "Connection"), startElement=c.src, startConnector=c.src_var,
                      endElement=c.dst, endConnector=c.dst_var)
    ann = ET.SubElement(ET.SubElement(system, _q("ssd", "Annotations")), _q("ssc", "Annotation"), type=ANNOTATION)
    ET.SubElement(ann, _q("cosim", "Master")).text = json.dumps(extra)
    ex = scenario.experiment
    ET.SubElement(root, _q("ssd", "DefaultExperiment"), startTime=repr(ex.start_time), stopTime=repr(ex.stop_time))
    ET.indent(root)
    return root


def import_ssp(path: Path) -> dict[str, Any]:
    """Read an ``.ssp`` archive: its ``SystemStructure.ssd`` as :func:`import_ssd` does, with FMU
    sources extracted once to ``~/.cache/cosim-tissue/ssp/<archive hash>/`` (absolute paths)."""
    import hashlib
    import os
    import zipfile

    path = Path(path)
    try:
        digest = hashlib.sha256(path.read_bytes()).hexdigest()[:16]
        zf = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile) as exc:
        raise InputError(f"{path}: cannot read SSP archive: {exc}") from None
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "cosim-tissue" / "ssp" / digest
    with zf:
        if "SystemStructure.ssd" not in zf.namelist():
            raise InputError(f"{path}: no SystemStructure.ssd in the archive")
        if not (base / "SystemStructure.ssd").is_file():
            tmp = base.with_name(base.name + f".part{os.getpid()}")
            zf.extractall(tmp)
            try:
                tmp.rename(base)
            except OSError:   # another process extracted it first
                import shutil
                shutil.rmtree(tmp, ignore_errors=True)
    data = import_ssd(base / "SystemStructure.ssd", source_name=str(path))
    for spec in data["system"]["components"].values():
        if spec.get("fmu") and not Path(spec["fmu"]).is_absolute():
            spec["fmu"] = str(base / spec["fmu"])
    return data


def import_ssd(path: Path, source_name: str | None = None) -> dict[str, Any]:
    """Read an ``.ssd`` into a scenario mapping ``{name, system, experiment, ...}`` (plain data for
    :func:`cosim.scenario.schema.load_scenario`). The experiment, record and other sections come
    from cosim's annotation when present; an SSD from another tool gives start and stop time only
    (``--step-size`` completes it). Relative FMU sources are relative to the SSD's folder."""
    path = Path(path)
    label = source_name or str(path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise InputError(f"{label}: cannot read SSD: {exc}") from None
    system = root.find("ssd:System", NS)
    if system is None:
        raise InputError(f"{label}: no ssd:System element")
    extra: dict[str, Any] = {}
    for ann in system.findall("ssd:Annotations/ssc:Annotation", NS):
        el = ann.find("cosim:Master", NS)
        if ann.get("type") == ANNOTATION and el is not None and el.text:
            try:
                extra = json.loads(el.text)
            except ValueError as exc:
                raise InputError(f"{label}: annotation {ANNOTATION}: not valid JSON: {exc}") from None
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
        for k in extra.get("input_starts", {}).get(name, ()):   # cosim feeds them itself
            params.pop(k, None)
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
    for spec in comps.values():
        if spec.get("fmu") and not Path(spec["fmu"]).is_absolute() and (path.parent / spec["fmu"]).is_file():
            spec["fmu"] = str(path.parent / spec["fmu"])
    if extra.get("order"):
        sysmap["order"] = extra["order"]
    if extra.get("init_order"):
        sysmap["init_order"] = extra["init_order"]
    if extra.get("bonds"):
        sysmap["bonds"] = [{k: v for k, v in b.items() if v is not None} for b in extra["bonds"]]
    out: dict[str, Any] = {"name": root.get("name", path.stem), "system": sysmap}
    if system.get("description"):
        out["description"] = system.get("description")
    experiment = dict(extra.get("experiment") or {})
    de = root.find("ssd:DefaultExperiment", NS)
    if de is not None:   # the SSD's own element wins: another tool may have edited it
        experiment.update({k: float(de.get(a)) for k, a in (("start_time", "startTime"),
                                                            ("stop_time", "stopTime")) if de.get(a)})
    out["experiment"] = experiment
    if extra.get("record"):
        out["record"] = extra["record"]
    out.update(extra.get("sections") or {})
    return out
