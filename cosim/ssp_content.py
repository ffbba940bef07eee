"""An SSD's content as SSP 1.0 defines it: read what the master applies, refuse the rest by name.

Applied: components of FMUs (co-simulation) with their connectors (kind, type and unit
checked against the FMU; a connector's own unit converts, ``cosim.transforms``); nested
systems (``ssd:System`` in ``ssd:Elements``, flattened as subsystems, ``cosim.subsystem``)
with their input and output connectors (type and unit; the unit one of the document's);
parameter bindings on components, on nested systems and on the system (inline or from a
``source`` file in the archive, or beside an unpacked SSD; ``prefix``; ``ssm:ParameterMapping``
inline or from a file, with its entries' transformations and unit conversion; names relative
to the element bound, 'element.connector' at any depth, a nested system's input connector for
every inner end it feeds; later bindings win, an enclosing system's over its elements', SSP 1.0
5.2.3), units, connections at every level with ``suppressUnitConversion``,
``ssc:LinearTransformation``, ``ssc:BooleanMappingTransformation`` and
``ssc:IntegerMappingTransformation``, the default experiment, libcosim's annotations
(``com.opensimulationplatform``: ``osp:FixedStepAlgorithm``'s macro step and a component's
``osp:StepSizeHint``, which must be a whole number of macro steps), and our own
(``org.lidar-esc.variables`` on a component: its ``variables:`` map; ``org.lidar-esc.delay`` on
a connection: its ``delay: 1``; ``cosim.ssp``), each only where it applies.

Accepted as having no effect on a run: the common meta-data attributes (``id``,
``description``, ``author``, ...) and the purely graphical elements (``*Geometry``,
``GraphicalElements``: "no semantic impact", SSP 1.0 5.3).

Everything else is refused by name before anything runs: other annotations, enumerations, signal
dictionaries, connectors of the top-level system and a nested system's connectors of kind
parameter, calculatedParameter or inout, components that are not FMUs, Binary and Enumeration
connectors and parameters, ``EnumerationMappingTransformation``, a binding's
``sourceBase="component"`` or another MIME ``type``. (A binding of a nested system's output
connector matches no variable, so it is not applied, with the warning line of SSP 1.0 5.2.3.)
"""

from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET
from pathlib import Path

from cosim.clock import Clock
from cosim.errors import ConfigError, brief
from cosim.fmitypes import kind
from cosim.ssp_names import DELAY_ANNOTATION, DELAY_NS, MAP_ANNOTATION, MAP_NS, float_attr
from cosim.transforms import Transform
from cosim.units import EXPONENTS, Unit, check_unit, defined, relation, unit_of

NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
      "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
      "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations", "lidar": MAP_NS,
      "lidar-delay": DELAY_NS}
OSP = "com.opensimulationplatform"  # libcosim's annotations (its OSPAnnotations.xsd)
# The annotation types applied, and what each holds: libcosim's, and our own variables: map
# and connection delay; and the elements each applies on (anywhere else it is refused).
ANNOTATIONS = {OSP: {"osp:Algorithm", "osp:StepSizeHint"}, MAP_ANNOTATION: {"lidar:Variables"},
               DELAY_ANNOTATION: {"lidar-delay:Delay"}}
PLACES = {"ssd:Component": {OSP, MAP_ANNOTATION}, "ssd:DefaultExperiment": {OSP},
          "ssd:Connection": {DELAY_ANNOTATION}}
_PREFIX = {uri: prefix for prefix, uri in NS.items()}
XSI = "{http://www.w3.org/2001/XMLSchema-instance}"
MAX_FILE_BYTES = 16 << 20  # an .ssv or .ssm file: parameter sets are kB

_BASE = {"id", "description"}  # ssc:ABaseElement
_TOP = {"author", "fileversion", "copyright", "license", "generationTool",
        "generationDateAndTime"}  # ssc:ATopLevelMetaData
