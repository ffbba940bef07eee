"""SSP 1.0 archives of a system: write one from a scenario, read one back into a system.

The archive holds ``SystemStructure.ssd`` (components, connectors, connections and the
parameter values of the scenario as inline ``ssv`` parameter sets) and the FMUs under
``resources/``. Only the standard's elements are used, so third-party engines (libcosim,
FMPy's SSP runner) can read it.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from cosim.assembly import assemble
from cosim.errors import ConfigError
from cosim.fmitypes import KIND, kind
from cosim.system import (
    ComponentSpec,
    Connection,
    SystemSpec,
    check_name,
    read_fmu,
)
from cosim.units import unit_of

NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)
# SSP 1.0's connector and value types, for FMI 2 and FMI 3 variable types alike.
SSC_TYPES = dict(KIND)


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _value_text(typ: str, value) -> str:
    typ = kind(typ) or typ
    if typ == "Boolean":
        return "true" if value else "false"
    if typ == "Real":
        return repr(float(value))
    return str(int(value)) if typ == "Integer" else str(value)


def ssd_document(system: SystemSpec, parameters: dict[tuple[str, str], object],
                 start: float, stop: float, name: str = "system") -> ET.Element:
    """The SystemStructureDescription of ``system`` with ``parameters`` bound; a subsystem
    is a nested ssd:System (``_write_nested``)."""
    root = ET.Element(_q("ssd", "SystemStructureDescription"), version="1.0", name=name)
    sys_el = ET.SubElement(root, _q("ssd", "System"), name="loop")
    units: dict[str, object] = {}  # unit name -> its definition
    _write_body(sys_el, system, system.members, system.links, parameters, units)
    if units:  # SSP 1.0 5.3.2: a connector's unit is one of the document's ssd:Units
        units_el = ET.SubElement(root, _q("ssd", "Units"))
        for unit_name, unit in sorted(units.items()):
            u = ET.SubElement(units_el, _q("ssc", "Unit"), name=unit_name)
            b = unit.baseUnit
            exps = {e: str(getattr(b, e)) for e in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
                    if b is not None and getattr(b, e)}
            if b is not None and b.factor != 1.0:
                exps["factor"] = repr(float(b.factor))
            if b is not None and b.offset != 0.0:
                exps["offset"] = repr(float(b.offset))
            ET.SubElement(u, _q("ssc", "BaseUnit"), **exps)
    ET.SubElement(root, _q("ssd", "DefaultExperiment"), startTime=repr(start),
                  stopTime=repr(stop))
    return root


def _write_body(sys_el: ET.Element, system: SystemSpec, members: dict, links: list,
                parameters: dict, units: dict) -> None:
    """A system's ssd:Elements (components, nested systems) and ssd:Connections, each end
    named as the FMU names it (a ``variables`` map is the master's, not the FMU's)."""
    from cosim.subsystem import Subsystem

    elements = ET.SubElement(sys_el, _q("ssd", "Elements"))
    members_files = fmu_members(system)
    local = {}
    for m in members.values():
        local[_local(m.name)] = m
        if isinstance(m, Subsystem):
            _write_nested(elements, system, m, parameters, units)
        else:
            _write_component(elements, system, m, members_files[m.name], parameters, units)
    conns = ET.SubElement(sys_el, _q("ssd", "Connections"))
    for c in links:
        ends = {}
        for side, inst, var in (("start", c.src, c.src_var), ("end", c.dst, c.dst_var)):
            if inst:  # '': a connector of the enclosing system, which SSP names bare
                ends[f"{side}Element"] = inst
                var = local[inst].own_name(var) if hasattr(local[inst], "own_name") else var
            ends[f"{side}Connector"] = var
        ET.SubElement(conns, _q("ssd", "Connection"), **ends)


def _local(name: str) -> str:
    return name.rsplit(".", 1)[-1]


def _write_component(elements: ET.Element, system: SystemSpec, comp, member: str,
                     parameters: dict, units: dict) -> None:
    if comp.fmu is None:
        raise ConfigError(f"{system.path}: components.{comp.name} runs in-process "
                          f"({comp.label}); an SSP holds FMUs: build it into one first")
    el = ET.SubElement(elements, _q("ssd", "Component"), name=_local(comp.name),
                       type="application/x-fmu-sharedlibrary", source=f"resources/{member}")
    connectors = ET.SubElement(el, _q("ssd", "Connectors"))
    defined = {u.name: u for u in comp.model.unitDefinitions or []}
    for v in comp.model.modelVariables:
        if v.causality in ("input", "output", "parameter"):
            c = ET.SubElement(connectors, _q("ssd", "Connector"), name=comp.own_name(v.name),
                              kind=v.causality)
            unit = unit_of(v) if unit_of(v) in defined else None
            ET.SubElement(c, _q("ssc", SSC_TYPES[v.type]), **({"unit": unit} if unit else {}))
            if unit:
                units.setdefault(unit, defined[unit])
    values = {var: val for (c, var), val in parameters.items() if c == comp.name}
    if values:
        bindings = ET.SubElement(el, _q("ssd", "ParameterBindings"))
        binding = ET.SubElement(bindings, _q("ssd", "ParameterBinding"))
        pv = ET.SubElement(binding, _q("ssd", "ParameterValues"))
        pset = ET.SubElement(pv, _q("ssv", "ParameterSet"), version="1.0",
                             name=_local(comp.name))
        params = ET.SubElement(pset, _q("ssv", "Parameters"))
        variables = {v.name: v for v in comp.model.modelVariables}
        for var, val in values.items():
            typ = variables[var].type
            p = ET.SubElement(params, _q("ssv", "Parameter"), name=comp.own_name(var))
            ET.SubElement(p, _q("ssv", SSC_TYPES[typ]), value=_value_text(typ, val))
    if comp.variables:
        _write_map(el, comp.variables)


# A component's variables: map, which SSP 1.0 cannot say: an annotation of our own type (SSP
# 1.0, 3.2: a tool ignores the annotations it does not know), so that our master runs the
# export under the slot's names and every other tool sees the FMU's own.
MAP_ANNOTATION = "org.lidar-esc.variables"
MAP_NS = "urn:lidar-esc:ssp:variables"
ET.register_namespace("lidar", MAP_NS)


def _write_map(el: ET.Element, mapping: dict[str, str]) -> None:
    notes = ET.SubElement(el, _q("ssd", "Annotations"))
    note = ET.SubElement(notes, _q("ssc", "Annotation"), type=MAP_ANNOTATION)
    body = ET.SubElement(note, f"{{{MAP_NS}}}Variables")
    for slot_name, own in mapping.items():
        ET.SubElement(body, f"{{{MAP_NS}}}Variable", slot=slot_name, own=own)


def _read_map(el: ET.Element, where: str) -> dict[str, str]:
    """The variables: map a component's annotation of our type carries, or {}."""
    from cosim.varmap import check_map

    for note in el.findall("ssd:Annotations/ssc:Annotation", NS):
        if note.get("type") == MAP_ANNOTATION:
            return check_map({v.get("slot"): v.get("own")
                              for v in note.iter(f"{{{MAP_NS}}}Variable")}, where)
    return {}


