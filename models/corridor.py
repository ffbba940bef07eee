"""Experiment II measures (thesis 5.3.2): what the scan sees along the corridor, and when.

A segment is "in view" while any of the 20 beams can hit it: the scan's footprint on the wall
plane, y +/- D tan(half fan), overlaps the segment's [y_min, y_max].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from models.environment import parse_layout
from models.sensor import SensorParams

HALF_FAN = float(np.abs(SensorParams().beam_angles()).max())


@dataclass(frozen=True)
class SegmentView:
    material: str
    first_seen_s: float | None  # first time any beam can hit it
    in_view_s: float  # total time any beam can hit it
    abnormal_fraction: float | None  # share of that time with J > J_abn
    centre_reached_s: float | None  # first time the central beam is on it


def segment_views(t: np.ndarray, x: np.ndarray, y: np.ndarray, J: np.ndarray, layout: str,
                  J_abn: float = 40.0) -> list[SegmentView]:
    """One SegmentView per layout segment, in layout order."""
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    out = []
    for seg in parse_layout(layout):
        D = np.maximum(seg.x - x, 0.0)
        reach = D * math.tan(HALF_FAN)
        seen = (y + reach >= seg.y_min) & (y - reach <= seg.y_max)
        centre = (y >= seg.y_min) & (y <= seg.y_max)
        out.append(SegmentView(
            material=seg.material,
            first_seen_s=float(t[np.argmax(seen)]) if seen.any() else None,
            in_view_s=float(seen.sum() * dt),
            abnormal_fraction=float((J[seen] > J_abn).mean()) if seen.any() else None,
            centre_reached_s=float(t[np.argmax(centre)]) if centre.any() else None))
    return out