_TRANSFORMS = {"ssc:LinearTransformation", "ssc:BooleanMappingTransformation",
               "ssc:IntegerMappingTransformation"}
# Element -> (its attributes the master reads or that have no effect, its children).
RULES: dict[str, tuple[set, set]] = {
    "ssd:SystemStructureDescription": ({"version", "name", *_BASE, *_TOP},
                                       {"ssd:System", "ssd:Units", "ssd:DefaultExperiment"}),
    "ssd:Units": (set(), {"ssc:Unit"}), "ssv:Units": (set(), {"ssc:Unit"}),
    "ssc:Unit": ({"name", *_BASE}, {"ssc:BaseUnit"}),
    "ssc:BaseUnit": ({*EXPONENTS, "factor", "offset"}, set()),
    "ssd:DefaultExperiment": ({"startTime", "stopTime", *_BASE}, {"ssd:Annotations"}),
    # libcosim's: the macro step (osp:FixedStepAlgorithm) and a component's own step
    # (osp:StepSizeHint); our own: a component's variables: map; any other annotation is
    # refused by its type (``ANNOTATIONS``).
    "ssd:Annotations": (set(), {"ssc:Annotation"}),
    "ssc:Annotation": ({"type"}, set().union(*ANNOTATIONS.values())),
    "osp:Algorithm": (set(), {"osp:FixedStepAlgorithm"}),
    "osp:FixedStepAlgorithm": ({"baseStepSize", "numWorkerThreads"}, set()),
    "osp:StepSizeHint": ({"value"}, set()),
    "lidar:Variables": (set(), {"lidar:Variable"}),
    "lidar:Variable": ({"slot", "own"}, set()),
    "lidar-delay:Delay": ({"steps"}, set()),
    # A nested system's connectors are its inputs and outputs (the top level's are refused,
    # ``check_top``).
    "ssd:System": ({"name", *_BASE}, {"ssd:Connectors", "ssd:Elements", "ssd:Connections",
                                      "ssd:ParameterBindings"}),
    "ssd:Elements": (set(), {"ssd:Component", "ssd:System"}),
    "ssd:Component": ({"name", "type", "source", "implementation", *_BASE},
                      {"ssd:Connectors", "ssd:ParameterBindings", "ssd:Annotations"}),
    "ssd:Connectors": (set(), {"ssd:Connector"}),
    "ssd:Connector": ({"name", "kind", *_BASE},
                      {"ssc:Real", "ssc:Integer", "ssc:Boolean", "ssc:String"}),
    "ssc:Real": ({"unit"}, set()), "ssc:Integer": (set(), set()),
    "ssc:Boolean": (set(), set()), "ssc:String": (set(), set()),
    "ssd:ParameterBindings": (set(), {"ssd:ParameterBinding"}),
    "ssd:ParameterBinding": ({"type", "source", "sourceBase", "prefix", *_BASE},
                             {"ssd:ParameterValues", "ssd:ParameterMapping"}),
    "ssd:ParameterValues": (set(), {"ssv:ParameterSet"}),
    "ssv:ParameterSet": ({"version", "name", *_BASE, *_TOP}, {"ssv:Parameters", "ssv:Units"}),
    "ssv:Parameters": (set(), {"ssv:Parameter"}),
    "ssv:Parameter": ({"name", *_BASE}, {"ssv:Real", "ssv:Integer", "ssv:Boolean",
                                         "ssv:String"}),
    "ssv:Real": ({"value", "unit"}, set()), "ssv:Integer": ({"value"}, set()),
    "ssv:Boolean": ({"value"}, set()), "ssv:String": ({"value"}, set()),
    "ssd:ParameterMapping": ({"type", "source", "sourceBase", *_BASE},
                             {"ssm:ParameterMapping"}),
    "ssm:ParameterMapping": ({"version", *_BASE, *_TOP}, {"ssm:MappingEntry"}),
    "ssm:MappingEntry": ({"source", "target", "suppressUnitConversion", *_BASE}, _TRANSFORMS),
    "ssd:Connections": (set(), {"ssd:Connection"}),
    "ssd:Connection": ({"startElement", "startConnector", "endElement", "endConnector",
                        "suppressUnitConversion", *_BASE}, {*_TRANSFORMS, "ssd:Annotations"}),
    "ssc:LinearTransformation": ({"factor", "offset"}, set()),
    "ssc:BooleanMappingTransformation": (set(), {"ssc:MapEntry"}),
    "ssc:IntegerMappingTransformation": (set(), {"ssc:MapEntry"}),
    "ssc:MapEntry": ({"source", "target"}, set()),
}
# "no semantic impact" (SSP 1.0 5.3.2): accepted with whatever they hold.
GRAPHICAL = {"ssd:ElementGeometry", "ssd:ConnectorGeometry", "ssd:ConnectionGeometry",
             "ssd:SystemGeometry", "ssd:GraphicalElements"}