def renamed_links(members: dict, links: list) -> list:
    """The links with each mapped component's own variable names replaced by the slot's."""
    def name(inst: str, var: str) -> str:
        own = {o: n for n, o in getattr(members.get(inst), "variables", {}).items()}
        return own.get(var, var)

    return [Connection(c.src, name(c.src, c.src_var), c.dst, name(c.dst, c.dst_var))
            for c in links]


def _write_nested(elements: ET.Element, system: SystemSpec, sub, parameters: dict,
                  units: dict) -> None:
    """A subsystem as a nested ssd:System: its connectors (with the units it declares),
    its elements and its connections, which name its own connectors bare (SSP 1.0, 5.3.3)."""
    el = ET.SubElement(elements, _q("ssd", "System"), name=_local(sub.name))
    connectors = ET.SubElement(el, _q("ssd", "Connectors"))
    known = {u.name: u for u in sub.model.unitDefinitions or []}
    if system.contracts:  # the contracts' units define what the subsystem file names
        from cosim.contracts import UnitModel

        slot = next(iter(system.contracts.values()))
        known = {u.name: u for u in UnitModel(slot.units).unitDefinitions} | known
    for v in sub.model.modelVariables:
        c = ET.SubElement(connectors, _q("ssd", "Connector"), name=v.name, kind=v.causality)
        unit = unit_of(v)
        if unit is not None and (unit in units or unit in known):
            units.setdefault(unit, known.get(unit))
        else:
            unit = None
        ET.SubElement(c, _q("ssc", SSC_TYPES[v.type]), **({"unit": unit} if unit else {}))
    _write_body(el, system, sub.members, sub.links, parameters, units)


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
        if kind(typ) in ("Real", "Integer", "Boolean"):
            own = system.components[comp].own_name(var)
            p = ET.SubElement(params, _q("ssv", "Parameter"), name=f"{comp}.{own}")
            ET.SubElement(p, _q("ssv", kind(typ)), value=_value_text(typ, val))
    return pset


