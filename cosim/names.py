"""What a name of the user's means in a system: 'instance.variable' to the real ends it stands for.

A name is either a real component's variable ('sensor.R', 'pid.ctrl.y': component ``pid.ctrl``
of subsystem ``pid``) or a subsystem's connector ('pid.v_x'), which stands for its inner end
(an output connector for the one inner output it carries, an input connector for every inner
input it feeds), or an absent optional output of a slot, which holds its slot's default.
Everything is resolved once, when a system or scenario is loaded (``cosim.assembly``): the time
loop sees only real components and variables.
"""

from __future__ import annotations

from cosim.connections import split_ref
from cosim.errors import ConfigError, brief, suggest
from cosim.specs import slot_of
from cosim.units import unit_of


def locate(system, ref: str, where: str) -> tuple[str, str]:
    """('instance', 'variable') of 'instance.variable': the instance is the longest leading run
    of names that is a component or a subsystem, so 'pid.ctrl.y' is pid.ctrl's y and
    'carrier.PI.k' carrier's 'PI.k' (an FMU's own dotted name)."""
    text = str(ref).strip()
    parts = text.split(".")
    for i in range(len(parts) - 1, 0, -1):
        inst = ".".join(parts[:i])
        if inst in system.components or inst in system.subsystems:
            return inst, ".".join(parts[i:])
    return split_ref(text, where)


def instance(system, name: str, where: str):
    """The component or subsystem of that (flattened) name."""
    found = system.components.get(name) or system.subsystems.get(name)
    if found is None:
        known = [*system.members, *system.components]
        raise ConfigError(f"{where}: unknown component {brief(name)}"
                          + suggest(name, dict.fromkeys(known), "components"))
    return found


def ends(system, inst: str, var: str, where: str) -> list[tuple[str, str]]:
    """The real (component, variable) pairs that ``inst.var`` stands for (checked)."""
    found = instance(system, inst, where)
    found.variable(var, where)
    return list(system.aliases.get((inst, var), [(inst, var)]))


def source_of(system, inst: str, var: str) -> tuple[str, str] | None:
    """The real (component, variable) whose value ``inst.var`` shows; None for a default."""
    if (inst, var) in system.defaults:
        return None
    return system.aliases.get((inst, var), [(inst, var)])[0]


def variable_of(system, inst: str, var: str, where: str):
    """The model variable ``inst.var`` names: a component's, a connector's, or, for an absent
    optional output, one made from its slot's requirement."""
    if (inst, var) in system.defaults:
        return default_variable(system, inst, var)
    return instance(system, inst, where).variable(var, where)


def default_variable(system, inst: str, var: str):
    from fmpy.model_description import ModelVariable

    from cosim.contracts import requirement

    req = requirement(system.contracts[slot_of(system, system.members[inst])], var)
    v = ModelVariable(name=var, type=req.type, causality="output", variability="constant",
                      description=f"absent: the slot's default ({req.description})"
                      if req.description else "absent: the slot's default")
    v.unit, v.min, v.max, v.start = req.unit, None, None, system.defaults[(inst, var)]
    return v


def default_record(system) -> list[tuple[str, str]]:
    """Every output the master exchanges, in system order: each component's, and after a
    subsystem's components its output connectors (so both 'pid.ctrl.y' and 'pid.v_x')."""
    from cosim.fmitypes import unsupported

    out: list[tuple[str, str]] = []

    def visit(name: str) -> None:
        sub = system.subsystems.get(name)
        if sub is None:
            c = system.components[name]
            if c.imported:  # a class not imported has no known outputs
                out.extend((name, v.name) for v in c.model.modelVariables
                           if v.causality == "output" and not unsupported(v))
            return
        for member in sub.members:
            visit(member)
        out.extend((name, c) for c, conn in sub.connectors.items()
                   if conn.causality == "output")

    for name in system.members:
        visit(name)
    return out


def unimported(system, inst: str) -> bool:
    """Whether ``inst`` is a python: component (or holds one) that was not imported, so that
    its variables are unknown (``import_python=False``)."""
    found = system.components.get(inst) or system.subsystems.get(inst)
    return found is not None and not found.imported


def recorded(system, refs, where: str, portable=None) -> list[tuple[str, str]]:
    """What to record, by the names the user gives (a connector, an absent optional output's
    default too): every output the master exchanges, or the listed variables; ``portable``
    (``cosim.scenario.Portable``) may drop a name a swapped system does not have."""
    if refs is None:
        return default_record(system)
    record = []
    for ref in refs:
        inst, var = locate(system, ref, where)
        if (inst, var) not in system.defaults and not unimported(system, inst):
            try:
                variable_of(system, inst, var, where)
            except ConfigError:
                note = portable.note(inst, var, where) if portable is not None else None
                if note is None:
                    raise
                portable.drop(note)
                continue
        if (inst, var) not in record:
            record.append((inst, var))
    return record


def recorded_units(scenario) -> dict[str, str]:
    """{'instance.variable': unit} of the scenario's recorded variables that have a unit: a
    run keeps them in its summary, so a plot of its results can label its axes."""
    out = {}
    for comp, var in scenario.record:  # a component's, a connector's or a slot default's
        unit = unit_of(variable_of(scenario.system, comp, var, str(scenario.path)))
        if unit:
            out[f"{comp}.{var}"] = unit
    return out
