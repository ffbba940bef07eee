"""Text reports of a system: its components, their variables with units and ranges, how
each fulfils its slot's contract (``cosim.contracts``), and where its step order cuts each cycle
of connections (``cosim.cycles``)."""

from __future__ import annotations

from cosim.contracts import check
from cosim.cycles import cut_lines
from cosim.fmitypes import kind
from cosim.specs import SystemSpec, slot_of
from cosim.units import unit_of
from cosim.values import declared_bound


def _number(x: float) -> str:
    return f"{x:g}"


def variable_text(v) -> str:
    """'R [m, 0 to 4.9]': the name with its unit and declared range."""
    unit = unit_of(v)
    lo, hi = declared_bound(v, "min"), declared_bound(v, "max")
    parts = [unit] if unit else []
    if lo is not None or hi is not None:
        parts.append(f"{'-inf' if lo is None else _number(lo)} to "
                     f"{'inf' if hi is None else _number(hi)}")
    if kind(v.type) != "Real":
        parts.insert(0, v.type)
    return f"{v.name} [{', '.join(parts)}]" if parts else v.name


NOT_IMPORTED = ("not imported: its variables are unknown until its module runs; pass "
                "--import to import it (that runs its module's code)")


def component_lines(c, indent: str = "  ") -> list[str]:
    """Its variables by causality, one line each kind; a mapped variable with its own name."""
    if not c.imported:
        return [indent + NOT_IMPORTED]
    own = getattr(c, "variables", None) or {}
    lines = []
    for causality in ("input", "output", "parameter"):
        shown = [variable_text(v) + (f" = {own[v.name]}" if v.name in own else "")
                 for v in c.model.modelVariables if v.causality == causality]
        if shown:
            lines.append(f"{indent}{causality + 's':<11}{', '.join(shown)}")
    return lines


def _how(c) -> str:
    from cosim.subsystem import Subsystem

    if isinstance(c, Subsystem):
        return f"{c.label}, {len(c.members)} components"
    return f"{c.label}, {c.kind.runs_as(c)}"


def _optional_line(c, slot) -> list[str]:
    """The slot's optional variables (an output's default), and which of them are absent
    and what stands in for each."""
    from cosim.contracts import absent

    optional = [f"{r.name}{f' (default {r.default!r})' if r.causality == 'output' else ''}"
                for r in slot.variables if r.optional]
    lines = [f"  optional: {', '.join(optional)}"] if optional else []
    stands = {"output": lambda r: f"its readers get {r.default!r}",
              "input": lambda r: "left unconnected", "parameter": lambda r: "not set"}
    missing = [f"{r.name} ({stands[r.causality](r)})" for r in absent(c, slot)]
    return lines + ([f"  absent: {', '.join(missing)}"] if missing else [])


def _inner_lines(system: SystemSpec, sub, depth: int = 1) -> list[str]:
    from cosim.subsystem import Subsystem

    lines, pad = [], "  " * depth
    for m in sub.members.values():
        lines.append(f"{pad}{m.name} ({_how(m)})")
        lines += component_lines(m, pad + "  ")
        if isinstance(m, Subsystem):
            lines += _inner_lines(system, m, depth + 1)
    return lines


def contract_report(system: SystemSpec) -> tuple[list[str], int]:
    """The lines of ``check-system`` and the number of instances that miss their slot (an
    unfilled slot counts as one)."""
    from cosim.assembly import unfilled, unfilled_reason
    from cosim.subsystem import Subsystem

    lines = [f"{system.path}: {len(system.members)} instances ({len(system.components)} "
             f"components), {len(system.connections)} connections"
             + (f", slots from {next(iter(system.contracts.values())).path}"
                if system.contracts else ", no contracts")]
    failing = 0
    for c in system.members.values():
        slot = slot_of(system, c)
        gaps, notes, optional = [], [], []
        if slot is None:
            verdict = "no slot"
        elif not system.contracts or slot not in system.contracts:
            verdict = f"slot {slot}: no such slot"
            failing += 1
        elif not c.imported:
            verdict, gaps, notes = f"slot {slot}: not checked (not imported)", [], []
            failing += 1
        else:
            gaps, notes = check(c, system.contracts[slot])
            optional = _optional_line(c, system.contracts[slot])
            verdict = (f"slot {slot}: fulfilled" if not gaps else
                       f"slot {slot}: {len(gaps)} gap{'s' if len(gaps) > 1 else ''}")
            failing += bool(gaps)
        lines.append(f"{c.name} ({_how(c)}): {verdict}")
        lines += component_lines(c)
        lines += [f"  gap: {g}" for g in gaps] + optional + [f"  note: {n}" for n in notes]
        if isinstance(c, Subsystem):
            lines += _inner_lines(system, c)
    for slot in unfilled(system):
        lines.append(f"slot {slot}: unfilled: {unfilled_reason(system, slot)}")
        failing += 1
    return lines + cut_lines(system), failing


