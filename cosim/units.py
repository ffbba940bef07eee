"""Units of FMI variables, and what a connection between two of them does to a value.

A Real's unit is its own ``unit`` attribute or its declared type's (FMI 2.0 3.6, FMI 3.0
2.4.4). A unit is defined in its model's ``UnitDefinitions`` by the exponents of the SI base
units and a factor and offset: value in SI = factor * value + offset (FMI 2.0 2.2.2, FMI 3.0
2.4.3, SSP 1.0 4.4.2). Two units connect:

* by name: a unit of one name is one unit, whatever is known of it;
* with the same SI exponents: through the conversion their factors and offsets give (``m``
  into ``mm`` multiplies by 1000, ``degC`` into ``K`` adds 273.15), as SSP 1.0 5.3.4 asks
  unless a connection suppresses it;
* never with different exponents (``kW`` and ``rpm``): bad input, naming both units, both
  sets of exponents and both factors.

A unit with no ``BaseUnit`` (or one its model does not define) says nothing of its
dimension: it connects to a unit of its own name, and to any other with a warning. A factor
of 0, NaN or infinity is bad input. Integers, Booleans and Strings have no unit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from cosim.errors import ConfigError
from cosim.fmitypes import kind

EXPONENTS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass(frozen=True)
class Unit:
    """A unit as a model or an SSD defines it; ``exponents`` None: no BaseUnit given."""

    name: str
    exponents: tuple[int, ...] | None = None
    factor: float = 1.0
    offset: float = 0.0

    def dimension(self) -> str:
        """'kg m2 s-3' (the exponents), '1' if none, '?' without a BaseUnit."""
        if self.exponents is None:
            return "no BaseUnit"
        parts = [e if x == 1 else f"{e}{x}" for e, x in zip(EXPONENTS, self.exponents,
                                                            strict=True) if x]
        return " ".join(parts) or "1"

    def shown(self) -> str:
        """'mm (m, factor 0.001)': the name, the exponents and the factor (and offset)."""
        if self.exponents is None:
            return f"{self.name} (no BaseUnit)"
        offset = f", offset {self.offset!r}" if self.offset else ""
        return f"{self.name} ({self.dimension()}, factor {self.factor!r}{offset})"


def unit_of(variable) -> str | None:
    """The variable's unit name, or None (a variable without a unit, or not a Real)."""
    if kind(variable.type) != "Real":
        return None
    unit = getattr(variable, "unit", None)
    declared = getattr(variable, "declaredType", None)
    if not unit and declared is not None:
        unit = getattr(declared, "unit", None)
    return unit or None


def _lookup(model, name: str) -> Unit:
    for unit in getattr(model, "unitDefinitions", None) or []:
        if unit.name == name:
            b = unit.baseUnit
            if b is None:
                return Unit(name)
            return Unit(name, tuple(int(getattr(b, e, 0) or 0) for e in EXPONENTS),
                        float(b.factor), float(b.offset))
    return Unit(name)


def defined(model, name: str, where: str) -> Unit:
    """Unit ``name`` as ``model``'s UnitDefinitions define it (no exponents if they do not,
    or give it no BaseUnit); a factor of 0, NaN or infinity is bad input."""
    found = _lookup(model, name)
    check_unit(found, where)
    return found


def definition(unit: Unit):
    """``unit`` shaped as a model's UnitDefinition (what ``defined`` reads): an SSD's units
    as the definitions of a nested system's connectors."""
    from types import SimpleNamespace

    base = None if unit.exponents is None else SimpleNamespace(
        **dict(zip(EXPONENTS, unit.exponents, strict=True)), factor=unit.factor,
        offset=unit.offset)
    return SimpleNamespace(name=unit.name, baseUnit=base)


def check_unit(unit: Unit, where: str) -> None:
    if not (math.isfinite(unit.factor) and unit.factor != 0.0):
        raise ConfigError(f"{where}: unit {unit.name} has factor {unit.factor!r}; a unit's "
                          "factor must be a finite number other than 0 (FMI 2.0 2.2.2)")
    if not math.isfinite(unit.offset):
        raise ConfigError(f"{where}: unit {unit.name} has offset {unit.offset!r}; a unit's "
                          "offset must be finite")


@dataclass(frozen=True)
class Conversion:
    """From unit ``src`` to unit ``dst`` (same exponents): y = (f_s x + o_s - o_d) / f_d."""

    src: Unit
    dst: Unit

    def __call__(self, x: float) -> float:
        return (x * self.src.factor + self.src.offset - self.dst.offset) / self.dst.factor

    def text(self) -> str:
        scale = self.src.factor / self.dst.factor
        shift = (self.src.offset - self.dst.offset) / self.dst.factor
        how = f"x {scale!r}" + (f" {'+' if shift >= 0 else '-'} {abs(shift)!r}" if shift else "")
        return f"{self.src.name} -> {self.dst.name}: {how}"


def relation(src: Unit | None, dst: Unit | None) -> tuple[str, Conversion | None]:
    """How a value in ``src`` reaches ``dst``: ('same', None), ('convert', conversion),
    ('unchecked', None: an end without a unit), ('unknown', None: a unit without BaseUnit
    and another name) or ('mismatch', None: different exponents)."""
    if src is None or dst is None:
        return "unchecked", None
    if src.name == dst.name:
        return "same", None
    if src.exponents is None or dst.exponents is None:
        return "unknown", None
    if src.exponents != dst.exponents:
        return "mismatch", None
    if (src.factor, src.offset) == (dst.factor, dst.offset):
        return "same", None
    return "convert", Conversion(src, dst)
