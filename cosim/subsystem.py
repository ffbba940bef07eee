"""Subsystems: one slot filled by several components (``pid: {system: FILE.yaml}``).

A subsystem file is YAML data::

    description: a foreign PID behind a foreign comparison block
    inputs: {R: m, R_ref: m}        # connector name -> unit (null: the inner end's own unit)
    outputs: {v_x: m/s}
    components:
      err: {fmu: Feedback.fmu}      # paths relative to this file
      ctrl: {fmu: PID.fmu, parameters: {k: 0.5}}
    connections:
      - R -> err.u1                 # a bare name is a connector of the subsystem itself
      - R_ref -> err.u2
      - err.y -> ctrl.u
      - ctrl.y -> v_x

It is flattened where it is loaded: inner component ``ctrl`` of instance ``pid`` becomes the
component ``pid.ctrl`` (its variables ``pid.ctrl.y`` in results, ``--set`` and events), and
each connector is an alias of the inner ends it joins (``pid.v_x`` names ``pid.ctrl.y``; an
input connector every inner input it feeds), as SSP 1.0's nested ``ssd:System`` defines its
connectors (SSP 1.0, 5.3.3). From outside a subsystem has only its connectors, with the units
the file declares (a foreign FMU often declares none), as the system's contracts define those
names: that is what its slot's contract, the outer connections and their unit checks see, and
its inner connections convert between them and the inner ends' units. An SSP's nested
system is built by the same code (``build``), so a YAML subsystem and its export run alike.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

from attrs import evolve

from cosim.checks import check_links
from cosim.connections import connection_list, split_ref
from cosim.errors import ConfigError, brief, suggest
from cosim.specs import Connection
from cosim.yamlfile import check_keys, check_name, load_yaml

SUBSYSTEM_KEYS = {"description", "inputs", "outputs", "components", "connections"}
MAX_DEPTH = 8  # subsystems inside subsystems ... this deep at most


@dataclass
class Connector:
    name: str
    causality: str  # "input" or "output", as seen from outside
    unit: str | None  # as declared (None: the inner end's)
    ends: tuple[tuple[str, str], ...] = ()  # the real (component, variable) ends
    # each real end -> the connections a value passes between it and the connector, in flow
    # order (cosim.transforms.Hop): what a flattened connection through it converts
    hops: dict = field(default_factory=dict)


@dataclass
class Subsystem:
    """A slot-level instance made of components; duck-types a ComponentSpec for contracts,
    connections and messages (``name``, ``label``, ``model``, ``slot``, ``variable``)."""

    name: str  # flattened: 'pid', or 'pid.inner' inside another subsystem
    path: Path  # its file (or the SSP it came from)
    connectors: dict[str, Connector]
    model: object  # its connectors as model variables, and its inner units
    members: dict[str, object]  # flattened name -> ComponentSpec or Subsystem, in file order
    links: list  # its connections as written: local names, '' for its own connectors
    connections: list  # real, flattened: its own and those of the subsystems inside
    fmi: dict[str, int] = field(default_factory=dict)  # connector -> its inner end's FMI
    slot: str | None = None
    description: str = ""
    fmu = None
    python = None
    parameters: dict = field(default_factory=dict)
    unitless: list = field(default_factory=list)  # (inner connection, flag), to warn
    notes: list = field(default_factory=list)  # what its inner connections convert

    @property
    def label(self) -> str:
        return f"system:{self.path.name}"

    @property
    def imported(self) -> bool:
        """False if a member is a python: component not imported (see ComponentSpec)."""
        return all(m.imported for m in self.members.values())

    def local(self, member: str) -> str:
        """A member's name inside this subsystem ('ctrl' of 'pid.ctrl')."""
        return member[len(self.name) + 1:]

    def fmi_of(self, var: str) -> int:
        return self.fmi.get(var, 2)

    def variable(self, var: str, where: str):
        for v in self.model.modelVariables:
            if v.name == var:
                return v
        raise ConfigError(f"{where}: {self.name} ({self.label}) has no connector {brief(var)}"
                          + suggest(var, self.connectors, "connectors")
                          + "; its components' variables are named "
                          f"{self.name}.COMPONENT.VARIABLE")