def _xml(root: ET.Element) -> bytes:
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def fmu_members(system: SystemSpec) -> dict[str, str]:
    """Each component's FMU file name in an export (``resources/`` of the SSP, the export
    folder): its own name, unless another FMU of that name came first, then
    ``<stem>_<instance>.fmu``. Components sharing one FMU file share its member."""
    names: dict[str, str] = {}
    taken: dict[str, Path] = {}
    for comp in system.components.values():
        if comp.fmu is None:  # in-process: no member
            continue
        where = Path(comp.fmu).resolve()
        name = comp.fmu.name
        if taken.get(name, where) != where:
            name = f"{comp.fmu.stem}_{comp.name}{comp.fmu.suffix}"
        taken.setdefault(name, where)
        names[comp.name] = name
    return names


def write_ssp(system: SystemSpec, parameters: dict, path: Path, start: float,
              stop: float) -> Path:
    members = fmu_members(system)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", _xml(ssd_document(system, parameters, start, stop)))
        z.writestr(FMPY_SSV, _xml(fmpy_parameter_set(system, parameters)))
        for comp in system.components.values():
            if comp.fmu is None:
                continue  # refused by ssd_document above, naming it
            member = f"resources/{members[comp.name]}"
            if member not in z.namelist():
                z.write(comp.fmu, member)
    return path


def _parse_value(el: ET.Element, where: str) -> object:
    tag = el.tag.split("}")[-1]
    text = el.get("value")
    if text is None:
        raise ConfigError(f"{where}: ssv:{tag} has no 'value' attribute")
    try:
        if tag == "Real":
            return float(text)
        if tag == "Integer":
            return int(text)
        if tag == "Boolean":
            if text.strip().lower() not in ("true", "false", "1", "0"):
                raise ValueError
            return text.strip().lower() in ("true", "1")
    except ValueError:
        raise ConfigError(f"{where}: {text[:40]!r} is not an ssv:{tag} value") from None
    return text


_WORKDIRS: list = []  # the extracted archives, removed when the process ends


def forget(system: SystemSpec) -> None:
    """Remove the extracted archive of ``system`` now (a scenario using it was refused)."""
    for tmp in [t for t in _WORKDIRS if system.path == t.archive]:
        _WORKDIRS.remove(tmp)
        tmp.cleanup()


def _source(el: ET.Element, workdir: Path, where: str) -> Path:
    """The component's FMU: a relative path that resolves inside the archive."""
    source = el.get("source")
    if not source:
        raise ConfigError(f"{where}: has no 'source' (the FMU inside the archive)")
    if "://" in source or source.startswith(("/", "\\")) or ":" in source[:3]:
        raise ConfigError(f"{where}: source {source!r} must be a path inside the archive")
    fmu = (workdir / source).resolve()
    if not fmu.is_relative_to(workdir.resolve()):
        raise ConfigError(f"{where}: source {source!r} points outside the archive")
    return fmu


