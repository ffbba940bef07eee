"""From slot-level instances to the flat system the execution runs, once, at load.

A system file (or an SSP) names instances: components, each maybe with a ``variables`` map
(``cosim.varmap``), and subsystems (``cosim.subsystem``), joined by connections between their
slot-level names. ``assemble`` checks them in this order and flattens them:

1. every instance against its slot's contract (``cosim.contracts``): all of a component's gaps
   in one message, each with the slot's type, unit and description, before any connection is
   looked at; and every slot of the contracts is filled;
2. optional slot variables: a connection from an absent optional output becomes its slot's
   default, held by each input it fed (a start value, set before the run); one to an absent
   optional input is left out;
3. the connections between the slot-level names (types, units, each input fed once);
4. the flat system: subsystems replaced by their components (``pid.ctrl``), each connection
   to or from a connector by the real ends it stands for (``cosim.names``), keeping the
   route of connections its value passes (``cosim.transforms.Route``).

The time loop sees only the flat system: nothing is looked up per step.
"""

from __future__ import annotations

import warnings
from pathlib import Path

from cosim.checks import check_links, check_values
from cosim.cycles import listing_warning
from cosim.errors import ConfigError, CycleWarning, brief, suggest
from cosim.specs import Connection, SystemSpec, slot_of
from cosim.transforms import report
from cosim.values import coerce

MAX_SHOWN = 6  # a component's own inputs or outputs named in a gap message
GAPS_MESSAGE = 2000  # characters: every gap of a slot in one line (the loop's pid: 9 of them)


def assemble(path: Path, members: dict, links: list[Connection], seeds: list[tuple[str, str]],
             order: list[str] | None, contracts: dict | None,
             check_contracts: bool = True) -> SystemSpec:
    """The flat, checked system of slot-level ``members`` (name -> component or subsystem)
    joined by ``links``. ``seeds`` are ('instance.variable', where) texts. With
    ``check_contracts`` False a component that misses its slot is kept, and the connections
    that touch it are left out (``check-system`` lists its gaps instead)."""
    from cosim.subsystem import real_connections, walk

    components, subsystems, aliases, inner = walk(members.values())
    system = SystemSpec(path, components, [], [], None, contracts, members=dict(members),
                        subsystems=subsystems, aliases=aliases)
    gapped = check_slots(system, strict=check_contracts)
    links = [c for c in links if c.src not in gapped and c.dst not in gapped]
    links = _optional(system, links)
    notes: list[str] = []
    report(system, check_links(str(path), members, links, notes, system.unchecked), notes)
    for sub in subsystems.values():
        if sub.name in members:  # a top-level one carries those of the subsystems inside it
            report(system, sub.unitless, sub.notes, sub.path)
    system.links = links
    system.connections = [*real_connections(members, links, str(path)), *inner]
    from cosim.names import ends, locate

    for text, where in seeds:
        inst, var = locate(system, text, where)
        hidden = inst in system.members and not system.members[inst].imported
        system.seeds += [(inst, var)] if hidden else ends(system, inst, var, where)
    system.order = _order(system, order)
    _warn_listing_order(system)
    for (comp, var), value in system.held.items():
        v = system.components[comp].variable(var, str(path))
        system.held[(comp, var)] = coerce(v, value, f"{path}: the default for {comp}.{var}",
                                          system.components[comp].fmi)
    check_values(system)
    return system


def _warn_listing_order(system: SystemSpec) -> None:
    """One warning line if a cycle is cut only where its components happen to be listed."""
    line = listing_warning(system)
    if line:
        system.warnings.append(line)
        warnings.warn(line, CycleWarning, stacklevel=3)


