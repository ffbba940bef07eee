"""SSP 1.0 archives of a system: write one from a scenario, read one back into a system.

The archive holds ``SystemStructure.ssd`` (components, connectors, connections with their
transformations, subsystems as nested ``ssd:System`` elements, and the parameter values of the
scenario as inline ``ssv`` parameter sets) and the FMUs under ``resources/``. Only the
standard's elements are used, so third-party engines (libcosim, FMPy's SSP runner) can read
it, and annotations of our own types, which they ignore (a component's ``variables:`` map, a
connection's ``delay``).
Reading applies what ``cosim.ssp_content`` lists and refuses the rest by name.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from cosim.assembly import assemble
from cosim.entries import fmu_component
from cosim.errors import ConfigError, brief
from cosim.fmitypes import KIND, kind
from cosim.specs import ComponentSpec, Connection, SystemSpec
from cosim.ssp_names import DELAY_ANNOTATION, DELAY_NS, MAP_ANNOTATION, MAP_NS, float_attr
from cosim.units import unit_of
from cosim.yamlfile import check_name

NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
      "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping"}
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
    _write_body(sys_el, system, None, system.members, system.links, parameters, units)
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


def _write_body(sys_el: ET.Element, system: SystemSpec, owner, members: dict, links: list,
                parameters: dict, units: dict) -> None:
    """A system's ssd:Elements (components, nested systems) and ssd:Connections with their
    transformations, each end named as the FMU names it (a ``variables`` map is the
    master's, not the FMU's). ``owner``: the subsystem written, None at the top."""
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
    # SSP 1.0's schema wants at least one ssd:Connection in ssd:Connections.
    conns = ET.SubElement(sys_el, _q("ssd", "Connections")) if links else None
    for c in links:
        ends = {}
        for side, inst, var in (("start", c.src, c.src_var), ("end", c.dst, c.dst_var)):
            if inst:  # '': a connector of the enclosing system, which SSP names bare
                ends[f"{side}Element"] = inst
                var = local[inst].own_name(var) if hasattr(local[inst], "own_name") else var
            ends[f"{side}Connector"] = var
        source = (local[c.src] if c.src else owner).variable(c.src_var, str(system.path))
        el = ET.SubElement(conns, _q("ssd", "Connection"), **ends)
        _write_transform(el, c, source.type)
        if c.delay:
            _write_delay(el, c.delay)


def _local(name: str) -> str:
    return name.rsplit(".", 1)[-1]


def _write_component(elements: ET.Element, system: SystemSpec, comp, member: str,
                     parameters: dict, units: dict) -> None:
    if not comp.kind.exportable:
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


# A connection's delay: 1 (``cosim.cycles``), for which SSP 1.0 has no attribute: an
# annotation of our own type on the ssd:Connection, which other tools ignore (they order the
# components by their own rule; libcosim and FMPy's container read every input at t).


def _write_delay(el: ET.Element, steps: int) -> None:
    notes = ET.SubElement(el, _q("ssd", "Annotations"))
    note = ET.SubElement(notes, _q("ssc", "Annotation"), type=DELAY_ANNOTATION)
    ET.SubElement(note, f"{{{DELAY_NS}}}Delay", steps=str(steps))


def _write_nested(elements: ET.Element, system: SystemSpec, sub, parameters: dict,
                  units: dict) -> None:
    """A subsystem as a nested ssd:System: its connectors (with the units it declares),
    its elements and its connections, which name its own connectors bare (SSP 1.0, 5.3.3)."""
    el = ET.SubElement(elements, _q("ssd", "System"), name=_local(sub.name))
    connectors = ET.SubElement(el, _q("ssd", "Connectors"))
    known = {u.name: u for u in sub.model.unitDefinitions or []}
    for v in sub.model.modelVariables:
        c = ET.SubElement(connectors, _q("ssd", "Connector"), name=v.name, kind=v.causality)
        unit = unit_of(v)
        if unit is not None and (unit in units or unit in known):
            units.setdefault(unit, known.get(unit))
        else:
            unit = None
        ET.SubElement(c, _q("ssc", SSC_TYPES[v.type]), **({"unit": unit} if unit else {}))
    _write_body(el, system, sub, sub.members, sub.links, parameters, units)

def _write_transform(el: ET.Element, conn: Connection, typ: str) -> None:
    """A connection's transformation as SSP 1.0 writes it (``cosim.transforms``); ``typ``:
    the type of its start."""
    from cosim.transforms import transform_of

    t = transform_of(conn)
    if not t.convert:
        el.set("suppressUnitConversion", "true")
    if t.linear:
        ET.SubElement(el, _q("ssc", "LinearTransformation"), factor=repr(t.factor),
                      offset=repr(t.offset))
    if t.mapping:
        boolean = kind(typ) == "Boolean"
        table = ET.SubElement(el, _q("ssc", "BooleanMappingTransformation" if boolean else
                                     "IntegerMappingTransformation"))
        for source, target in t.mapping:
            ET.SubElement(table, _q("ssc", "MapEntry"), source=_value_text(typ, source),
                          target=_value_text(typ, target))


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
        if not comp.kind.exportable:  # in-process: no member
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
            if not comp.kind.exportable:
                continue  # refused by ssd_document above, naming it
            member = f"resources/{members[comp.name]}"
            if member not in z.namelist():
                z.write(comp.fmu, member)
    return path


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




def read_ssp(path: str | Path) -> tuple[SystemSpec, dict[tuple[str, str], object], dict]:
    """A system, its bound parameter values and the default experiment from an SSP archive,
    or from an unpacked one's ``.ssd`` file (its sources resolve in the SSD's folder)."""
    from cosim.archive import extract
    from cosim.tempdirs import TempDir

    path = Path(path)
    if path.suffix.lower() == ".ssd":
        if not path.is_file():
            raise ConfigError(f"{path}: file not found")
        return _read(path, path.resolve().parent, path.resolve())
    tmp = TempDir("ssp")
    try:
        result = _read(path, extract(path, tmp.path / "ssp", str(path), kind="SSP"))
    except BaseException:
        tmp.cleanup()  # a refused archive leaves nothing behind
        raise
    tmp.archive = path
    _WORKDIRS.append(tmp)
    return result


MAX_SSD_BYTES = 64 << 20  # an SSD is kB; FMPy's and libcosim's parsers read it whole too


@dataclass
class _Document:
    """What every element of one SSD is read against, and what reading it gathers."""

    path: Path
    workdir: Path  # where sources resolve: the extracted archive, or an unpacked SSD's folder
    units: dict  # the ssd:Units, name -> cosim.units.Unit
    step: float  # the macro step a component's osp:StepSizeHint is a multiple of
    parameters: dict = field(default_factory=dict)  # (component, variable) -> bound value
    unmatched: list = field(default_factory=list)  # bound names that match no variable
    steps: dict = field(default_factory=dict)  # component -> its osp:StepSizeHint in steps

    def bind(self, el: ET.Element, find, where: str) -> None:
        """The element's ssd:ParameterBindings, over what was bound before (SSP 1.0 5.2.3:
        an enclosing system's bindings win over its elements')."""
        from cosim import ssp_content as content

        values, missed = content.bindings(el, self.workdir, find, where)
        self.parameters.update(values)
        self.unmatched += missed


def _read(path: Path, workdir: Path, ssd: Path | None = None):
    from cosim import ssp_content as content
    from cosim.archive import check_xml

    ssd = ssd or workdir / "SystemStructure.ssd"
    if not ssd.is_file():
        raise ConfigError(f"{path}: has no SystemStructure.ssd; it is not an SSP")
    if ssd.stat().st_size > MAX_SSD_BYTES:
        raise ConfigError(f"{path}: its SSD is larger than {MAX_SSD_BYTES >> 20} MB")
    data = ssd.read_bytes()
    where = str(path) if path.suffix.lower() == ".ssd" else f"{path}: {ssd.name}"
    check_xml(data, where)
    root = ET.fromstring(data)
    if content.qname(root) == "ssd:SystemStructureDescription" and root.get("version") != "1.0":
        raise ConfigError(f"{where}: SSP version {brief(root.get('version'))}; this master "
                          "reads SSP 1.0")
    content.validate(data, "SystemStructureDescription.xsd", where)
    content.check_tree(root, where)
    sys_el = root.find("ssd:System", NS)
    content.check_top(sys_el, where)
    exp = root.find("ssd:DefaultExperiment", NS)
    step = content.osp_step(exp, where)  # libcosim's annotations: the macro step, and
    doc = _Document(path, workdir, content.read_units(root.find("ssd:Units", NS), where),
                    step or 0.1)  # each component's own (``_read_elements``)
    local, ports = _read_elements(sys_el, "", doc, where, 0)
    if not local:
        raise ConfigError(f"{where}: the ssd:System has no ssd:Component")
    links = content.connections(sys_el, local, ports, where)
    doc.bind(sys_el, _system_finder(local), f"{where}: ssd:System")
    system = assemble(path, local, links, [], None, None)
    if doc.unmatched:
        shown = ", ".join(doc.unmatched[:4]) + (" ..." if len(doc.unmatched) > 4 else "")
        system.warnings.append(f"{where}: {len(doc.unmatched)} bound parameter value(s) match "
                               f"no variable and are not applied (SSP 1.0 5.2.3): {shown}")
        import warnings

        from cosim.errors import SystemWarning
        warnings.warn(system.warnings[-1], SystemWarning, stacklevel=2)
    experiment = {"start_time": float_attr(exp, "startTime", f"{where}: DefaultExperiment", 0.0),
                  "stop_time": float_attr(exp, "stopTime", f"{where}: DefaultExperiment", None)}
    if step is not None:
        experiment["step"] = step
    experiment["steps"] = doc.steps
    return system, doc.parameters, experiment


def _read_elements(sys_el: ET.Element, prefix: str, doc: _Document, where: str,
                   depth: int) -> tuple[dict, dict]:
    """A system's ssd:Elements in document order (which is the step order's tie-break):
    components, and nested systems flattened as subsystems (``cosim.subsystem``), named
    ``prefix`` + their names (``pid.`` inside the nested system pid). Returns {local name:
    member} and each member's {variable: its connector's own unit or None}."""
    from cosim import ssp_content as content

    local, ports = {}, {}
    elements = sys_el.find("ssd:Elements", NS)
    for i, el in enumerate(list(elements) if elements is not None else []):
        tag = content.qname(el)
        if tag == "ssd:Component":
            m, port = _read_component(el, i, prefix, doc, where)
        elif tag == "ssd:System":
            m, port = _read_nested(el, i, prefix, doc, where, depth + 1)
        else:  # graphical content (check_tree refused everything else)
            continue
        name = el.get("name")
        if name in local:
            raise ConfigError(f"{where}: {tag[4:]}[{i}]: a second component named {m.name}; "
                              "names are unique")
        local[name], ports[name] = m, port
    doc.steps.update(content.osp_steps(sys_el, doc.step, where, prefix))
    return local, ports


def _read_component(el: ET.Element, i: int, prefix: str, doc: _Document,
                    where: str) -> tuple[ComponentSpec, dict]:
    """One ssd:Component: its FMU, its connectors checked against it (``cosim.ssp_content``),
    its variables: map (our annotation) applied, and its bindings."""
    from cosim import ssp_content as content
    from cosim.varmap import apply_map

    name = el.get("name")
    w = f"{where}: Component[{i}]"
    check_name(name, w)
    w += f" {name!r}"
    if el.get("type", "application/x-fmu-sharedlibrary") != "application/x-fmu-sharedlibrary":
        raise ConfigError(f"{w}: type {brief(el.get('type'))}; this master runs "
                          "components of type application/x-fmu-sharedlibrary (FMUs)")
    if el.get("implementation", "any") not in ("any", "CoSimulation"):
        raise ConfigError(f"{w}: implementation {brief(el.get('implementation'))}; this "
                          "master runs FMUs as co-simulation")
    fmu = _source(el, doc.workdir, w)
    spec = fmu_component(prefix + name, fmu, f"{doc.path}: component {prefix + name}")
    spec.origin = f"{Path(doc.path).resolve()}!/{el.get('source')}"
    ports = content.connectors(el, spec, doc.units, w)  # by the FMU's own names
    mapping = _read_map(el, f"{w}: annotation {MAP_ANNOTATION}")
    if mapping:
        spec.model = apply_map(spec.model, mapping, w, spec.label)
        spec.variables = mapping
        ports = {spec.slot_name(own): unit for own, unit in ports.items()}
    doc.bind(el, _component_finder(spec), w)
    return spec, ports


def _read_nested(el: ET.Element, i: int, prefix: str, doc: _Document, where: str,
                 depth: int):
    """A nested ssd:System as a subsystem: its input and output connectors are aliases of
    the inner ends its connections join them to (SSP 1.0, 5.3.3), in the units they declare;
    its connections carry their transformations, and its bindings apply over its elements'."""
    from cosim import ssp_content as content
    from cosim.subsystem import MAX_DEPTH, build
    from cosim.units import definition

    name = el.get("name")
    check_name(name, f"{where}: System[{i}]")
    full = prefix + name
    w = f"{where}: ssd:System {full!r}"
    if depth > MAX_DEPTH:
        raise ConfigError(f"{w}: systems nest more than {MAX_DEPTH} deep")
    declared, types = content.system_connectors(el, doc.units, w)
    local, ports = _read_elements(el, full + ".", doc, w, depth)
    if not local:
        raise ConfigError(f"{w}: holds no ssd:Component; a nested system holds the "
                          "components it stands for")
    ports[""] = dict.fromkeys([*declared["input"], *declared["output"]])
    links = content.connections(el, local, ports, w, nested=True)
    sub = build(full, doc.path, {m.name: m for m in local.values()}, declared["input"],
                declared["output"], links, w, [definition(u) for u in doc.units.values()])
    content.check_connector_types(sub, types, w)
    doc.bind(el, _finder(sub), w)
    return sub, dict.fromkeys(sub.connectors)