def _float_attr(el, name: str, where: str, default):
    text = el.get(name) if el is not None else None
    if text is None:
        return default
    try:
        return float(text)
    except ValueError:
        raise ConfigError(f"{where}: {name}={text[:40]!r} is not a number") from None


def read_ssp(path: str | Path) -> tuple[SystemSpec, dict[tuple[str, str], object], dict]:
    """A system, its bound parameter values and the default experiment from an SSP archive."""
    from cosim.archive import extract
    from cosim.tempdirs import TempDir

    path = Path(path)
    tmp = TempDir("ssp")
    try:
        result = _read(path, extract(path, tmp.path / "ssp", str(path), kind="SSP"))
    except BaseException:
        tmp.cleanup()  # a refused archive leaves nothing behind
        raise
    tmp.archive = path
    _WORKDIRS.append(tmp)
    return result


def _read_component(el: ET.Element, i: int, prefix: str, workdir: Path, path: Path,
                    where: str, parameters: dict) -> ComponentSpec:
    """One ssd:Component: its FMU and its inline parameter values (into ``parameters``),
    named ``prefix`` + its name (``pid.`` inside the nested system pid)."""
    name = el.get("name")
    w = f"{where}: Component[{i}]"
    if not name:
        raise ConfigError(f"{w}: has no 'name'")
    check_name(name, w)
    w += f" {name!r}"
    name = prefix + name
    fmu = _source(el, workdir, w)
    spec = ComponentSpec(name, fmu, source=fmu)
    spec.origin = f"{Path(path).resolve()}!/{el.get('source')}"
    spec.model = read_fmu(spec.fmu, f"{path}: component {name}")
    for p in el.findall(".//ssv:Parameter", NS):
        values = list(p)
        if not p.get("name") or not values:
            raise ConfigError(f"{w}: an ssv:Parameter needs a name and a value element")
        parameters[(name, p.get("name"))] = _parse_value(
            values[0], f"{w}: parameter {p.get('name')}")
    _apply_map(spec, _read_map(el, f"{w}: annotation {MAP_ANNOTATION}"), parameters, w)
    return spec


def _apply_map(spec: ComponentSpec, mapping: dict, parameters: dict, where: str) -> None:
    """The component's own names as the slot's (``cosim.varmap``), its values' too."""
    from cosim.varmap import apply_map

    if not mapping:
        return
    spec.model = apply_map(spec.model, mapping, where, spec.label)
    spec.variables = mapping
    slot_name = {own: n for n, own in mapping.items()}
    for key in [k for k in parameters if k[0] == spec.name and k[1] in slot_name]:
        parameters[(spec.name, slot_name[key[1]])] = parameters.pop(key)


def _read_elements(sys_el: ET.Element, prefix: str, workdir: Path, path: Path, where: str,
                   parameters: dict, depth: int, units: list = ()) -> dict:
    """A system's ssd:Elements in document order (which is the step order's tie-break):
    components, and nested systems flattened as subsystems (``cosim.subsystem``)."""
    members: dict = {}
    elements = sys_el.find("ssd:Elements", NS)
    for i, el in enumerate(list(elements) if elements is not None else []):
        tag = el.tag.split("}")[-1]
        if tag == "Component":
            m = _read_component(el, i, prefix, workdir, path, where, parameters)
        elif tag == "System":
            m = _read_nested(el, i, prefix, workdir, path, where, parameters, depth + 1, units)
        else:
            raise ConfigError(f"{where}: ssd:{tag} inside ssd:Elements is not read by the "
                              "master (it runs components and nested systems)")
        if m.name in members:
            raise ConfigError(f"{where}: {tag}[{i}]: a second component named {m.name}; "
                              "names are unique")
        members[m.name] = m
    return members