class _Boundary:
    """The subsystem's own connectors as its inner connections see them: an input connector
    is a source there, an output connector a sink (instance '')."""

    name = ""
    label = "the subsystem's connector"

    def __init__(self, variables: dict, model, fmi: dict[str, int]) -> None:
        self.vars, self.model, self.fmi = variables, model, fmi

    def fmi_of(self, var: str) -> int:
        return self.fmi.get(var, 2)

    def variable(self, var: str, where: str):
        if var not in self.vars:
            raise ConfigError(f"{where}: the subsystem has no connector {brief(var)}"
                              + suggest(var, self.vars, "connectors") + " (declare it under "
                              "inputs or outputs)")
        return self.vars[var]


def _connectors(doc: dict, key: str, where: str) -> dict[str, str | None]:
    value = doc.get(key) or {}
    if not isinstance(value, dict) or not all(u is None or isinstance(u, str)
                                              for u in value.values()):
        raise ConfigError(f"{where}: '{key}' must map connector names to units, like "
                          "{R: m, v_x: m/s} (null for the inner end's own unit)")
    for name in value:
        check_name(name, f"{where}: {key}")
    return {str(k): (v or None) for k, v in value.items()}


def load_subsystem(name: str, path: Path, depth: int, load_entry, units=()) -> Subsystem:
    """A subsystem file, its components loaded with ``load_entry(flattened name, entry,
    file, depth)`` (``cosim.entries.load_entry``) and flattened under ``name``; ``units``
    define the unit names of its connectors (the system's contracts' units), before its
    components' own."""
    if depth > MAX_DEPTH:
        raise ConfigError(f"{path}: subsystems nest more than {MAX_DEPTH} deep")
    doc = load_yaml(path)
    where = str(path)
    check_keys(doc, SUBSYSTEM_KEYS, where)
    inputs, outputs = _connectors(doc, "inputs", where), _connectors(doc, "outputs", where)
    both = sorted(set(inputs) & set(outputs))
    if both:
        raise ConfigError(f"{where}: {both[0]} is both an input and an output connector")
    comps = doc.get("components")
    if not isinstance(comps, dict) or not comps:
        raise ConfigError(f"{where}: 'components' must map instance names to {{fmu: ...}}")
    members = {}
    for local, entry in comps.items():
        check_name(local, f"{where}: components")
        if isinstance(entry, dict) and "slot" in entry:
            raise ConfigError(f"{where}: components.{local}.slot: a subsystem's components fill "
                              "no slot; the subsystem fills its slot as a whole")
        member = load_entry(f"{name}.{local}", entry, path, depth + 1)
        members[member.name] = member
    texts = connection_list(doc, where, "'R -> err.u1', 'ctrl.y -> v_x'")
    links = [parse_link(t, f"{where}: connections[{i}]") for i, t in enumerate(texts)]
    sub = build(name, path, members, inputs, outputs, links, where, units)
    sub.description = str(doc.get("description") or "")
    return sub


def parse_link(text, where: str):
    """A subsystem's connection: 'inner.var' names a component's variable, a bare name one
    of the subsystem's own connectors (instance ''); as a system's, it may map to its
    transformation: {'R -> err.u1': {factor: 0.001}} (``cosim.transforms``)."""
    from cosim.transforms import entry

    text, transform, delay = entry(text, where)
    if not isinstance(text, str) or "->" not in text:
        raise ConfigError(f"{where}: connection {brief(text)} must read 'R -> err.u1' or "
                          "'ctrl.y -> v_x'")
    sides = [s.strip() for s in text.split("->", 1)]
    ends = [split_ref(s, where) if "." in s else ("", s) for s in sides]
    if not all(e[1] for e in ends):
        raise ConfigError(f"{where}: connection {brief(text)} must read 'R -> err.u1'")
    return Connection(*ends[0], *ends[1], transform, delay)


