"""A loaded system checked before anything runs: each connection (its ends, causality, type
and units), each parameter, seed and the order; and a value set before or during the run."""

from __future__ import annotations

from cosim.errors import ConfigError, article, brief, suggest
from cosim.fmitypes import connectable
from cosim.specs import ComponentSpec, Connection, SystemSpec, component, end_name
from cosim.values import coerce


def validate_system(system: SystemSpec) -> None:
    """Every connection of a flat system: both ends exist, output to input, same type and
    unit; parameters, seeds and the order name what exists."""
    from cosim.transforms import report

    notes: list[str] = []
    flagged = check_links(str(system.path), system.members, system.links, notes,
                          system.unchecked)
    report(system, flagged, notes)
    check_values(system)


def check_links(where: str, instances: dict, links: list[Connection], notes: list[str],
                unchecked: list[str] | None = None) -> list[tuple[Connection, str]]:
    """Each connection between ``instances`` (name -> a component, subsystem or a subsystem's
    own connectors, ''): both ends exist, output to input, a connectable type, units one
    conversion joins (each conversion a line in ``notes``), an input fed once. Returns
    (connection, 'unchecked' or 'unknown') for those whose units cannot be checked
    (``cosim.transforms.warn``)."""
    fed: dict[tuple[str, str], object] = {}
    flagged: list[tuple[Connection, str]] = []
    for conn in links:
        w = f"{where}: connection '{conn}'"
        src_end, dst_end = end_name(conn.src, conn.src_var), end_name(conn.dst, conn.dst_var)
        if (conn.dst, conn.dst_var) in fed:
            raise ConfigError(f"{w}: {dst_end} is already fed by "
                              f"'{fed[(conn.dst, conn.dst_var)]}'; an input takes one source")
        fed[(conn.dst, conn.dst_var)] = conn
        a_inst, b_inst = _member(instances, conn.src, w), _member(instances, conn.dst, w)
        hidden = [n for n, m in ((conn.src, a_inst), (conn.dst, b_inst))
                  if not getattr(m, "imported", True)]
        if hidden:
            if unchecked is not None:
                unchecked.append(f"connection '{conn}' ({hidden[0]} not imported)")
            continue
        src, dst = a_inst.variable(conn.src_var, w), b_inst.variable(conn.dst_var, w)
        if src.causality != "output":
            raise ConfigError(f"{w}: {src_end} is {article(src.causality)}, not an "
                              "output; connections run from an output to an input")
        if dst.causality != "input":
            raise ConfigError(f"{w}: {dst_end} is {article(dst.causality)}, not an "
                              "input; connections run from an output to an input")
        a, b = a_inst.fmi_of(conn.src_var), b_inst.fmi_of(conn.dst_var)
        if not connectable(src.type, dst.type, a, b):
            note = ("an FMI 3 Enumeration holds 64 bits, an FMI 2 one 32" if "Enumeration" in
                    (src.type, dst.type) and a != b else "an FMI 2 Real connects to an FMI 3 "
                    "Float64, an Integer to an Int32")
            raise ConfigError(f"{w}: type mismatch, {src.type} -> {dst.type} ({note})")
        flag = _check_units(conn, (src, a_inst.model), (dst, b_inst.model), w, notes)
        if flag:
            flagged.append((conn, flag))
    return flagged


def _member(instances: dict, name: str, where: str):
    if name not in instances:
        raise ConfigError(f"{where}: unknown component {brief(name)}"
                          + suggest(name, [n for n in instances if n], "components"))
    return instances[name]


def check_values(system: SystemSpec) -> None:
    """Parameters, seeds and the order name what exists (and the values fit)."""
    where = str(system.path)
    for c in system.components.values():
        if not c.imported:
            system.unchecked += [f"components.{c.name}.parameters.{var}" for var in c.parameters]
            continue
        for var, value in c.parameters.items():
            check_settable(c, var, value, f"{where}: components.{c.name}.parameters", initial=True)
    for comp, var in system.seeds:
        c = component(system, comp, f"{where}: seeds")
        if not c.imported:
            system.unchecked.append(f"seeds: {comp}.{var}")
            continue
        check_settable(c, var, 0, f"{where}: seeds", initial=True)
    if system.order:
        for name in system.order:
            component(system, name, f"{where}: order")
    _check_once_per_process(system)


def _check_once_per_process(system: SystemSpec) -> None:
    """Two instances of an FMU that declares canBeInstantiatedOnlyOncePerProcess cannot run."""
    seen: dict[str, str] = {}
    for c in system.components.values():
        cs = getattr(c.model, "coSimulation", None)
        if not getattr(cs, "canBeInstantiatedOnlyOncePerProcess", False):
            continue
        box = c.kind.reference(c)
        if box in seen:
            raise ConfigError(f"{system.path}: components {seen[box]} and {c.name} are both "
                              f"{c.label}, which can be instantiated only once per process "
                              "(its modelDescription says so); give each its own FMU")
        seen[box] = c.name


def _check_units(conn: Connection, src_end: tuple, dst_end: tuple, w: str,
                 notes: list[str]) -> str | None:
    """Refuses units no conversion joins and a transformation of the wrong type
    (``cosim.transforms``); a conversion goes into ``notes``. Returns 'unchecked' or 'unknown'
    for a connection whose units the master cannot check. Each end is (variable, the model
    that defines its units)."""
    from cosim.transforms import check

    flag, note = check(conn, src_end, dst_end, w)
    if note:
        notes.append(note)
    return flag


def check_settable(c: ComponentSpec, var: str, value, where: str, initial: bool) -> None:
    """A value may go to a parameter or input; mid-run only to tunable ones and inputs."""
    v = c.variable(var, where)
    if v.causality not in ("parameter", "input"):
        raise ConfigError(f"{where}: {c.name}.{var} is {article(v.causality)}; only parameters and "
                          "inputs can be set")
    if not initial and v.causality == "parameter" and v.variability != "tunable":
        raise ConfigError(f"{where}: {c.name}.{var} is a {v.variability} parameter; it can only "
                          "be set before the run (put it under parameters)")
    coerce(v, value, f"{where}: {c.name}.{var}", c.fmi)