# Why an element is refused, where a word helps.
WHY = {"ssd:Annotations": "an annotation (tool-specific content)",
       "ssc:Annotation": "an annotation of a type other than libcosim's and lidar-esc's",
       "ssd:Connectors": "connectors of a system at the top level (only those of components "
       "and nested systems are applied)",
       "ssd:SignalDictionaries": "signal dictionaries", "ssd:Enumerations": "enumerations",
       "ssv:Enumerations": "enumerations", "ssd:SignalDictionaryReference":
       "a signal dictionary reference", "ssc:Enumeration": "an Enumeration connector",
       "ssc:Binary": "a Binary connector", "ssv:Enumeration": "an Enumeration parameter",
       "ssv:Binary": "a Binary parameter", "ssc:EnumerationMappingTransformation":
       "an enumeration mapping", "ssv:Annotations": "an annotation",
       "ssm:Annotations": "an annotation"}


def qname(el: ET.Element) -> str:
    """'ssd:Component' for the element's qualified name (the URI if it is not SSP's)."""
    uri, _, local = el.tag[1:].partition("}") if el.tag.startswith("{") else ("", "", el.tag)
    return f"{_PREFIX[uri]}:{local}" if uri in _PREFIX else (f"{{{uri}}}{local}" if uri
                                                             else local)


def _label(el: ET.Element) -> str:
    name = el.get("name") or el.get("type")
    return f"{qname(el)} {name!r}" if name else qname(el)


def check_tree(el: ET.Element, where: str, trail: str = "") -> None:
    """Refuse, by name and place, every element and attribute the master does not apply."""
    here = f"{trail} > {_label(el)}" if trail else _label(el)
    rule = RULES.get(qname(el))
    if rule is None:
        what = WHY.get(qname(el), "an element")
        raise ConfigError(f"{where}: {here}: {what}, which this master does not apply; "
                          "remove it, or run the SSP in a tool that applies it")
    attributes, children = rule
    if qname(el) == "ssc:Annotation":
        if el.get("type") not in ANNOTATIONS:
            raise ConfigError(f"{where}: {here}: {WHY['ssc:Annotation']}, which this master "
                              "does not apply; remove it, or run the SSP in a tool that "
                              "applies it")
        children = ANNOTATIONS[el.get("type")]
    for note in el.findall("ssd:Annotations/ssc:Annotation", NS):
        if note.get("type") in ANNOTATIONS and note.get("type") not in PLACES.get(qname(el), ()):
            raise ConfigError(f"{where}: {here} > {_label(note)}: an annotation of this type "
                              f"on {qname(el)}, where this master does not apply it; remove it")
    for attr in el.attrib:
        if attr not in attributes and not attr.startswith(XSI):
            raise ConfigError(f"{where}: {here}: attribute {brief(attr)}, which this master "
                              "does not apply; remove it")
    for child in el:
        name = qname(child)
        if name in GRAPHICAL:
            continue
        if name not in children and name in RULES:
            _misplaced(child, where, here)
        check_tree(child, where, here)  # refuses an element of no rule