def _read_nested(el: ET.Element, i: int, prefix: str, workdir: Path, path: Path, where: str,
                 parameters: dict, depth: int, units: list):
    """A nested ssd:System as a subsystem: its input and output connectors are aliases of
    the inner ends its connections join them to (SSP 1.0, 5.3.3)."""
    from cosim.subsystem import MAX_DEPTH, build

    name = el.get("name")
    w = f"{where}: System[{i}]"
    if not name:
        raise ConfigError(f"{w}: has no 'name'")
    check_name(name, w)
    full = prefix + name
    w = f"{where}: System {full!r}"
    if depth > MAX_DEPTH:
        raise ConfigError(f"{w}: systems nest more than {MAX_DEPTH} deep")
    declared: dict[str, dict] = {"input": {}, "output": {}}
    for c in el.findall("ssd:Connectors/ssd:Connector", NS):
        kind_ = c.get("kind")
        if kind_ not in declared or not c.get("name"):
            raise ConfigError(f"{w}: connector {c.get('name')!r} of kind {kind_!r}: the master "
                              "applies a nested system's input and output connectors only")
        typed = next(iter(c), None)
        declared[kind_][c.get("name")] = typed.get("unit") if typed is not None else None
    members = _read_elements(el, full + ".", workdir, path, w, parameters, depth, units)
    if not members:
        raise ConfigError(f"{w}: holds no ssd:Component")
    links = []
    for j, c in enumerate(el.findall("ssd:Connections/ssd:Connection", NS)):
        ends = [c.get(k) or "" for k in ("startElement", "startConnector", "endElement",
                                         "endConnector")]
        if not ends[1] or not ends[3]:
            raise ConfigError(f"{w}: Connection[{j}] needs startConnector and endConnector")
        links.append(Connection(*ends))
    links = renamed_links({m.name[len(full) + 1:]: m for m in members.values()}, links)
    return build(full, path, members, declared["input"], declared["output"], links, w, units)


def ssd_units(root: ET.Element, where: str) -> list:
    """The document's ssd:Units as FMPy-shaped unit definitions (name, baseUnit exponents,
    factor, offset): what a nested system's connector units mean (SSP 1.0, 5.3.2)."""
    from types import SimpleNamespace

    out = []
    for u in root.findall("ssd:Units/ssc:Unit", NS):
        b = u.find("ssc:BaseUnit", NS)
        exps = {e: int(_float_attr(b, e, f"{where}: Unit {u.get('name')!r}", 0))
                for e in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")}
        out.append(SimpleNamespace(name=u.get("name"), baseUnit=SimpleNamespace(
            **exps, factor=_float_attr(b, "factor", where, 1.0),
            offset=_float_attr(b, "offset", where, 0.0))))
    return out


def _read(path: Path, workdir: Path):
    from cosim.archive import check_xml

    ssd = workdir / "SystemStructure.ssd"
    if not ssd.is_file():
        raise ConfigError(f"{path}: has no SystemStructure.ssd; it is not an SSP")
    data = ssd.read_bytes()
    where = f"{path}: SystemStructure.ssd"
    check_xml(data, where)
    root = ET.fromstring(data)
    sys_el = root.find("ssd:System", NS)
    if sys_el is None:
        raise ConfigError(f"{where}: has no ssd:System element")
    parameters: dict = {}
    components = _read_elements(sys_el, "", workdir, path, where, parameters, 0,
                                ssd_units(root, where))
    if not components:
        raise ConfigError(f"{where}: the ssd:System has no ssd:Component")
    connections = []
    for i, c in enumerate(sys_el.findall("ssd:Connections/ssd:Connection", NS)):
        ends = [c.get(k) for k in ("startElement", "startConnector", "endElement",
                                   "endConnector")]
        if not all(ends):
            raise ConfigError(f"{where}: Connection[{i}] needs startElement, startConnector, "
                              "endElement and endConnector")
        connections.append(Connection(*ends))
    system = assemble(path, components, renamed_links(components, connections), [], None, None)
    exp = root.find("ssd:DefaultExperiment", NS)
    experiment = {"start_time": _float_attr(exp, "startTime", f"{where}: DefaultExperiment", 0.0),
                  "stop_time": _float_attr(exp, "stopTime", f"{where}: DefaultExperiment", None)}
    return system, parameters, experiment
