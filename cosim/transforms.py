"""What a connection does to a value on its way: unit conversion, then SSP's transformations.

A connection carries a ``Transform`` (from YAML ``factor``/``offset``/``convert``, or from an
SSD's ``ssc:LinearTransformation``, ``ssc:BooleanMappingTransformation``,
``ssc:IntegerMappingTransformation``, ``suppressUnitConversion`` and its connectors' own
units). The value of the output goes, in SSP 1.0's order (4.5.2.1, 5.3.4):

1. from the output's unit into its connector's unit (an SSD connector may declare one);
2. into the input connector's unit (``cosim.units``), unless the conversion is suppressed;
3. through ``factor * value + offset`` (Reals) or the mapping table (Booleans, Integers:
   a value not in the table passes unchanged);
4. from the input connector's unit into the input's own.

A connection to or from a subsystem's connector (``cosim.subsystem``, an SSD's nested
``ssd:System``) is checked as written, between the connector (in the unit the subsystem
declares) and the other end; flattened, the real connection keeps the ``Route`` of the
connections it passes, and the value takes each one's steps in turn.

A connection whose steps are all identities has no function at all, so it costs the time
loop nothing (``cosim.wiring``).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass

from cosim.errors import ConfigError, Note, SystemWarning
from cosim.fmitypes import kind
from cosim.specs import end_name
from cosim.units import Unit, defined, relation, unit_of


class UnitNote(Note):
    """A conversion the master applies (one line each, for the user)."""


@dataclass(frozen=True)
class Transform:
    factor: float = 1.0
    offset: float = 0.0
    convert: bool = True  # False: SSP suppressUnitConversion, YAML convert: false
    mapping: tuple[tuple, ...] = ()  # (source, target) pairs, Boolean or Integer
    start_unit: Unit | None = None  # the output connector's own unit (an SSD's)
    end_unit: Unit | None = None  # the input connector's own unit

    @property
    def linear(self) -> bool:
        return (self.factor, self.offset) != (1.0, 0.0)

    def text(self) -> str:
        """' (factor 0.5, offset 1)' for messages and listings; '' for none."""
        parts = [f"factor {self.factor!r}"] if self.factor != 1.0 else []
        parts += [f"offset {self.offset!r}"] if self.offset != 0.0 else []
        parts += ["no unit conversion"] if not self.convert else []
        parts += [f"mapping {dict(self.mapping)}"] if self.mapping else []
        return f" ({', '.join(parts)})" if parts else ""


IDENTITY = Transform()


@dataclass(frozen=True, eq=False)
class Hop:
    """One connection as written (between slot-level instances, or inside a subsystem) that a
    flattened connection's value passes, with its ends as (variable, the model that defines
    its unit): a subsystem's connector is an end with the unit the subsystem declares."""

    link: object  # cosim.specs.Connection, with its own Transform
    src: tuple
    dst: tuple


@dataclass(frozen=True)
class Route:
    """A flattened connection's way through subsystems' connectors (``cosim.subsystem``):
    the value takes each hop's steps in turn, as SSP 1.0 5.3.4 orders them per connection."""

    hops: tuple[Hop, ...]

    def text(self) -> str:
        return "".join(transform_of(h.link).text() for h in self.hops)


def transform_of(conn) -> Transform | Route:
    return getattr(conn, "transform", None) or IDENTITY


def route(hops: tuple[Hop, ...]) -> Transform | Route | None:
    """What a flattened connection carries: one hop's own transformation (its ends are real
    components' variables), else the route of its hops."""
    if len(hops) == 1:
        return hops[0].link.transform
    return Route(tuple(hops))


def _end_unit(end: tuple, where: str) -> Unit | None:
    variable, model = end
    name = unit_of(variable)
    return None if name is None else defined(model, name, where)


def _port(fmu: Unit | None, connector: Unit | None, end: str, where: str):
    """The conversion between an end's own unit and its connector's (None if none)."""
    if connector is None or fmu is None:
        return None
    how, conversion = relation(fmu, connector)
    if how == "mismatch":
        raise ConfigError(f"{where}: the connector of {end} is in {connector.shown()}, but "
                          f"{end} itself in {fmu.shown()}: different SI base units")
    return conversion


def _plan(conn, src_end: tuple, dst_end: tuple,
          where: str) -> tuple[list[Callable], str | None, str | None]:
    """(the steps a value takes, a flag for the warning lines, a note), or bad input."""
    t = transform_of(conn)
    src = src_end[0]
    a, b = end_name(conn.src, conn.src_var), end_name(conn.dst, conn.dst_var)
    real = kind(src.type) == "Real"
    if t.linear and not real:
        raise ConfigError(f"{where}: a factor or offset applies to Reals only (SSP 1.0 4.5.2.1); "
                          f"{a} is {src.type}")
    if t.mapping and kind(src.type) not in ("Boolean", "Integer"):
        raise ConfigError(f"{where}: a mapping transformation applies to Booleans and Integers; "
                          f"{a} is {src.type}")
    if not real:
        return ([_mapper(t.mapping)] if t.mapping else []), None, None
    u_src, u_dst = _end_unit(src_end, where), _end_unit(dst_end, where)
    first = _port(u_src, t.start_unit, a, where)
    last = _port(u_dst, t.end_unit, b, where)
    start, end = t.start_unit or u_src, t.end_unit or u_dst
    how, conversion = relation(start, end)
    flag = note = None
    if how == "mismatch" and t.convert:
        raise ConfigError(f"{where}: unit mismatch, {a} is in {start.shown()} and {b} in "
                          f"{end.shown()}: different SI base units, which no conversion joins; "
                          "connect variables of one quantity")
    if not t.convert and how not in ("same", "unchecked"):
        if not t.linear:
            raise ConfigError(f"{where}: unit mismatch, {a} is in {start.shown()} and {b} in "
                              f"{end.shown()}, and unit conversion is suppressed "
                              "(suppressUnitConversion or convert: false); allow it, or give "
                              "the factor and offset that join them")
        note = (f"{where}: unit conversion suppressed; {start.name} -> {end.name} by the "
                f"connection's own factor {t.factor!r} and offset {t.offset!r}")
        conversion = None
    elif how == "convert":
        note = f"{where}: converts {conversion.text()}"
    elif how in ("unchecked", "unknown"):
        flag = how
    steps = [f for f in (first, conversion) if f is not None]
    if t.linear:
        factor, offset = t.factor, t.offset
        steps.append(lambda x: offset + factor * x)  # as libcosim's linear_transformation
    if last is not None:
        steps.append(last)
    return steps, flag, note