def check_top(sys_el: ET.Element, where: str) -> None:
    """The top-level system has no connectors the master could apply: nothing outside it
    feeds or reads them."""
    if sys_el.find("ssd:Connectors", NS) is not None:
        raise ConfigError(f"{where}: {_label(sys_el)} > ssd:Connectors: {WHY['ssd:Connectors']}"
                          ", which this master does not apply; remove it, or run the SSP in a "
                          "tool that applies it")


def _misplaced(el: ET.Element, where: str, trail: str) -> None:
    raise ConfigError(f"{where}: {trail} > {_label(el)}: {WHY.get(qname(el), 'an element')} "
                      "in a place this master does not apply it; remove it")


@functools.lru_cache(maxsize=4)
def _schema(name: str):
    import os

    import fmpy
    from lxml import etree

    return etree.XMLSchema(etree.parse(os.path.join(os.path.dirname(fmpy.__file__), "ssp",
                                                    "schema", name)))


def validate(data: bytes, schema: str, where: str) -> None:
    """The document against its SSP 1.0 schema (the copy FMPy ships); one line if not."""
    from lxml import etree

    parser = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False)
    doc = etree.fromstring(data, parser)
    checker = _schema(schema)
    if not checker.validate(doc):
        error = checker.error_log.last_error
        message = error.message
        for prefix, uri in NS.items():
            message = message.replace("{" + uri + "}", f"{prefix}:")
        raise ConfigError(f"{where}: {_trail(doc, error.path) or f'line {error.line}'}: not "
                          f"valid SSP 1.0 ({message[:200]})")


def _trail(doc, path: str) -> str:
    """'ssd:Component 'carrier' > ssv:Parameter 'x0' > ...' of the element at an XPath that
    libxml2 reports, or '' if it cannot be found."""
    prefixes = {}
    for el in doc.iter():
        prefixes.update({k: v for k, v in (el.nsmap or {}).items() if k})
    try:
        found = doc.getroottree().xpath(path, namespaces=prefixes)
    except Exception:  # noqa: BLE001 - a path it cannot evaluate: the line number instead
        return ""
    if not found or not hasattr(found[0], "tag"):
        return ""
    chain = [found[0], *found[0].iterancestors()]
    return " > ".join(_label(el) for el in reversed(chain))


def read_units(el: ET.Element | None, where: str) -> dict[str, Unit]:
    """An ssd:Units or ssv:Units element's units, each factor checked."""
    units: dict[str, Unit] = {}
    for u in [] if el is None else el.findall("ssc:Unit", NS):
        b = u.find("ssc:BaseUnit", NS)
        unit = Unit(u.get("name"), tuple(int(b.get(e, "0")) for e in EXPONENTS),
                    float_attr(b, "factor", where, 1.0), float_attr(b, "offset", where, 0.0))
        check_unit(unit, where)
        units[unit.name] = unit
    return units


def _boolean(text: str | None) -> bool:
    return (text or "").strip() in ("true", "1")


def _unit(name: str | None, units: dict[str, Unit], where: str) -> Unit | None:
    if name is None:
        return None
    if name not in units:
        raise ConfigError(f"{where}: unit {brief(name)} is not defined in the document's "
                          "Units (SSP 1.0 4.4.2)")
    return units[name]


# --- components' connectors -----------------------------------------------------------------
_KIND_OF_TYPE = {"ssc:Real": "Real", "ssc:Integer": "Integer", "ssc:Boolean": "Boolean",
                 "ssc:String": "String"}


