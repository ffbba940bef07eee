"""What a live page offers, read from the system's model descriptions: plots and controls."""

from __future__ import annotations

import math

from cosim.fmitypes import kind, unsupported
from cosim.scenario import Scenario
from cosim.units import unit_of
from cosim.values import declared_bound

MAX_DEFAULT_PANELS = 8  # one per unit; beyond this the page shows the values table only


def variable_info(v) -> dict:
    """A variable as the page shows it: type, unit, declared range and description."""
    lo, hi = declared_bound(v, "min"), declared_bound(v, "max")
    return {"type": kind(v.type), "fmi_type": v.type, "unit": unit_of(v),
            "min": lo if lo is None or math.isfinite(lo) else None,
            "max": hi if hi is None or math.isfinite(hi) else None,
            "description": v.description or ""}


def _start_value(v, initial: dict, comp: str):
    if (comp, v.name) in initial:
        return initial[(comp, v.name)]
    text, k = v.start, kind(v.type)
    if text is None:
        return {"Real": 0.0, "Integer": 0, "Boolean": False}.get(k, "")
    if k == "Real":
        return float(text)
    if k == "Integer":
        return int(text)
    if k == "Boolean":
        return str(text).lower() in ("true", "1")
    return str(text)


def settable(scenario: Scenario) -> dict[tuple[str, str], object]:
    """Every variable a change may set mid-run, with its value at the start: each tunable
    parameter, and each input no connection and no input file feeds (those are overwritten
    before every step)."""
    connected = {(c.dst, c.dst_var) for c in scenario.system.connections}
    if scenario.inputs is not None:
        connected |= set(scenario.inputs.signals)
    initial = scenario.initial_values()
    out = {}
    for name, spec in scenario.system.components.items():
        for v in spec.model.modelVariables:
            if unsupported(v) or (name, v.name) in connected:
                continue
            if v.causality == "input" or (v.causality == "parameter"
                                          and v.variability == "tunable"):
                out[(name, v.name)] = _start_value(v, initial, name)
    return out


def controls(scenario: Scenario) -> list[dict]:
    """One control per settable variable, in system order."""
    out = []
    for (comp, var), value in settable(scenario).items():
        v = scenario.system.components[comp].variable(var, "live")
        out.append({"ref": f"{comp}.{var}", "component": comp, "name": var,
                    "causality": v.causality, "value": value, **variable_info(v)})
    return out


def outputs(scenario: Scenario) -> list[dict]:
    """The recorded columns, each with its type, unit and range."""
    from cosim.names import variable_of

    out = []
    for comp, var in scenario.record:  # a connector or a default by the name it was given
        v = variable_of(scenario.system, comp, var, "live")
        out.append({"ref": f"{comp}.{var}", **variable_info(v)})
    return out


def default_panels(scenario: Scenario) -> list[dict]:
    """Plots chosen from the outputs alone: the Real outputs grouped by unit, then the
    discrete ones (Integers, Booleans) as steps; Strings only in the values table."""
    by_unit: dict[str, list[dict]] = {}
    discrete = []
    for col in outputs(scenario):
        if col["type"] == "Real":
            by_unit.setdefault(col["unit"] or "no unit", []).append({"ref": col["ref"]})
        elif col["type"] in ("Integer", "Boolean"):
            discrete.append({"ref": col["ref"]})
    panels = [{"title": unit, "series": series} for unit, series in by_unit.items()]
    if discrete:
        panels.append({"title": "discrete", "series": discrete, "shape": "hv"})
    return panels[:MAX_DEFAULT_PANELS]