def _mapper(mapping: tuple[tuple, ...]) -> Callable:
    table = dict(mapping)
    return lambda x: table.get(x, x)


def check(conn, src_end: tuple, dst_end: tuple, where: str) -> tuple[str | None, str | None]:
    """Checks a connection's units and transformation, its ends given as (variable, the model
    that defines its unit); bad input raises. Returns (flag, note): the flag 'unchecked' (an
    end without a unit) or 'unknown' (a unit without BaseUnit joined to another name), for one
    warning line each (``warn``), and the line that says what it converts, if it does."""
    _, flag, note = _plan(conn, src_end, dst_end, where)
    return flag, note


def report(system, flagged: list[tuple[object, str]], notes: list[str], where=None) -> None:
    """The notes of what connections convert, one line each, and the warning lines of those
    whose units cannot be checked (``warn``)."""
    for note in notes:
        system.notes.append(note)
        warnings.warn(note, UnitNote, stacklevel=3)
    warn(system, flagged, where)


def warn(system, flagged: list[tuple[object, str]], where=None) -> None:
    """One warning line (naming ``where``, by default the system's file) for the connections
    without a unit, one for those whose units say nothing of their dimension."""
    for flag, what in (("unchecked", "join a Real that declares no unit, so their units are "
                        "not checked"),
                       ("unknown", "join units of different names whose dimension is not "
                        "defined (no BaseUnit), connected as they are")):
        hits = [c for c, f in flagged if f == flag]
        if hits:
            shown = ", ".join(f"'{c}'" for c in hits[:3]) + (" ..." if len(hits) > 3 else "")
            system.warnings.append(f"{where or system.path}: {len(hits)} connection(s) {what}: "
                                   f"{shown}")
            warnings.warn(system.warnings[-1], SystemWarning, stacklevel=3)


def along(hops, where: str) -> Callable | None:
    """What a value goes through on the hops, in turn; None where it passes unchanged."""
    steps = [f for h in hops for f in _plan(h.link, h.src, h.dst, where)[0]]
    if not steps:
        return None
    if len(steps) == 1:
        return steps[0]

    def chained(x):
        for step in steps:
            x = step(x)
        return x

    return chained


def function(system, conn) -> Callable | None:
    """What the (flattened) connection does to a value, or None where it passes it
    unchanged."""
    where = str(system.path)
    if isinstance(conn.transform, Route):
        return along(conn.transform.hops, where)
    a, b = system.components[conn.src], system.components[conn.dst]
    hop = Hop(conn, (a.variable(conn.src_var, where), a.model),
              (b.variable(conn.dst_var, where), b.model))
    return along((hop,), where)


OPTION_KEYS = ("factor", "offset", "convert", "delay")


def entry(item, where: str) -> tuple[object, Transform | None, int]:
    """A YAML connection entry as (its text, its transformation or None, its delay in steps):
    'a.y -> b.u', or {'a.y -> b.u': {factor: F, offset: O, convert: false, delay: 1}}."""
    if isinstance(item, dict) and len(item) == 1:
        from cosim.errors import brief

        text, options = next(iter(item.items()))
        where = f"{where}: {brief(text)}"
        transform = parse_options(options, where)
        return text, (None if transform == IDENTITY else transform), delay_of(options, where)
    return item, None, 0


def delay_of(options: dict, where: str) -> int:
    """A connection's ``delay``: 0, or 1 (its reader gets the value of the previous step,
    ``cosim.cycles``)."""
    from cosim.errors import brief

    delay = options.get("delay", 0)
    if isinstance(delay, bool) or delay not in (0, 1):
        raise ConfigError(f"{where}: delay must be 0 or 1 (1: the reader gets the value of the "
                          f"previous step), got {brief(delay)}")
    return int(delay)


def parse_options(options, where: str) -> Transform:
    """A YAML connection's ``{factor: F, offset: O, convert: false}`` (and ``delay``, read by
    ``delay_of``): finite numbers, and ``convert`` true or false."""
    import math

    from cosim.errors import brief

    if not isinstance(options, dict):
        raise ConfigError(f"{where}: must map to {{factor: F, offset: O, convert: false, "
                          f"delay: 1}}, got {brief(options)}")
    for key in options:
        if key not in OPTION_KEYS:
            raise ConfigError(f"{where}: unknown key {brief(key)}; valid: "
                              + ", ".join(OPTION_KEYS))
    numbers = {}
    for key, default in (("factor", 1.0), ("offset", 0.0)):
        value = options.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(
                value):
            raise ConfigError(f"{where}: {key} must be a finite number, got {brief(value)}")
        numbers[key] = float(value)
    convert = options.get("convert", True)
    if not isinstance(convert, bool):
        raise ConfigError(f"{where}: convert must be true or false, got {brief(convert)}")
    return Transform(numbers["factor"], numbers["offset"], convert)