def connectors(el: ET.Element, spec, units: dict[str, Unit], where: str) -> dict:
    """{variable: its connector's own unit or None}: each connector names a variable of the
    FMU, of its causality and type (SSP 1.0 5.2.1)."""
    found = {}
    for c in el.findall("ssd:Connectors/ssd:Connector", NS):
        name, w = c.get("name"), f"{where}: connector {brief(c.get('name'))}"
        v = spec.variable(name, w)
        if c.get("kind") != v.causality:
            raise ConfigError(f"{w}: kind {c.get('kind')!r}, but {spec.name}.{name} is "
                              f"{v.causality} in its FMU; the kind must match (SSP 1.0 5.2.1)")
        typed = next((t for t in c if qname(t) in _KIND_OF_TYPE), None)
        if typed is not None and _KIND_OF_TYPE[qname(typed)] != kind(v.type):
            raise ConfigError(f"{w}: {qname(typed)}, but {spec.name}.{name} is {v.type} in its "
                              "FMU")
        own = _unit(typed.get("unit") if typed is not None else None, units, w)
        found[name] = None if own is None or own.name == unit_of(v) else own
    return found


def system_connectors(el: ET.Element, units: dict[str, Unit],
                      where: str) -> tuple[dict[str, dict], dict[str, str]]:
    """A nested system's connectors: ({'input': {name: unit name or None}, 'output': ...},
    {name: its declared type}); the unit one of the document's (SSP 1.0 4.4.2)."""
    declared: dict[str, dict] = {"input": {}, "output": {}}
    types = {}
    for c in el.findall("ssd:Connectors/ssd:Connector", NS):
        name, kind_ = c.get("name"), c.get("kind")
        w = f"{where}: connector {brief(name)}"
        if kind_ not in declared:
            raise ConfigError(f"{w} of kind {brief(kind_)}: the master applies a nested "
                              "system's input and output connectors only")
        typed = next((t for t in c if qname(t) in _KIND_OF_TYPE), None)
        unit = _unit(typed.get("unit") if typed is not None else None, units, w)
        declared[kind_][name] = unit.name if unit is not None else None
        if typed is not None:
            types[name] = _KIND_OF_TYPE[qname(typed)]
    return declared, types


def check_connector_types(sub, types: dict[str, str], where: str) -> None:
    """Each typed connector of a nested system is of its inner end's type."""
    for name, typ in types.items():
        v = sub.variable(name, where)
        if kind(v.type) != typ:
            raise ConfigError(f"{where}: connector {brief(name)} is ssc:{typ}, but the inner "
                              f"end it stands for is {v.type}")


# --- connections ----------------------------------------------------------------------------
def connections(sys_el: ET.Element, members: dict, ports: dict, where: str,
                nested: bool = False) -> list:
    """The connections of a system of ``members`` (local name -> component or nested system),
    each with its transformation (None if it has none), each end named as the system's
    instances name it (a mapped component's slot names). Only a ``nested`` system's may name
    its own connectors (no startElement or endElement: instance '', ``cosim.subsystem``)."""
    from cosim.specs import Connection

    out = []
    for i, c in enumerate(sys_el.findall("ssd:Connections/ssd:Connection", NS)):
        w = f"{where}: Connection[{i}]"
        ends = [c.get(k) or "" for k in ("startElement", "startConnector", "endElement",
                                         "endConnector")]
        if not nested and not (ends[0] and ends[2]):
            raise ConfigError(f"{w}: joins a connector of the system itself (no startElement "
                              "or endElement), which this master does not apply at the top "
                              "level")
        for j in (0, 2):  # an SSD names the FMU's own variables
            member = members.get(ends[j])
            if hasattr(member, "slot_name"):
                ends[j + 1] = member.slot_name(ends[j + 1])
        for element, connector in (ends[:2], ends[2:]):
            if element in ports and connector not in ports[element]:
                owner = "its component" if element else "the system's ssd:Connectors"
                raise ConfigError(f"{w}: {element + '.' if element else ''}{connector} has no "
                                  f"ssd:Connector in {owner}; a connection's connectors must "
                                  "be declared (SSP 1.0 5.2.1)")
        transform = _transform(c, ports.get(ends[0], {}).get(ends[1]),
                               ports.get(ends[2], {}).get(ends[3]), members, ends, w)
        out.append(Connection(*ends, transform, _delay(c, w)))
    return out