def build(name: str, path: Path, members: dict, inputs: dict, outputs: dict, links: list,
          where: str, units: list = ()) -> Subsystem:
    """The subsystem of ``members`` (flattened names) joined by ``links`` (local names, ''
    for its connectors ``inputs`` and ``outputs``, name -> declared unit): its connectors'
    types and real ends, its outside view, its real connections; every link checked.
    ``units``: definitions of the connectors' unit names (an SSD's ssd:Units), before the
    members' own."""
    local = {m.name[len(name) + 1:]: m for m in members.values()}
    inner = _inner_ends(local, inputs, outputs, links, where)
    outside, boundary, fmi = {}, {}, {}
    for conn_name, (causality, unit) in {**{k: ("input", u) for k, u in inputs.items()},
                                         **{k: ("output", u) for k, u in outputs.items()}}.items():
        (inst, var) = inner[conn_name][0]
        v = local[inst].variable(var, where)
        fmi[conn_name] = local[inst].fmi_of(var)
        own_unit = unit if unit is not None else getattr(v, "unit", None)
        outside[conn_name] = evolve(v, name=conn_name, causality=causality, unit=own_unit)
        flipped = "output" if causality == "input" else "input"
        boundary[conn_name] = evolve(v, name=conn_name, causality=flipped, unit=own_unit)
    units = _units([SimpleNamespace(model=SimpleNamespace(unitDefinitions=list(units))),
                    *local.values()])
    model = SimpleNamespace(modelVariables=list(outside.values()), unitDefinitions=units,
                            fmiVersion="2.0", modelName=path.stem, coSimulation=None)
    edge = _Boundary(boundary, model, fmi)
    declared = {c for c, u in {**inputs, **outputs}.items() if u is not None}
    instances, notes = {**local, "": edge}, []
    # A connector's declared unit is the file's word for a unit-less inner end: not a warning.
    unitless = [(c, f) for c, f in check_links(where, instances, links, notes)
                if not (f == "unchecked" and ((not c.src and c.src_var in declared)
                                              or (not c.dst and c.dst_var in declared)))]
    connectors = {c: Connector(c, "input", u) for c, u in inputs.items()}
    connectors |= {c: Connector(c, "output", u) for c, u in outputs.items()}
    for link in links:
        if not link.src:  # an input connector: its value goes on to every end it feeds
            for end, hops in routes(instances, link.dst, link.dst_var):
                connectors[link.src_var].hops[end] = (hop(instances, link), *hops)
        elif not link.dst:  # an output connector: it shows its one inner output's value
            ((end, hops),) = routes(instances, link.src, link.src_var)
            connectors[link.dst_var].hops[end] = (*hops, hop(instances, link))
    for c in connectors.values():
        c.ends = tuple(c.hops)
    connections = real_connections(instances, links, where)
    for m in members.values():
        connections += getattr(m, "connections", None) or []
    sub = Subsystem(name, path, connectors, model, dict(members), list(links), connections, fmi)
    sub.unitless = unitless + [c for m in members.values() for c in getattr(m, "unitless", [])]
    sub.notes = notes + [n for m in members.values() for n in getattr(m, "notes", [])]
    return sub


