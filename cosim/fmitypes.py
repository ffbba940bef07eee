"""FMI 2.0 and 3.0 variable types, as the master compares and converts them."""

from __future__ import annotations

# The kind of value a type holds (how a number from a file is converted and checked).
KIND = {"Real": "Real", "Float64": "Real", "Float32": "Real",
        "Integer": "Integer", "Enumeration": "Integer", "Int8": "Integer", "UInt8": "Integer",
        "Int16": "Integer", "UInt16": "Integer", "Int32": "Integer", "UInt32": "Integer",
        "Int64": "Integer", "UInt64": "Integer",
        "Boolean": "Boolean", "String": "String"}
# The value on the wire: an FMI 2 Real is an FMI 3 Float64, an FMI 2 Integer or Enumeration
# an Int32; an FMI 3 Enumeration travels as an Int64 (FMI 3.0, 2.4.7.5).
WIRE = {2: {"Real": "Float64", "Integer": "Int32", "Enumeration": "Int32"},
        3: {"Enumeration": "Int64"}}
INT_RANGE = {"Integer": (-2**31, 2**31 - 1), "Enumeration": (-2**31, 2**31 - 1),
             **{f"Int{b}": (-2**(b - 1), 2**(b - 1) - 1) for b in (8, 16, 32, 64)},
             **{f"UInt{b}": (0, 2**b - 1) for b in (8, 16, 32, 64)}}


def kind(fmi_type: str) -> str | None:
    return KIND.get(fmi_type)


def wire(fmi_type: str, fmi: int = 2) -> str:
    return WIRE[fmi].get(fmi_type, fmi_type)


def int_range(fmi_type: str, fmi: int = 2) -> tuple[int, int]:
    """The values an integer type holds (an FMI 3 Enumeration is an Int64)."""
    return INT_RANGE[wire(fmi_type, fmi) if fmi_type == "Enumeration" else fmi_type] \
        if fmi_type in INT_RANGE else INT_RANGE["Integer"]


def connectable(src: str, dst: str, src_fmi: int = 2, dst_fmi: int = 2) -> bool:
    """An output of type ``src`` (FMI ``src_fmi``) may feed an input of type ``dst``."""
    return wire(src, src_fmi) == wire(dst, dst_fmi)


def unsupported(variable) -> str | None:
    """Why the master cannot exchange this variable (an FMI 3 array, a Binary or Clock), or
    None. Such variables are left out of the default recording and refused by name."""
    if getattr(variable, "dimensions", None):
        return "an array (FMI 3.0 dimensions)"
    if kind(variable.type) is None:
        return f"a {variable.type} variable"
    return None