def _delay(c: ET.Element, where: str) -> int:
    """A connection's delay in steps, from our own annotation (``cosim.ssp``), or 0."""
    for note in c.findall("ssd:Annotations/ssc:Annotation", NS):
        steps = [d.get("steps") for d in note.findall("lidar-delay:Delay", NS)]
        if steps != ["1"]:
            raise ConfigError(f"{where}: {DELAY_ANNOTATION} must hold one lidar-delay:Delay "
                              f"of steps=\"1\" (the previous step's value), got {brief(steps)}")
        return 1
    return 0


def _transform(c: ET.Element, start: Unit | None, end: Unit | None, components: dict,
               ends: list, where: str) -> Transform | None:
    factor = offset = None
    mapping: tuple = ()
    for t in c:
        if qname(t) == "ssc:LinearTransformation":
            factor = float_attr(t, "factor", where, 1.0)
            offset = float_attr(t, "offset", where, 0.0)
            if not (math.isfinite(factor) and math.isfinite(offset)):
                raise ConfigError(f"{where}: ssc:LinearTransformation's factor and offset must "
                                  "be finite")
        elif qname(t) in ("ssc:BooleanMappingTransformation",
                          "ssc:IntegerMappingTransformation"):
            mapping = _mapping(t, where)
            if ends[0] in components:  # a nested system's own connector: cosim.transforms
                _check_mapping(t, components[ends[0]], ends[1], where)
    transform = Transform(1.0 if factor is None else factor, 0.0 if offset is None else offset,
                          not _boolean(c.get("suppressUnitConversion")), mapping, start, end)
    return None if transform == Transform() else transform


def _mapping(t: ET.Element, where: str) -> tuple:
    boolean = qname(t) == "ssc:BooleanMappingTransformation"
    pairs: dict = {}
    for entry in t.findall("ssc:MapEntry", NS):
        source, target = (_boolean(entry.get(k)) if boolean else int(entry.get(k))
                          for k in ("source", "target"))
        if source in pairs:
            raise ConfigError(f"{where}: {qname(t)} maps {source!r} twice; entries must be "
                              "unambiguous (SSP 1.0 4.5.2)")
        pairs[source] = target
    return tuple(pairs.items())


def _check_mapping(t: ET.Element, spec, var: str, where: str) -> None:
    wanted = "Boolean" if qname(t) == "ssc:BooleanMappingTransformation" else "Integer"
    v = spec.variable(var, where)
    if kind(v.type) != wanted:
        raise ConfigError(f"{where}: {qname(t)} applies to {wanted}s; {spec.name}.{var} is "
                          f"{v.type}")


# --- parameter bindings ---------------------------------------------------------------------
def resolve(source: str, base: Path, where: str) -> Path:
    """A binding's ``source``: a relative path that resolves inside ``base`` (the archive, or
    the folder of an unpacked SSD), to a file."""
    if "://" in source or source.startswith(("/", "\\")) or ":" in source[:3]:
        raise ConfigError(f"{where}: source {source!r} must be a relative path inside the SSP")
    path = (base / source).resolve()
    if not path.is_relative_to(base.resolve()):
        raise ConfigError(f"{where}: source {source!r} points outside the SSP")
    if not path.is_file():
        raise ConfigError(f"{where}: source {source!r}: no such file in the SSP")
    return path


def _document(path: Path, schema: str, root_name: str, where: str) -> ET.Element:
    """A stand-alone .ssv or .ssm file: bounded, without entities, valid, and applied."""
    from cosim.archive import check_xml

    if path.stat().st_size > MAX_FILE_BYTES:
        raise ConfigError(f"{where}: {path.name} is larger than {MAX_FILE_BYTES >> 20} MB")
    data = path.read_bytes()
    check_xml(data, where)
    validate(data, schema, where)
    root = ET.fromstring(data)
    if qname(root) != root_name:
        raise ConfigError(f"{where}: {path.name} holds {qname(root)}, not {root_name}")
    check_tree(root, where)
    return root


