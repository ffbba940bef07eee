"""Experiment II measures (thesis 5.3.2): what the scan sees along the corridor, and when.

A segment is "in view" while any of the 20 beams can hit it: the scan's footprint on the wall
plane, y +/- D tan(half fan), overlaps the segment's [y_min, y_max].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from models.environment import Segment, parse_layout
from models.sensor import SensorParams

HALF_FAN = float(np.abs(SensorParams().beam_angles()).max())


@dataclass(frozen=True)
class SegmentView:
    material: str
    first_seen_s: float | None  # first time any beam can hit it
    in_view_s: float  # total time any beam can hit it
    abnormal_fraction: float | None  # share of that time with J > J_abn
    centre_reached_s: float | None  # first time the central beam is on it


def centre_on(y: np.ndarray, seg: Segment) -> np.ndarray:
    """Where the central beam is on the segment: the carrier's y within its extent."""
    return (y >= seg.y_min) & (y <= seg.y_max)


def segment_after(layout: str, material: str) -> Segment | None:
    """The segment after the first one of this material (``name`` or ``name*k``), in layout
    order; None if there is none. The central beam on it has passed that material."""
    segments = parse_layout(layout)
    for seg, nxt in zip(segments, segments[1:], strict=False):
        if seg.material.partition("*")[0] == material:
            return nxt
    return None


def segment_views(t: np.ndarray, x: np.ndarray, y: np.ndarray, J: np.ndarray, layout: str,
                  J_abn: float = 40.0) -> list[SegmentView]:
    """One SegmentView per layout segment, in layout order."""
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    out = []
    for seg in parse_layout(layout):
        D = np.maximum(seg.x - x, 0.0)
        reach = D * math.tan(HALF_FAN)
        seen = (y + reach >= seg.y_min) & (y - reach <= seg.y_max)
        centre = centre_on(y, seg)
        out.append(SegmentView(
            material=seg.material,
            first_seen_s=float(t[np.argmax(seen)]) if seen.any() else None,
            in_view_s=float(seen.sum() * dt),
            abnormal_fraction=float((J[seen] > J_abn).mean()) if seen.any() else None,
            centre_reached_s=float(t[np.argmax(centre)]) if centre.any() else None))
    return out


def last_move(y: np.ndarray) -> int | None:
    """The row where the carrier's lateral motion stopped for good (None: it never moved)."""
    moving = np.flatnonzero(np.abs(np.diff(y)) > 1e-6)
    return int(moving[-1]) + 1 if len(moving) else None
