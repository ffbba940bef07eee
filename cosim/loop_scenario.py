"""Scenario files for the plain-Python loop (``lidar-esc simulate``): YAML data, never code."""

from __future__ import annotations

import difflib
import math
from dataclasses import fields
from pathlib import Path

import yaml

from models.closed_loop import Event, LoopConfig


class ScenarioError(ValueError):
    """A scenario the loader rejects; the message names the file, the key and the fix."""


_KEYS = {f.name for f in fields(LoopConfig)} - {"segments", "events", "ei_weights"} | {"events"}
_EVENT_KEYS = {"t", "od", "visibility_m"}


def _unknown(path: str, key: str, valid: set[str]) -> ScenarioError:
    close = difflib.get_close_matches(key, sorted(valid), n=1)
    hint = f"; did you mean {close[0]!r}?" if close else f"; valid keys: {', '.join(sorted(valid))}"
    return ScenarioError(f"{path}: unknown key {key!r}{hint}")


def load_loop_scenario(path: str | Path, overrides: dict | None = None) -> LoopConfig:
    """Read a loop scenario; ``overrides`` (from the command line) win over the file."""
    path = str(path)
    try:
        doc = yaml.safe_load(Path(path).read_text()) or {}
    except FileNotFoundError:
        raise ScenarioError(f"{path}: file not found") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark else ""
        raise ScenarioError(f"{path}:{where} YAML syntax error: {exc}") from None
    if not isinstance(doc, dict):
        raise ScenarioError(f"{path}: the top level must be a mapping of keys to values")
    doc.update({k: v for k, v in (overrides or {}).items() if v is not None})
    for key in doc:
        if key not in _KEYS:
            raise _unknown(path, key, _KEYS)
    events = []
    for i, ev in enumerate(doc.pop("events", None) or []):
        if not isinstance(ev, dict) or "t" not in ev:
            raise ScenarioError(f"{path}: events[{i}] must be a mapping with a time 't'")
        for key in ev:
            if key not in _EVENT_KEYS:
                raise _unknown(f"{path}: events[{i}]", key, _EVENT_KEYS)
        events.append(Event(**{k: float(v) for k, v in ev.items()}))
    if "visibility_m" in doc and doc["visibility_m"] in ("inf", None):
        doc["visibility_m"] = math.inf
    try:
        cfg = LoopConfig(**doc, events=tuple(events))
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"{path}: {exc}") from None
    if cfg.duration_s <= 0 or cfg.dt <= 0:
        raise ScenarioError(f"{path}: duration_s and dt must be positive")
    return cfg
