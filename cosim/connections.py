"""Connections as a system or subsystem file writes them: 'a.out -> b.in', or a one-key
mapping of that text to its options (``cosim.transforms.entry``)."""

from __future__ import annotations

from cosim.errors import ConfigError, brief
from cosim.specs import Connection


def split_ref(ref: str, where: str) -> tuple[str, str]:
    parts = str(ref).strip().split(".", 1)
    if len(parts) != 2 or not all(parts):
        raise ConfigError(f"{where}: {brief(ref)} must be 'instance.variable'")
    return parts[0], parts[1]


def parse_connection(text, where: str) -> Connection:
    """'a.out -> b.in', or {'a.out -> b.in': {factor: F, offset: O, convert: false, delay: 1}}
    (``cosim.transforms``, ``cosim.cycles``)."""
    from cosim.transforms import entry

    text, transform, delay = entry(text, where)
    if not isinstance(text, str) or "->" not in text:
        raise ConfigError(f"{where}: connection {brief(text)} must read 'a.out -> b.in', or "
                          "'a.out -> b.in': {factor: 0.5, offset: 0, delay: 1}")
    left, right = (s.strip() for s in text.split("->", 1))
    return Connection(*split_ref(left, where), *split_ref(right, where), transform, delay)


def connection_list(doc: dict, where, example: str = "'a.out -> b.in'") -> list:
    """The connections of a system or subsystem file: strings, or one-key mappings of a string
    to its transformation."""
    value = doc.get("connections") or []
    if not isinstance(value, list) or not all(
            isinstance(v, str) or (isinstance(v, dict) and len(v) == 1) for v in value):
        raise ConfigError(f"{where}: 'connections' must be a list of {example} (each "
                          "optionally a key of {factor: F, offset: O, convert: false, "
                          "delay: 1})")
    return value