def _finder(member):
    """``find(name)`` for the names a parameter binding on ``member`` gives
    (``cosim.ssp_content.bindings``): (the variable, its model, [(component, variable, what
    the value goes through on its way) for each real end]), or None."""
    from cosim.subsystem import Subsystem

    if isinstance(member, Subsystem):
        return _system_finder({member.local(n): m for n, m in member.members.items()}, member)
    return _component_finder(member)


def _component_finder(spec: ComponentSpec):
    own = {spec.own_name(v.name): v.name for v in spec.model.modelVariables}

    def find(name: str):
        if name not in own:  # an SSD names the FMU's own variables
            return None
        v = spec.variable(own[name], str(spec.origin))
        return v, spec.model, [(spec.name, v.name, None)]
    return find


def _system_finder(local: dict, sub=None):
    """A system's names: 'element.name' of its elements (at any depth), a bare name one of
    its own input connectors (``sub``, a nested system), whose value goes on to every inner
    end it feeds as a connection's would (``cosim.transforms.along``)."""
    from cosim.transforms import along

    def find(name: str):
        head, dot, rest = name.partition(".")
        if dot:
            return _finder(local[head])(rest) if head in local else None
        c = sub.connectors.get(name) if sub is not None else None
        if c is None or c.causality != "input":
            return None
        ends = [(*end, along(hops, str(sub.path))) for end, hops in c.hops.items()]
        return sub.variable(name, str(sub.path)), sub.model, ends
    return find