def check_slots(system: SystemSpec, strict: bool) -> set[str]:
    """Each instance with a slot against its contract; the instances with gaps. ``strict``:
    the first such instance, or a slot no instance fills, is a ConfigError. Records every
    absent optional output's default (``system.defaults``)."""
    from cosim.contracts import absent, check

    gapped = set()
    for m in system.members.values():
        slot = slot_of(system, m)
        if slot is None:
            continue
        if not system.contracts or slot not in system.contracts:
            raise ConfigError(f"{system.path}: components.{m.name}.slot: no slot {brief(slot)}"
                              + (suggest(slot, system.contracts, "slots")
                                 if system.contracts else " (the system names no contracts)"))
        if not m.imported:
            system.unchecked.append(f"components.{m.name}: slot {slot}")
            continue
        contract = system.contracts[slot]
        for req in absent(m, contract):
            if req.causality == "output":
                system.defaults[(m.name, req.name)] = req.default
        gaps, _ = check(m, contract)
        if not gaps:
            continue
        gapped.add(m.name)
        if strict:
            count = f"{len(gaps)} gap{'s' if len(gaps) > 1 else ''}"
            raise ConfigError(f"{system.path}: components.{m.name} ({m.label}) does not fulfil "
                              f"slot {slot}, {count}: {'; '.join(gaps)}{_hint(m, gaps)}",
                              limit=GAPS_MESSAGE)
    for slot in unfilled(system):
        if strict:
            raise ConfigError(f"{system.path}: slot {slot} of the contracts is unfilled: "
                              f"{unfilled_reason(system, slot)}")
    return gapped


def unfilled(system: SystemSpec) -> list[str]:
    """The contracts' slots no instance of the system fills."""
    if not system.contracts:
        return []
    filled = {slot_of(system, m) for m in system.members.values()}
    return [s for s in system.contracts if s not in filled]


def unfilled_reason(system: SystemSpec, slot: str) -> str:
    """Why a slot is unfilled, and the fix."""
    others = [n for n, m in system.members.items() if slot_of(system, m) is None]
    verb = "fills" if len(others) == 1 else "fill"
    fix = (f"; {', '.join(others)} {verb} no slot: give the one that does 'slot: {slot}', or "
           "make them one subsystem (system: FILE.yaml) in it" if others else
           f"; add a component named {slot} (or one with 'slot: {slot}')")
    return f"no component fills it{fix}"


def _hint(m, gaps: list[str]) -> str:
    """For a box with none of the slot's names: its own, and the two ways to give them."""
    if not any(g.startswith("no ") for g in gaps):
        return ""
    own = {c: [v.name for v in m.model.modelVariables if v.causality == c]
           for c in ("input", "output")}
    shown = "; ".join(f"its {c}s: {', '.join(n[:MAX_SHOWN])}{' ...' if len(n) > MAX_SHOWN else ''}"
                      for c, n in own.items() if n)
    fix = ("map the slot's names onto its own with variables: {SLOT: OWN}, or fill the slot "
           "with a subsystem: system: FILE.yaml")
    return f" ({shown}; {fix})" if shown else f" ({fix})"


def _absent_optional(system: SystemSpec, inst: str, var: str):
    """The slot's requirement if ``inst.var`` is an optional slot variable the box lacks."""
    from cosim.contracts import requirement

    m = system.members.get(inst)
    slot = slot_of(system, m) if m is not None else None
    if slot is None or slot not in (system.contracts or {}):
        return None
    req = requirement(system.contracts[slot], var)
    if req is None or not req.optional or any(v.name == var for v in m.model.modelVariables):
        return None
    return req


def _optional(system: SystemSpec, links: list[Connection]) -> list[Connection]:
    """The links with absent optional ends resolved: from an absent output, its default is
    held by what it fed (``system.held``); to an absent input, the link goes."""
    from cosim.names import ends

    out = []
    for conn in links:
        src = _absent_optional(system, conn.src, conn.src_var)
        dst = _absent_optional(system, conn.dst, conn.dst_var)
        if src is not None and dst is None:
            for end in ends(system, conn.dst, conn.dst_var, f"{system.path}: connection "
                            f"'{conn}'"):
                system.held[end] = src.default
        if src is None and dst is None:
            out.append(conn)
    return out


def _order(system: SystemSpec, order: list[str] | None) -> list[str] | None:
    """An explicit step order with each subsystem's name replaced by its components."""
    if not order:
        return None
    out: list[str] = []

    def add(name: str) -> None:
        sub = system.subsystems.get(name)
        if sub is None:
            out.append(name)
            return
        for member in sub.members:
            add(member)

    for name in order:
        add(name)
    return out
