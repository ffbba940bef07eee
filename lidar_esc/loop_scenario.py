"""Scenario files for the plain-Python loop (``lidar-esc simulate``): YAML data, never code."""

from __future__ import annotations

import math
from dataclasses import fields
from pathlib import Path

from cosim.errors import ConfigError
from cosim.system import check_keys, load_yaml
from models.closed_loop import Event, LoopConfig

_KEYS = {f.name for f in fields(LoopConfig)} - {"segments", "events", "ei_weights"} | {"events"}
_EVENT_KEYS = {"t", "od", "visibility_m"}


def load_loop_scenario(path: str | Path, overrides: dict | None = None) -> LoopConfig:
    """Read a loop scenario; ``overrides`` (from the command line) win over the file."""
    doc = load_yaml(Path(path))
    path = str(path)
    doc.update({k: v for k, v in (overrides or {}).items() if v is not None})
    check_keys(doc, _KEYS, path)
    events = []
    for i, ev in enumerate(doc.pop("events", None) or []):
        if not isinstance(ev, dict) or "t" not in ev:
            raise ConfigError(f"{path}: events[{i}] must be a mapping with a time 't'")
        check_keys(ev, _EVENT_KEYS, f"{path}: events[{i}]")
        events.append(Event(**{k: float(v) for k, v in ev.items()}))
    if "visibility_m" in doc and doc["visibility_m"] in ("inf", None):
        doc["visibility_m"] = math.inf
    try:
        cfg = LoopConfig(**doc, events=tuple(events))
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{path}: {exc}") from None
    if cfg.duration_s <= 0 or cfg.dt <= 0:
        raise ConfigError(f"{path}: duration_s and dt must be positive")
    return cfg