def _start(v) -> str:
    start = getattr(v, "start", None)
    return "" if start is None else f" = {start}"


def _component_block(c) -> list[str]:
    if not c.imported:
        return ["  " + NOT_IMPORTED]
    lines = []
    for causality in ("input", "output", "parameter", "local", "calculatedParameter"):
        shown = [f"{variable_text(v)}{_start(v)}" for v in c.model.modelVariables
                 if v.causality == causality]
        if shown:
            lines.append(f"  {causality}s:")
            lines += [f"    {text}" for text in shown]
    return lines


def system_lines(system: SystemSpec) -> list[str]:
    lines = []
    for c in system.components.values():
        name = f"; {c.model.modelName}" if c.imported else ""
        lines.append(f"{c.name} ({c.label}, {c.kind.runs_as(c)}{name})")
        lines += _component_block(c)
    lines.append(f"connections ({len(system.connections)}):")
    from cosim.transforms import transform_of

    hidden = {n for n, c in system.components.items() if not c.imported}
    lines += [f"  {conn}{transform_of(conn).text()}{' (delay: 1)' if conn.delay else ''}"
              + (" (not checked: a component is not imported)"
                 if {conn.src, conn.dst} & hidden else "")
              for conn in system.connections]
    return lines + cut_lines(system) + code_lines(system)


def code_lines(system: SystemSpec) -> list[str]:
    """The files whose code runs when the system runs (its FMUs' binaries, its python:
    modules): the only files of a run that can run code."""
    from cosim.subsystem import walk

    files = [c.kind.code(c) for c in walk(system.components.values())[0].values()]
    return [f"code that runs when this runs: {', '.join(dict.fromkeys(files))}"]


def info_lines(target, import_python: bool = False) -> list[str]:
    """``lidar-esc info``: a system, scenario, FMU or SSP, with every variable's causality,
    type, unit, range and start value, and the connections. A ``python:`` component is
    imported only with ``import_python`` (importing runs its module)."""
    from pathlib import Path

    from cosim.scenario import load_scenario, load_ssp_scenario
    from cosim.system import load_system

    path = Path(target)
    if path.suffix.lower() == ".fmu":
        from cosim.single_fmu import load_fmu_scenario

        s = load_fmu_scenario(path)
        return [f"{path}: one FMU, {s.start_time:g} to {s.stop_time:g} s in steps of "
                f"{s.step:g} s (its DefaultExperiment, as fmpy simulate runs it)"] + \
            [line for line in system_lines(s.system) if line != "connections (0):"]
    if path.suffix.lower() in (".ssp", ".ssd"):
        s = load_ssp_scenario(path)
        return [f"{path}: an SSP, {s.stop_time - s.start_time:g} s"] + system_lines(s.system)

    from cosim.yamlfile import load_yaml

    doc = load_yaml(path)
    if "system" in doc:
        s = load_scenario(path, import_python=import_python)
        head = [f"{path}: a scenario on {s.system.path}, {s.start_time:g} to {s.stop_time:g} s "
                f"in steps of {s.step:g} s, seed {s.seed}, {len(s.events)} events, "
                f"{len(s.record)} recorded variables"]
        head += [f"  sets {c}.{v} = {x!r} before the run"
                 for (c, v), x in s.initial_values().items()]
        head += [f"  at t={e.t:g} s sets " + ", ".join(f"{c}.{v} = {x!r}"
                                                     for (c, v), x in e.values.items())
                 for e in s.events]
        return head + system_lines(s.system)
    return [f"{path}: a system"] + system_lines(load_system(path, check_contracts=False,
                                                            import_python=import_python))