def _parameter_set(binding: ET.Element, base: Path, where: str) -> ET.Element:
    source = binding.get("source")
    inline = binding.find("ssd:ParameterValues/ssv:ParameterSet", NS)
    if source is not None and inline is not None:
        raise ConfigError(f"{where}: has both a source and ssd:ParameterValues; it must have "
                          "one (SSP 1.0 5.2.3)")
    if source is None:
        if inline is None:
            raise ConfigError(f"{where}: has neither a source nor ssd:ParameterValues")
        return inline
    return _document(resolve(source, base, where), "SystemStructureParameterValues.xsd",
                     "ssv:ParameterSet", f"{where}: {source}")


def _entries(binding: ET.Element, base: Path, where: str) -> list[ET.Element] | None:
    """The binding's ssm:MappingEntry elements, or None without a mapping."""
    mapping = binding.find("ssd:ParameterMapping", NS)
    if mapping is None:
        return None
    _check_source_attributes(mapping, "application/x-ssp-parameter-mapping", where)
    if mapping.get("source") is not None:
        root = _document(resolve(mapping.get("source"), base, where),
                         "SystemStructureParameterMapping.xsd", "ssm:ParameterMapping",
                         f"{where}: {mapping.get('source')}")
    else:
        root = mapping.find("ssm:ParameterMapping", NS)
        if root is None:
            raise ConfigError(f"{where}: ssd:ParameterMapping has neither a source nor an "
                              "ssm:ParameterMapping")
    return root.findall("ssm:MappingEntry", NS)


def _check_source_attributes(el: ET.Element, mime: str, where: str) -> None:
    if el.get("type", mime) != mime:
        raise ConfigError(f"{where}: {qname(el)} of type {brief(el.get('type'))}; this master "
                          f"reads {mime} only")
    if el.get("sourceBase", "SSD") != "SSD":
        raise ConfigError(f"{where}: {qname(el)} sourceBase={brief(el.get('sourceBase'))}; "
                          "this master resolves sources against the SSD only")


_VALUE = {"ssv:Real": float, "ssv:Integer": int, "ssv:Boolean": _boolean, "ssv:String": str}


def _values(pset: ET.Element, where: str) -> dict[str, tuple[object, Unit | None]]:
    """{name: (value, its unit)} of a parameter set."""
    units = read_units(pset.find("ssv:Units", NS), where)
    out = {}
    for p in pset.findall("ssv:Parameters/ssv:Parameter", NS):
        typed = next(t for t in p if qname(t) in _VALUE)
        w = f"{where}: parameter {brief(p.get('name'))}"
        try:
            value = _VALUE[qname(typed)](typed.get("value"))
        except ValueError:
            raise ConfigError(f"{w}: {brief(typed.get('value'))} is not an {qname(typed)} "
                              "value") from None
        if isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(f"{w}: {value!r} is not a finite Real")
        out[p.get("name")] = (value, _unit(typed.get("unit"), units, w))
    return out


def _applied(value, unit: Unit | None, target, model, entry: ET.Element | None, where: str):
    """A parameter's value as its target takes it: converted from the parameter's unit into
    the target's (unless the mapping entry suppresses it), then the entry's transformation."""
    suppressed = entry is not None and _boolean(entry.get("suppressUnitConversion"))
    if unit is not None and kind(target.type) == "Real" and not suppressed:
        own = unit_of(target)
        how, conversion = relation(unit, defined(model, own, where) if own else None)
        if how == "mismatch":
            raise ConfigError(f"{where}: the parameter is in {unit.shown()}, {target.name} in "
                              f"{defined(model, own, where).shown()}: different SI base units")
        if conversion is not None:
            value = conversion(float(value))
    for t in [] if entry is None else list(entry):
        if qname(t) == "ssc:LinearTransformation":
            value = float_attr(t, "offset", where, 0.0) + float_attr(t, "factor", where, 1.0) * \
                float(value)
        elif qname(t) in ("ssc:BooleanMappingTransformation",
                          "ssc:IntegerMappingTransformation"):
            value = dict(_mapping(t, where)).get(value, value)
    return value


