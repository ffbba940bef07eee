"""Live-view plug-ins: what an application adds to the generic page.

A plug-in is a module registered as an entry point of the group ``cosim.live`` (an application
declares its own in its pyproject.toml), with any of:

- ``panels(scenario) -> list[dict]``: the plots, each ``{"title", "series": [{"ref", "label",
  "color", "hide_start"}], "shape", "ticks"}`` or a colour band ``{"title", "band": ref,
  "colors": {value: colour}}``; without it the plots are the outputs grouped by unit. The
  first row (the start values) is never drawn; a ``hide_start`` series is drawn from its first
  change on (a component that reports its start value until it has computed the variable);
- ``controls(scenario) -> list[dict]``: controls shown first, ``{"ref", "label", "choices",
  "min", "max", "step", "disabled"}`` (the range is a slider's, within the declared one);
- ``scene(scenario, values) -> dict``: a top view of the latest row, ``values`` mapping
  'instance.variable' to the latest output and every settable variable's current value, as
  ``{"bounds": [x0, x1, y0, y1], "shapes": [...], "legend": [...], "note": text}`` in world
  coordinates (shapes: ``{"kind": "line"|"polygon"|"circle"|"text", ...}``, see
  ``static/live.js``).

The master names none of them: the scenario's ``metrics`` plug-in name picks the view of the
same name, if one is installed, unless the caller names another.
"""

from __future__ import annotations

from importlib.metadata import entry_points

from cosim.errors import ConfigError

GROUP = "cosim.live"


def names() -> list[str]:
    return sorted(ep.name for ep in entry_points(group=GROUP))


def view(name: str | None, scenario):
    """The plug-in module called ``name``; by default the one named as the scenario's
    metrics, if installed; ``"none"``: no plug-in."""
    if name == "none":
        return None
    wanted = name or scenario.metrics
    for ep in entry_points(group=GROUP):
        if ep.name == wanted:
            return ep.load()
    if name is not None:
        raise ConfigError(f"--view {name[:40]!r}: no such live view; installed: "
                          + (", ".join(names()) or "none") + ", or none")
    return None
