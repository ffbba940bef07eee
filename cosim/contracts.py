"""Slot contracts: what a component must expose to fill a box of a system, as data.

A contracts file (YAML, ``safe_load``) names slots and, per slot, the variables a component
in it must have::

    units:                         # optional: unit names with SI base-unit exponents
      m: {m: 1}
    slots:
      carrier:
        description: the mobile platform
        variables:
          v_x: {causality: input, type: Real, unit: m/s}
          x:   {causality: output, type: Real, unit: m}
          PN:  {causality: output, type: Real, unit: "1", min: 0}
          y:   {causality: output, type: Real, unit: m, optional: true, default: 0.0}

A system file names its contracts file (``contracts: FILE``) and each component's slot
(``slot: NAME``; by default the slot of the component's own name, if there is one). A
component fulfils its slot if every variable exists with that causality, a connectable type,
the same unit or one of the same SI exponents (``cosim.units``: ``mm`` for ``m``, which its
connections convert, with a note), and a declared range inside the contract's: an output may
promise no more than the contract allows, an input must accept all of it. A Real without a
unit, or a range left undeclared, is noted, not counted as a gap.

A variable with ``optional: true`` may be absent: an absent optional output gives whatever
reads it its ``default`` (which an optional output must have), an absent optional input is
left unconnected. Every gap of a component is listed at once, each with the slot's type, unit
and description.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from cosim.errors import ConfigError, article, brief
from cosim.fmitypes import KIND, connectable
from cosim.units import defined, relation, unit_of
from cosim.values import declared_bound
from cosim.yamlfile import check_keys, load_yaml

VARIABLE_KEYS = {"causality", "type", "unit", "min", "max", "description", "optional", "default"}
CAUSALITIES = {"input", "output", "parameter"}
_EXPONENTS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass(frozen=True)
class Requirement:
    name: str
    causality: str
    type: str
    unit: str | None = None
    min: float | None = None
    max: float | None = None
    description: str = ""
    optional: bool = False
    default: object = None  # what readers of an absent optional output get

    def text(self) -> str:
        """'Real in m: mean range': its type, unit and description, as gaps show it."""
        unit = f" in {self.unit}" if self.unit else ""
        return f"{self.type}{unit}{f': {self.description}' if self.description else ''}"


@dataclass
class Slot:
    name: str
    description: str
    variables: list[Requirement]
    path: Path
    units: dict = field(default_factory=dict)  # name -> {base unit: exponent}


class UnitModel:
    """The contract's own unit definitions, shaped like an FMPy model's."""

    def __init__(self, units: dict) -> None:
        from types import SimpleNamespace

        self.unitDefinitions = [
            SimpleNamespace(name=n, baseUnit=SimpleNamespace(
                factor=1.0, offset=0.0, **{e: int(exps.get(e, 0)) for e in _EXPONENTS}))
            for n, exps in units.items()]


def unit_definitions(contracts: dict[str, Slot] | None) -> list:
    """The contracts file's unit definitions (shaped as a model's), or none."""
    if not contracts:
        return []
    return UnitModel(next(iter(contracts.values())).units).unitDefinitions


def load_contracts(path: Path) -> dict[str, Slot]:
    """Every slot of a contracts file, checked as data."""
    doc = load_yaml(path)
    check_keys(doc, {"slots", "units", "description"}, str(path))
    units = doc.get("units") or {}
    if not isinstance(units, dict) or not all(
            isinstance(v, dict) and set(v) <= set(_EXPONENTS)
            and all(isinstance(x, int) for x in v.values()) for v in units.values()):
        raise ConfigError(f"{path}: 'units' must map unit names to SI base-unit exponents, "
                          "like {m/s: {m: 1, s: -1}}")
    slots = doc.get("slots")
    if not isinstance(slots, dict) or not slots:
        raise ConfigError(f"{path}: 'slots' must map slot names to {{variables: ...}}")
    return {str(name): _slot(str(name), spec, path, units) for name, spec in slots.items()}


def _slot(name: str, spec, path: Path, units: dict) -> Slot:
    where = f"{path}: slots.{name}"
    if not isinstance(spec, dict) or not isinstance(spec.get("variables"), dict):
        raise ConfigError(f"{where}: needs 'variables', a mapping of names to "
                          "{causality, type, unit}")
    check_keys(spec, {"variables", "description"}, where)
    reqs = []
    for var, req in spec["variables"].items():
        w = f"{where}.variables.{var}"
        if not isinstance(req, dict):
            raise ConfigError(f"{w}: must be {{causality: ..., type: ...}}")
        check_keys(req, VARIABLE_KEYS, w)
        if req.get("causality") not in CAUSALITIES:
            raise ConfigError(f"{w}.causality: must be one of {', '.join(sorted(CAUSALITIES))}")
        if req.get("type") not in KIND:
            raise ConfigError(f"{w}.type: {brief(req.get('type'))} is not an FMI type")
        for key in ("min", "max"):
            value = req.get(key)
            if value is not None and (isinstance(value, bool) or not isinstance(
                    value, int | float) or not math.isfinite(value)):
                raise ConfigError(f"{w}.{key}: must be a finite number")
        unit = req.get("unit")
        if unit is not None and not isinstance(unit, str):
            raise ConfigError(f"{w}.unit: must be a unit name (quote \"1\")")
        optional, default = _optional(req, w)
        reqs.append(Requirement(str(var), req["causality"], req["type"], unit, req.get("min"),
                                req.get("max"), str(req.get("description") or ""), optional,
                                default))
    return Slot(name, str(spec.get("description") or ""), reqs, path, units)


def _optional(req: dict, w: str) -> tuple[bool, object]:
    """(optional, default): an optional output needs a default of its type; an optional input
    or parameter is left alone when absent, so it takes none."""
    optional = req.get("optional", False)
    if not isinstance(optional, bool):
        raise ConfigError(f"{w}.optional: must be true or false")
    if "default" not in req:
        if optional and req["causality"] == "output":
            raise ConfigError(f"{w}: an optional output needs a 'default', the value its readers "
                              "get when a component has no such output")
        return optional, None
    if not optional or req["causality"] != "output":
        raise ConfigError(f"{w}.default: only an optional output has a default (an absent "
                          "optional input is left unconnected); add 'optional: true' or drop it")
    value, k = req["default"], KIND[req["type"]]
    fits = {"Real": isinstance(value, int | float) and not isinstance(value, bool)
            and math.isfinite(value),
            "Integer": isinstance(value, int) and not isinstance(value, bool),
            "Boolean": isinstance(value, bool), "String": isinstance(value, str)}[k]
    if not fits:
        raise ConfigError(f"{w}.default: {brief(value)} is not a {req['type']} value")
    return True, float(value) if k == "Real" else value


def check(spec, slot: Slot) -> tuple[list[str], list[str]]:
    """(gaps, notes) of a component against its slot: one line each, every gap at once, each
    with the slot's type, unit and description. An absent optional variable is no gap."""
    gaps: list[str] = []
    notes: list[str] = []
    variables = {v.name: v for v in spec.model.modelVariables}
    units = UnitModel(slot.units)
    for req in slot.variables:
        v = variables.get(req.name)
        if v is None:
            if not req.optional:
                gaps.append(f"no {req.causality} {req.name} ({req.text()})")
            continue
        found = len(gaps)
        if v.causality != req.causality:
            gaps.append(f"{req.name} is {article(v.causality)}, "
                        f"the slot needs {article(req.causality)}")
        if not connectable(v.type, req.type):
            gaps.append(f"{req.name} is {v.type}, the slot needs {req.type}")
        conversion = None
        if connectable(v.type, req.type) and req.unit is not None:
            conversion = _check_unit(spec, v, req, units, gaps, notes)
        if len(gaps) == found:
            _check_range(req, v, gaps, notes, conversion)
        for i in range(found, len(gaps)):
            gaps[i] += f" ({req.text()})"
    return gaps, notes