def _inner_ends(local: dict, inputs: dict, outputs: dict, links: list,
                where: str) -> dict[str, list[tuple[str, str]]]:
    """Each connector's inner ends as the links name them (local instance, variable)."""
    declared = {**inputs, **outputs}
    found: dict[str, list[tuple[str, str]]] = {c: [] for c in declared}
    for conn in links:
        w = f"{where}: connection '{conn}'"
        if not conn.src and not conn.dst:
            raise ConfigError(f"{w}: joins two connectors; a subsystem passes nothing through "
                              "without a component")
        for inst, var, other, causality in ((conn.src, conn.src_var, (conn.dst, conn.dst_var),
                                             "input"),
                                            (conn.dst, conn.dst_var, (conn.src, conn.src_var),
                                             "output")):
            if inst:
                if inst not in local:
                    raise ConfigError(f"{w}: unknown component {brief(inst)}"
                                      + suggest(inst, local, "components"))
                continue
            if var not in declared:
                raise ConfigError(f"{w}: the subsystem has no connector {brief(var)}"
                                  + suggest(var, declared, "connectors")
                                  + " (declare it under inputs or outputs)")
            if (var in inputs) != (causality == "input"):
                side = "inputs" if var in inputs else "outputs"
                raise ConfigError(f"{w}: {var} is one of the subsystem's {side}; an input "
                                  "connector feeds its components, an output connector is "
                                  "fed by one")
            found[var].append(other)
    for c, fed in found.items():
        if not fed:
            what = "feeds none of its components" if c in inputs else "is fed by none of its " \
                "components"
            raise ConfigError(f"{where}: connector {c} {what}; connect it or leave it out")
        if c in outputs and len(fed) > 1:
            raise ConfigError(f"{where}: output connector {c} is fed twice ({fed[0][0]}."
                              f"{fed[0][1]} and {fed[1][0]}.{fed[1][1]}); it takes one source")
    return found


def hop(instances: dict, link):
    """The link as a value passes it: its ends' variables and the models defining their units
    (a subsystem's connector in the unit the subsystem declares)."""
    from cosim.transforms import Hop

    a, b = instances[link.src], instances[link.dst]
    return Hop(link, (a.variable(link.src_var, ""), a.model),
               (b.variable(link.dst_var, ""), b.model))


def routes(instances: dict, inst: str, var: str) -> list[tuple[tuple[str, str], tuple]]:
    """The real ends of an instance's variable, each with the hops between the variable and
    it: the variable itself, or a subsystem connector's ends."""
    member = instances[inst]
    if isinstance(member, Subsystem):
        c = member.connectors[var]
        return list(c.hops.items())
    return [((member.name, var), ())]


def real_connections(instances: dict, links: list, where: str) -> list:
    """The links between ``instances`` (not those of a subsystem's own connectors) as real
    connections, each keeping the route of the connections it passes
    (``cosim.transforms.route``) and delayed if one of them is (``cosim.cycles``)."""
    from cosim.transforms import route

    out = []
    for link in links:
        if link.src and link.dst:
            ((src, before),) = routes(instances, link.src, link.src_var)
            for dst, after in routes(instances, link.dst, link.dst_var):
                hops = (*before, hop(instances, link), *after)
                out.append(Connection(*src, *dst, route(hops), _delay(hops, where)))
    return out


def _delay(hops: tuple, where: str) -> int:
    """The delay along the hops: one step at most (``cosim.wiring`` keeps one copy)."""
    delayed = [h.link for h in hops if h.link.delay]
    if len(delayed) > 1:
        raise ConfigError(f"{where}: connections {', '.join(repr(str(c)) for c in delayed)} "
                          "each delay one step on one way through a subsystem's connector; "
                          "a value is delayed one step at most: keep one of the delays")
    return len(delayed)


def _units(members) -> list:
    """The members' unit definitions, one per name (the first wins)."""
    seen: dict[str, object] = {}
    for m in members:
        for u in getattr(m.model, "unitDefinitions", None) or []:
            seen.setdefault(u.name, u)
    return list(seen.values())


def walk(instances) -> tuple[dict, dict, dict, list]:
    """(components, subsystems, aliases, inner connections) of slot-level instances, flattened
    in their order: every real component, every subsystem at any depth, each connector's
    real ends."""
    components, subsystems, aliases, inner = {}, {}, {}, []

    def visit(m, top: bool) -> None:
        if not isinstance(m, Subsystem):
            components[m.name] = m
            return
        subsystems[m.name] = m
        for c in m.connectors.values():
            aliases[(m.name, c.name)] = c.ends
        for member in m.members.values():
            visit(member, False)
        if top:
            inner.extend(m.connections)

    for m in instances:
        visit(m, True)
    return components, subsystems, aliases, inner
