"""A component's ``variables:`` map: the slot's names for a foreign box's own variables.

``carrier: {fmu: Integrator.fmu, variables: {v_x: In1, x: Out1, x0: Integrator.k}}`` renames,
in the component's model description as the master keeps it, ``In1`` to ``v_x`` and so on. The
FMU is called by value reference, never by name, so after this one renaming at load every
connection, contract check, scenario value, event, record, results column and live control
names the slot's variable, and the time loop pays nothing. The FMU's own names stay known
(``ComponentSpec.variables``) for messages and for exports, which must name the FMU's own
variables.
"""

from __future__ import annotations

import re

from attrs import evolve

from cosim.errors import ConfigError, brief, suggest

SLOT_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,63}")
# An FMU's own variable a slot's name may hide: nothing anyone sets, reads or connects.
_HIDEABLE = {"local", "independent", "calculatedParameter"}


def check_map(mapping, where: str) -> dict[str, str]:
    """The map as data: slot names (identifiers) to own names (text), one-to-one."""
    if not isinstance(mapping, dict) or not all(isinstance(k, str) and isinstance(v, str)
                                                for k, v in mapping.items()):
        raise ConfigError(f"{where}: must map the slot's variable names to the component's "
                          "own, like {v_x: In1, x: Out1}")
    seen: dict[str, str] = {}
    for slot_name, own in mapping.items():
        if not SLOT_NAME.fullmatch(slot_name):
            raise ConfigError(f"{where}: {brief(slot_name)} must be a variable name of the "
                              "slot: letters, digits and '_', not starting with a digit")
        if own in seen:
            raise ConfigError(f"{where}: {seen[own]} and {slot_name} both map {brief(own)}; "
                              "each own variable takes one slot name")
        seen[own] = slot_name
    return dict(mapping)


def apply_map(model, mapping: dict[str, str], where: str, label: str):
    """``model`` with each mapped variable renamed (a copy; ``model`` is unchanged)."""
    if not mapping:
        return model
    by_name = {v.name: v for v in model.modelVariables}
    for slot_name, own in mapping.items():
        if own not in by_name:
            raise ConfigError(f"{where}.{slot_name}: {label} has no variable {brief(own)}"
                              + suggest(own, by_name, "variables"))
    renamed = {own: slot_name for slot_name, own in mapping.items()}
    variables = []
    for v in model.modelVariables:
        if v.name in renamed:
            variables.append(evolve(v, name=renamed[v.name]))
        elif v.name in mapping:  # an own variable of a slot name that maps another one
            if v.causality not in _HIDEABLE:
                raise ConfigError(
                    f"{where}.{v.name}: {label} has its own {v.causality} {v.name}, which "
                    f"this slot name would hide; give it a name too (like {v.name}_own: "
                    f"{v.name})")
        else:
            variables.append(v)
    return evolve(model, modelVariables=variables)
