"""What the SSP reader (``cosim.ssp_content``) and writer (``cosim.ssp``) share: our own
annotation types and their namespaces, and how a number attribute is read."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from cosim.errors import ConfigError

# A component's variables: map, and a connection's delay: annotations of our own types, which
# other tools ignore (SSP 1.0 has no element for either).
MAP_ANNOTATION = "org.lidar-esc.variables"
MAP_NS = "urn:lidar-esc:ssp:variables"
DELAY_ANNOTATION = "org.lidar-esc.delay"
DELAY_NS = "urn:lidar-esc:ssp:delay"
ET.register_namespace("lidar", MAP_NS)
ET.register_namespace("lidar-delay", DELAY_NS)


def float_attr(el, name: str, where: str, default):
    """The number in attribute ``name`` of ``el``, ``default`` if it has none."""
    text = el.get(name) if el is not None else None
    if text is None:
        return default
    try:
        return float(text)
    except ValueError:
        raise ConfigError(f"{where}: {name}={text[:40]!r} is not a number") from None
