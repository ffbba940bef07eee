"""Values from YAML or the command line in a variable's FMI type: converted, and checked against
the type's domain and the variable's declared range."""

from __future__ import annotations

import math
import re

from cosim.errors import ConfigError
from cosim.fmitypes import int_range, kind


def declared_bound(v, side: str):
    """The variable's declared min or max (its own, else its declared type's), or None."""
    text = getattr(v, side, None)
    if text is None and getattr(v, "declaredType", None) is not None:
        text = getattr(v.declaredType, side, None)
    try:
        return None if text is None else float(text)
    except ValueError:
        return None


FLOAT32_MAX = 3.4028234663852886e38


def coerce(v, value, where: str, fmi: int = 2):
    """Convert a YAML or command-line value to the variable's FMI type (of FMI version
    ``fmi``), and check it against the type's domain (finite Reals, a Float32's range, each
    integer type's bits, an Enumeration's items) and the declared min and max."""
    try:
        if kind(v.type) == "Real":
            number = float(_numeral(value))
        elif kind(v.type) == "Integer":
            value = _numeral(value)
            if isinstance(value, str):
                value = int(value) if _INTEGER.fullmatch(value) else float(value)
            if isinstance(value, float) and not value.is_integer():
                raise ValueError
            number = int(value)
        elif kind(v.type) == "Boolean":
            return _boolean(value)
        else:
            if not isinstance(value, str | int | float) or isinstance(value, bool):
                raise ValueError
            return str(value)
    except (TypeError, ValueError, OverflowError):
        shown = str(value) if len(str(value)) <= 40 else str(value)[:40] + "..."
        raise ConfigError(f"{where}: {shown!r} is not a valid {v.type}") from None
    if isinstance(number, float) and not math.isfinite(number):
        raise ConfigError(f"{where}: {number!r} is not a finite Real")
    if v.type == "Float32" and abs(number) > FLOAT32_MAX:
        raise ConfigError(f"{where}: {number:g} does not fit an FMI Float32 (at most "
                          f"{FLOAT32_MAX:.8g} in size)")
    lo_int, hi_int = int_range(v.type, fmi)
    if isinstance(number, int) and not lo_int <= number <= hi_int:
        what = {"Integer": "an FMI Integer (32 bits, ",
                "Enumeration": f"an FMI {fmi} Enumeration ("}.get(v.type, f"an FMI {v.type} (")
        raise ConfigError(f"{where}: {number} does not fit {what}{lo_int} to {hi_int})")
    items = _items(v)
    if items and number not in items:
        shown = ", ".join(f"{name}={value}" for value, name in list(items.items())[:8])
        raise ConfigError(f"{where}: {number} is not one of the items of {v.name}'s "
                          f"enumeration ({shown})")
    lo, hi = declared_bound(v, "min"), declared_bound(v, "max")
    if (lo is not None and number < lo) or (hi is not None and number > hi):
        allowed = f"[{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}]"
        raise ConfigError(f"{where}: {number:g} is outside the declared range {allowed} of "
                          f"{v.name}")
    return number


# A number as text: decimal digits, a point, an exponent (not Python's '1_000' or '0x10'),
# or the words a non-finite float is written with (refused next, as not finite).
_NUMERAL = re.compile(r"\s*[-+]?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?\s*"
                      r"|\s*[-+]?(inf|infinity|nan)\s*", re.IGNORECASE)
_INTEGER = re.compile(r"\s*[-+]?\d+\s*")


def _numeral(value):
    """A number, or a text that is only a number; a bool, a list, None... is not one."""
    if isinstance(value, str):
        if not _NUMERAL.fullmatch(value):
            raise ValueError
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError
    return value


def _boolean(value) -> bool:
    """true/false, or 1/0 (as a number or a text): nothing else is a Boolean."""
    if isinstance(value, bool):
        return value
    if isinstance(value, int) and value in (0, 1):
        return bool(value)
    if isinstance(value, str) and value.strip().lower() in ("true", "false", "1", "0"):
        return value.strip().lower() in ("true", "1")
    raise ValueError


def _items(v) -> dict[int, str]:
    """An Enumeration's items, value -> name (empty if it declares none)."""
    if v.type != "Enumeration" or getattr(v, "declaredType", None) is None:
        return {}
    out = {}
    for item in getattr(v.declaredType, "items", None) or []:
        try:
            out[int(item.value)] = item.name
        except (TypeError, ValueError):
            continue
    return out