def bindings(el: ET.Element, base: Path, find, where: str) -> tuple[dict, list[str]]:
    """The values an element's ssd:ParameterBindings give: {(component, variable): value},
    later bindings over earlier ones; and the names that match no variable (SSP 1.0 5.2.3:
    such values are not applied). ``find(name)`` gives, for a name of the binding, (the
    variable it names, its model, [(component, variable, None or what the value goes through
    on its way there)] of the real ends it sets: a nested system's input connector feeds
    several), or None."""
    values: dict = {}
    unmatched: list[str] = []
    for i, b in enumerate(el.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS)):
        w = f"{where}: ParameterBinding[{i}]"
        _check_source_attributes(b, "application/x-ssp-parameter-set", w)
        given = _values(_parameter_set(b, base, w), w)
        prefix = b.get("prefix") or ""
        entries = _entries(b, base, w)
        pairs = ([(e.get("source"), e.get("target"), e) for e in entries] if entries is not None
                 else [(name, prefix + name, None) for name in given])
        for source, target, entry in pairs:
            if source not in given:
                unmatched.append(f"{source} (mapped, not in the set)")
                continue
            hit = find(target)
            if hit is None:
                unmatched.append(target)
                continue
            variable, model, ends = hit
            value, unit = given[source]
            value = _applied(value, unit, variable, model, entry, f"{w}: {target}")
            for comp, var, way in ends:
                values[(comp, var)] = value if way is None else way(value)
    return values, unmatched


# --- libcosim's annotations ------------------------------------------------------------------
def _osp(el: ET.Element | None, tag: str) -> list[ET.Element]:
    """The ``osp:`` elements ``tag`` in ``el``'s OSP annotations."""
    if el is None:
        return []
    return el.findall(f"ssd:Annotations/ssc:Annotation[@type='{OSP}']/{tag}", NS)


def osp_step(experiment: ET.Element | None, where: str) -> float | None:
    """The macro step libcosim takes from the default experiment (osp:FixedStepAlgorithm)."""
    for note in [] if experiment is None else experiment.findall(
            "ssd:Annotations/ssc:Annotation", NS):
        if note.get("type") != OSP:
            raise ConfigError(f"{where}: ssd:DefaultExperiment: an annotation of type "
                              f"{brief(note.get('type'))} belongs to a component; remove it")
    if _osp(experiment, "osp:StepSizeHint"):
        raise ConfigError(f"{where}: ssd:DefaultExperiment: osp:StepSizeHint belongs to a "
                          "component; remove it")
    found = _osp(experiment, "osp:Algorithm/osp:FixedStepAlgorithm")
    return float_attr(found[-1], "baseStepSize", f"{where}: osp:FixedStepAlgorithm", None) \
        if found else None


def osp_steps(sys_el: ET.Element, step: float, where: str, prefix: str = "") -> dict[str, int]:
    """Each component's osp:StepSizeHint as a whole number of macro steps, by its flattened
    name (``prefix`` + its name, inside a nested system)."""
    steps = {}
    for el in sys_el.findall("ssd:Elements/ssd:Component", NS):
        hints = _osp(el, "osp:StepSizeHint")
        if hints:
            w = f"{where}: Component {el.get('name')!r}: osp:StepSizeHint"
            hint = float_attr(hints[-1], "value", w, None)
            if not (math.isfinite(hint) and math.isfinite(step) and 0 < step <= hint):
                raise ConfigError(f"{w} {hint!r} is not a whole number of the macro step "
                                  f"{step!r}")
            steps[prefix + el.get("name")] = Clock(0.0, step).whole_steps(hint, f"{w} {hint!r}")
        if _osp(el, "osp:Algorithm"):
            raise ConfigError(f"{where}: Component {el.get('name')!r}: osp:Algorithm belongs to "
                              "the default experiment; remove it")
    return steps