def _check_unit(spec, v, req: Requirement, units: UnitModel, gaps: list[str],
                notes: list[str]):
    """The variable's unit against the slot's: the same, or of the same SI exponents, which
    its connections convert (``cosim.transforms``, a note); else a gap. Returns the
    conversion from its unit into the slot's, if there is one."""
    unit = unit_of(v)
    if unit is None:
        notes.append(f"{req.name} declares no unit (the slot's is {req.unit})")
        return None
    own = defined(spec.model, unit, f"{spec.name} ({spec.label}): {req.name}")
    want = defined(units, req.unit, f"the contracts' units: {req.name}")
    how, conversion = relation(own, want)
    if how == "convert":
        notes.append(f"{req.name} is in {unit}, the slot's unit is {req.unit}: its connections "
                     f"convert ({conversion.text()})")
    elif how == "mismatch":
        gaps.append(f"{req.name} is in {own.shown()}, the slot needs {want.shown()}: "
                    "another quantity")
    elif how != "same":
        gaps.append(f"{req.name} is in {unit}, the slot needs {req.unit}")
    return conversion


def absent(spec, slot: Slot) -> list[Requirement]:
    """The slot's optional variables the component does not have."""
    names = {v.name for v in spec.model.modelVariables}
    return [r for r in slot.variables if r.optional and r.name not in names]


def requirement(slot: Slot, name: str) -> Requirement | None:
    return next((r for r in slot.variables if r.name == name), None)


def _check_range(req: Requirement, v, gaps: list[str], notes: list[str],
                 conversion=None) -> None:
    """The declared range against the slot's, in the slot's unit (``conversion``: from the
    variable's)."""
    if req.min is None and req.max is None:
        return
    lo, hi = declared_bound(v, "min"), declared_bound(v, "max")
    if conversion is not None:
        lo, hi = (None if b is None else conversion(b) for b in (lo, hi))
        if conversion.src.factor / conversion.dst.factor < 0:  # a unit of negative factor
            lo, hi = hi, lo
    want = f"[{'-inf' if req.min is None else f'{req.min:g}'}, " \
           f"{'inf' if req.max is None else f'{req.max:g}'}]"
    if req.causality == "output":  # it may promise no more than the slot allows
        if (req.min is not None and lo is None) or (req.max is not None and hi is None):
            notes.append(f"{req.name} declares no range (the slot's is {want})")
        if (req.min is not None and lo is not None and lo < req.min) or (
                req.max is not None and hi is not None and hi > req.max):
            gaps.append(f"{req.name} may range beyond the slot's {want}")
    elif (req.min is not None and lo is not None and lo > req.min) or (
            req.max is not None and hi is not None and hi < req.max):
        gaps.append(f"{req.name} does not accept the slot's whole range {want}")
