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

from cosim.errors import ConfigError, brief
from cosim.fmitypes import KIND, kind
from cosim.system import (
    ComponentSpec,
    Connection,
    SystemSpec,
    check_name,
    read_fmu,
    validate_system,
)
from cosim.units import unit_of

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
    """The SystemStructureDescription of ``system`` with ``parameters`` bound."""
    root = ET.Element(_q("ssd", "SystemStructureDescription"), version="1.0", name=name)
    sys_el = ET.SubElement(root, _q("ssd", "System"), name="loop")
    elements = ET.SubElement(sys_el, _q("ssd", "Elements"))
    members = fmu_members(system)
    units: dict[str, object] = {}  # unit name -> its FMU's definition
    for comp in system.components.values():
        if comp.fmu is None:
            raise ConfigError(f"{system.path}: components.{comp.name} runs in-process "
                              f"({comp.label}); an SSP holds FMUs: build it into one first")
        el = ET.SubElement(elements, _q("ssd", "Component"), name=comp.name,
                           type="application/x-fmu-sharedlibrary",
                           source=f"resources/{members[comp.name]}")
        connectors = ET.SubElement(el, _q("ssd", "Connectors"))
        defined = {u.name: u for u in comp.model.unitDefinitions or []}
        for v in comp.model.modelVariables:
            if v.causality in ("input", "output", "parameter"):
                c = ET.SubElement(connectors, _q("ssd", "Connector"), name=v.name,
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
            pset = ET.SubElement(pv, _q("ssv", "ParameterSet"), version="1.0", name=comp.name)
            params = ET.SubElement(pset, _q("ssv", "Parameters"))
            variables = {v.name: v for v in comp.model.modelVariables}
            for var, val in values.items():
                typ = variables[var].type
                p = ET.SubElement(params, _q("ssv", "Parameter"), name=var)
                ET.SubElement(p, _q("ssv", SSC_TYPES[typ]), value=_value_text(typ, val))
    # SSP 1.0's schema wants at least one ssd:Connection in ssd:Connections.
    conns = ET.SubElement(sys_el, _q("ssd", "Connections")) if system.connections else None
    for c in system.connections:
        _write_transform(ET.SubElement(conns, _q("ssd", "Connection"), startElement=c.src,
                                       startConnector=c.src_var, endElement=c.dst,
                                       endConnector=c.dst_var), c, system)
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


def _write_transform(el: ET.Element, conn: Connection, system: SystemSpec) -> None:
    """A connection's transformation as SSP 1.0 writes it (``cosim.transforms``)."""
    from cosim.transforms import transform_of

    t = transform_of(conn)
    if not t.convert:
        el.set("suppressUnitConversion", "true")
    if t.linear:
        ET.SubElement(el, _q("ssc", "LinearTransformation"), factor=repr(t.factor),
                      offset=repr(t.offset))
    if t.mapping:
        typ = system.components[conn.src].variable(conn.src_var, str(system.path)).type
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
            p = ET.SubElement(params, _q("ssv", "Parameter"), name=f"{comp}.{var}")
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


def _float_attr(el, name: str, where: str, default):
    text = el.get(name) if el is not None else None
    if text is None:
        return default
    try:
        return float(text)
    except ValueError:
        raise ConfigError(f"{where}: {name}={text[:40]!r} is not a number") from None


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
    units = content.read_units(root.find("ssd:Units", NS), where)
    sys_el = root.find("ssd:System", NS)
    components, ports = _components(path, sys_el, workdir, units, where)
    parameters, unmatched = _bindings(sys_el, components, workdir, where)
    connections = content.connections(sys_el, components, ports, where)
    system = SystemSpec(path, components, connections, seeds=[])
    validate_system(system)
    if unmatched:
        shown = ", ".join(unmatched[:4]) + (" ..." if len(unmatched) > 4 else "")
        system.warnings.append(f"{where}: {len(unmatched)} bound parameter value(s) match no "
                               f"variable and are not applied (SSP 1.0 5.2.3): {shown}")
        import warnings

        from cosim.system import SystemWarning
        warnings.warn(system.warnings[-1], SystemWarning, stacklevel=2)
    exp = root.find("ssd:DefaultExperiment", NS)
    experiment = {"start_time": _float_attr(exp, "startTime", f"{where}: DefaultExperiment", 0.0),
                  "stop_time": _float_attr(exp, "stopTime", f"{where}: DefaultExperiment", None)}
    step = content.osp_step(exp, where)  # libcosim's annotations: the macro step, and
    if step is not None:  # each component's own
        experiment["step"] = step
    experiment["steps"] = content.osp_steps(sys_el, step or 0.1, where)
    return system, parameters, experiment


def _components(path: Path, sys_el, workdir: Path, units: dict, where: str):
    """{name: ComponentSpec} of the system's FMUs, and each one's {variable: connector
    unit} (``cosim.ssp_content.connectors``)."""
    from cosim import ssp_content as content

    components, ports = {}, {}
    for i, el in enumerate(sys_el.findall("ssd:Elements/ssd:Component", NS)):
        name = el.get("name")
        w = f"{where}: Component[{i}]"
        check_name(name, w)
        if name in components:
            raise ConfigError(f"{w}: a second component named {name}; names are unique")
        w += f" {name!r}"
        if el.get("type", "application/x-fmu-sharedlibrary") != "application/x-fmu-sharedlibrary":
            raise ConfigError(f"{w}: type {brief(el.get('type'))}; this master runs "
                              "components of type application/x-fmu-sharedlibrary (FMUs)")
        if el.get("implementation", "any") not in ("any", "CoSimulation"):
            raise ConfigError(f"{w}: implementation {brief(el.get('implementation'))}; this "
                              "master runs FMUs as co-simulation")
        fmu = _source(el, workdir, w)
        spec = ComponentSpec(name, fmu, source=fmu)
        spec.origin = f"{Path(path).resolve()}!/{el.get('source')}"
        spec.model = read_fmu(spec.fmu, f"{path}: component {name}")
        components[name] = spec
        ports[name] = content.connectors(el, spec, units, w)
    if not components:
        raise ConfigError(f"{where}: the ssd:System has no ssd:Component")
    return components, ports


def _bindings(sys_el, components: dict, workdir: Path, where: str) -> tuple[dict, list]:
    """The bound values, each component's bindings first, then the system's (which win,
    SSP 1.0 5.2.3); and the names no variable matched."""
    from cosim import ssp_content as content

    def finder(comp: str | None):
        def find(name: str):
            c, var = (comp, name) if comp else (name.split(".", 1) + [""])[:2]
            spec = components.get(c)
            if spec is None or var not in {v.name for v in spec.model.modelVariables}:
                return None
            return c, spec.variable(var, where), spec.model
        return find

    parameters, unmatched = {}, []
    for i, el in enumerate(sys_el.findall("ssd:Elements/ssd:Component", NS)):
        values, missed = content.bindings(el, workdir, finder(el.get("name")),
                                          f"{where}: Component[{i}] {el.get('name')!r}")
        parameters.update(values)
        unmatched += missed
    values, missed = content.bindings(sys_el, workdir, finder(None), f"{where}: ssd:System")
    parameters.update(values)
    return parameters, unmatched + missed
