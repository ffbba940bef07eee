"""Units of FMI variables, and whether a connection joins the same ones.

A Real's unit is its own ``unit`` attribute or its declared type's (FMI 2.0 3.6, FMI 3.0
2.4.4). Two units are the same if they have the same name, or if both are defined in their
model's ``UnitDefinitions`` with the same SI base-unit exponents, factor and offset (so ``m``
and ``meter`` connect, ``m`` and ``mm`` do not). Integers, Booleans and Strings have no unit.
"""

from __future__ import annotations

from cosim.fmitypes import kind

_EXPONENTS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def unit_of(variable) -> str | None:
    """The variable's unit name, or None (a variable without a unit, or not a Real)."""
    if kind(variable.type) != "Real":
        return None
    unit = getattr(variable, "unit", None)
    declared = getattr(variable, "declaredType", None)
    if not unit and declared is not None:
        unit = getattr(declared, "unit", None)
    return unit or None


def _base(model, name: str) -> tuple | None:
    """(exponents, factor, offset) of a unit the model defines, or None."""
    for unit in getattr(model, "unitDefinitions", None) or []:
        if unit.name == name:
            b = unit.baseUnit
            if b is None:
                return (0,) * len(_EXPONENTS), 1.0, 0.0
            exps = tuple(int(getattr(b, e, 0) or 0) for e in _EXPONENTS)
            return exps, float(b.factor or 1.0), float(b.offset or 0.0)
    return None


def same_unit(a: str, model_a, b: str, model_b) -> bool:
    """Whether unit ``a`` of ``model_a`` is unit ``b`` of ``model_b`` (module docstring)."""
    if a == b:
        return True
    base_a, base_b = _base(model_a, a), _base(model_b, b)
    return base_a is not None and base_a == base_b


def recorded_units(scenario) -> dict[str, str]:
    """{'instance.variable': unit} of the scenario's recorded variables that have a unit: a
    run keeps them in its summary, so a plot of its results can label its axes."""
    out = {}
    for comp, var in scenario.record:
        model = scenario.system.components[comp].model
        variable = next((v for v in model.modelVariables if v.name == var), None)
        unit = unit_of(variable) if variable is not None else None
        if unit:
            out[f"{comp}.{var}"] = unit
    return out
