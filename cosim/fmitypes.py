"""FMI 2.0 and 3.0 variable types, as the master compares and converts them."""

from __future__ import annotations

# The kind of value a type holds (how a number from a file is converted and checked).
KIND = {"Real": "Real", "Float64": "Real", "Float32": "Real",
        "Integer": "Integer", "Enumeration": "Integer", "Int8": "Integer", "UInt8": "Integer",
        "Int16": "Integer", "UInt16": "Integer", "Int32": "Integer", "UInt32": "Integer",
        "Int64": "Integer", "UInt64": "Integer",
        "Boolean": "Boolean", "String": "String"}
# The value on the wire: an FMI 2 Real is an FMI 3 Float64, an FMI 2 Integer an Int32.
WIRE = {"Real": "Float64", "Integer": "Int32", "Enumeration": "Int32"}
INT_RANGE = {"Integer": (-2**31, 2**31 - 1), "Enumeration": (-2**31, 2**31 - 1),
             **{f"Int{b}": (-2**(b - 1), 2**(b - 1) - 1) for b in (8, 16, 32, 64)},
             **{f"UInt{b}": (0, 2**b - 1) for b in (8, 16, 32, 64)}}


def kind(fmi_type: str) -> str | None:
    return KIND.get(fmi_type)


def wire(fmi_type: str) -> str:
    return WIRE.get(fmi_type, fmi_type)


def connectable(src: str, dst: str) -> bool:
    """An output of type ``src`` may feed an input of type ``dst`` (FMI 2 or 3)."""
    return wire(src) == wire(dst)


def unsupported(variable) -> str | None:
    """Why the master cannot exchange this variable (an FMI 3 array, a Binary or Clock), or
    None. Such variables are left out of the default recording and refused by name."""
    if getattr(variable, "dimensions", None):
        return "an array (FMI 3.0 dimensions)"
    if kind(variable.type) is None:
        return f"a {variable.type} variable"
    return None
