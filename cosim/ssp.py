"""SSP 1.0 archives of a system: write one from a scenario, read one back into a system.

The archive holds ``SystemStructure.ssd`` (components, connectors, connections and the
parameter values of the scenario as inline ``ssv`` parameter sets) and the FMUs under
``resources/``. Only the standard's elements are used, so third-party engines (libcosim,
FMPy's SSP runner) can read it.
"""

from __future__ import annotations

import atexit
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from cosim.errors import ConfigError
from cosim.system import ComponentSpec, Connection, SystemSpec, read_fmu, validate_system

NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)
SSC_TYPES = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer",
             "Boolean": "Boolean", "String": "String"}


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _value_text(typ: str, value) -> str:
    if typ == "Boolean":
        return "true" if value else "false"
    if typ == "Real":
        return repr(float(value))
    return str(int(value)) if typ in ("Integer", "Enumeration") else str(value)


def ssd_document(system: SystemSpec, parameters: dict[tuple[str, str], object],
                 start: float, stop: float, name: str = "system") -> ET.Element:
    """The SystemStructureDescription of ``system`` with ``parameters`` bound."""
    root = ET.Element(_q("ssd", "SystemStructureDescription"), version="1.0", name=name)
    sys_el = ET.SubElement(root, _q("ssd", "System"), name="loop")
    elements = ET.SubElement(sys_el, _q("ssd", "Elements"))
    for comp in system.components.values():
        el = ET.SubElement(elements, _q("ssd", "Component"), name=comp.name,
                           type="application/x-fmu-sharedlibrary",
                           source=f"resources/{comp.fmu.name}")
        connectors = ET.SubElement(el, _q("ssd", "Connectors"))
        for v in comp.model.modelVariables:
            if v.causality in ("input", "output", "parameter"):
                c = ET.SubElement(connectors, _q("ssd", "Connector"), name=v.name,
                                  kind=v.causality)
                ET.SubElement(c, _q("ssc", SSC_TYPES[v.type]))
        values = {var: val for (c, var), val in parameters.items() if c == comp.name}
        if values:
            bindings = ET.SubElement(el, _q("ssd", "ParameterBindings"))
            binding = ET.SubElement(bindings, _q("ssd", "ParameterBinding"))
            pv = ET.SubElement(binding, _q("ssd", "ParameterValues"))
            pset = ET.SubElement(pv, _q("ssv", "ParameterSet"), version="1.0", name=comp.name)
            params = ET.SubElement(pset, _q("ssv", "Parameters"))
            variables = {v.name: v for v in comp.model.modelVariables}
            for var, val in values.items():
                typ = variables[var].type
                p = ET.SubElement(params, _q("ssv", "Parameter"), name=var)
                ET.SubElement(p, _q("ssv", SSC_TYPES[typ]), value=_value_text(typ, val))
    conns = ET.SubElement(sys_el, _q("ssd", "Connections"))
    for c in system.connections:
        ET.SubElement(conns, _q("ssd", "Connection"), startElement=c.src,
                      startConnector=c.src_var, endElement=c.dst, endConnector=c.dst_var)
    ET.SubElement(root, _q("ssd", "DefaultExperiment"), startTime=repr(start),
                  stopTime=repr(stop))
    return root


FMPY_SSV = "resources/fmpy_parameters.ssv"


def fmpy_parameter_set(system: SystemSpec, parameters: dict) -> ET.Element:
    """The numeric bindings as one SSV parameter set named 'instance.variable'.

    FMPy's SSP runner (0.3.32) ignores ssd:ParameterBindings and sets only Real, Integer and
    Boolean values passed to it as a parameter set; this file is that parameter set.
    """
    pset = ET.Element(_q("ssv", "ParameterSet"), version="1.0", name="parameters")
    params = ET.SubElement(pset, _q("ssv", "Parameters"))
    for (comp, var), val in parameters.items():
        typ = {v.name: v for v in system.components[comp].model.modelVariables}[var].type
        if typ in ("Real", "Integer", "Boolean"):
            p = ET.SubElement(params, _q("ssv", "Parameter"), name=f"{comp}.{var}")
            ET.SubElement(p, _q("ssv", typ), value=_value_text(typ, val))
    return pset


def _xml(root: ET.Element) -> bytes:
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def write_ssp(system: SystemSpec, parameters: dict, path: Path, start: float,
              stop: float) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", _xml(ssd_document(system, parameters, start, stop)))
        z.writestr(FMPY_SSV, _xml(fmpy_parameter_set(system, parameters)))
        for comp in system.components.values():
            z.write(comp.fmu, f"resources/{comp.fmu.name}")
    return path


def _parse_value(el: ET.Element) -> object:
    tag = el.tag.split("}")[1]
    text = el.get("value")
    if tag == "Real":
        return float(text)
    if tag == "Integer":
        return int(text)
    if tag == "Boolean":
        return text.strip().lower() in ("true", "1")
    return text


def read_ssp(path: str | Path) -> tuple[SystemSpec, dict[tuple[str, str], object], dict]:
    """A system, its bound parameter values and the default experiment from an SSP archive."""
    path = Path(path)
    if not zipfile.is_zipfile(path):
        raise ConfigError(f"{path}: not an SSP archive (not a zip file)")
    workdir = Path(tempfile.mkdtemp(prefix="cosim_ssp_"))
    atexit.register(shutil.rmtree, workdir, True)
    with zipfile.ZipFile(path) as z:
        for name in z.namelist():
            if name.startswith("/") or ".." in Path(name).parts:
                raise ConfigError(f"{path}: unsafe path {name!r} in the archive")
        z.extractall(workdir)
    try:
        root = ET.parse(workdir / "SystemStructure.ssd").getroot()
    except (OSError, ET.ParseError) as exc:
        raise ConfigError(f"{path}: SystemStructure.ssd is missing or invalid ({exc})") from None
    sys_el = root.find("ssd:System", NS)
    components, parameters = {}, {}
    for el in sys_el.findall("ssd:Elements/ssd:Component", NS):
        name = el.get("name")
        fmu = workdir / el.get("source")
        spec = ComponentSpec(name, fmu)
        spec.model = read_fmu(fmu, f"{path}: component {name}")
        components[name] = spec
        for p in el.findall(".//ssv:Parameter", NS):
            parameters[(name, p.get("name"))] = _parse_value(list(p)[0])
    connections = [Connection(c.get("startElement"), c.get("startConnector"),
                              c.get("endElement"), c.get("endConnector"))
                   for c in sys_el.findall("ssd:Connections/ssd:Connection", NS)]
    system = SystemSpec(path, components, connections, seeds=[])
    validate_system(system)
    exp = root.find("ssd:DefaultExperiment", NS)
    experiment = {"start_time": float(exp.get("startTime", 0.0)) if exp is not None else 0.0,
                  "stop_time": float(exp.get("stopTime")) if exp is not None and exp.get(
                      "stopTime") else None}
    return system, parameters, experiment
