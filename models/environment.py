"""The environment a scan sees: ND filter, weather, the target layout and its reflectivity.

Every value is checked against its documented domain here, so a bad one fails when the
environment is built (an FMU's initialization), with the parameter and the valid range named.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from models.link_budget import extinction_from_visibility
from models.materials import material

MAX_REFLECTIVITY = 10.0  # a scale on the tabulated material; 10 doors is beyond any real target


def validate_od(od: float) -> None:
    if not (math.isfinite(od) and od >= 0.0):
        raise ValueError(f"od must be a finite optical density >= 0, got {od}")


def validate_visibility(visibility_m: float) -> None:
    if math.isnan(visibility_m) or visibility_m <= 0.0:
        raise ValueError(f"visibility_m must be > 0 m (inf: clear air), got {visibility_m}")


def validate_reflectivity(scale: float) -> None:
    if not (math.isfinite(scale) and 0.0 <= scale <= MAX_REFLECTIVITY):
        raise ValueError(f"reflectivity must be in [0, {MAX_REFLECTIVITY:g}] (a scale on the "
                         f"material's tabulated value), got {scale}")


@dataclass(frozen=True)
class Segment:
    """A flat target surface normal to the x axis at ``x``, spanning [y_min, y_max]."""

    x: float
    material: str
    y_min: float = -math.inf
    y_max: float = math.inf

    def __post_init__(self) -> None:
        material(self.material)
        if not math.isfinite(self.x):
            raise ValueError(f"segment x must be finite, got {self.x}")
        if not self.y_min < self.y_max:  # also rejects NaN
            raise ValueError(f"segment y_min {self.y_min} must be below y_max {self.y_max}")


@dataclass(frozen=True)
class Environment:
    """ND filter OD on the emitter, fog/rain visibility, the targets and a reflectivity scale.

    ``reflectivity`` multiplies every target's tabulated reflectivity: a target of unknown
    reflectivity, or the door under another coat. ``wall(x, target)`` builds Experiment I's
    single target; Experiment II lists segments along y.
    """

    od: float = 0.0
    visibility_m: float = math.inf
    segments: tuple[Segment, ...] = field(default_factory=tuple)
    reflectivity: float = 1.0

    def __post_init__(self) -> None:
        validate_od(self.od)
        validate_visibility(self.visibility_m)
        validate_reflectivity(self.reflectivity)

    @property
    def gamma(self) -> float:
        return extinction_from_visibility(self.visibility_m)

    @staticmethod
    def wall(x: float, target: str = "wooden_door", od: float = 0.0,
             visibility_m: float = math.inf, reflectivity: float = 1.0) -> Environment:
        return Environment(od=od, visibility_m=visibility_m, segments=(Segment(x, target),),
                           reflectivity=reflectivity)


def parse_layout(text: str) -> tuple[Segment, ...]:
    """Segments from 'x:material:y_min:y_max;...' (y bounds optional), the FMU parameter form."""
    segments = []
    for part in filter(None, (p.strip() for p in text.split(";"))):
        fields = part.split(":")
        if len(fields) not in (2, 4):
            raise ValueError(f"layout segment {part!r} must be 'x:material' or "
                             "'x:material:y_min:y_max'")
        try:
            x = float(fields[0])
            y_min, y_max = ((float(fields[2]), float(fields[3])) if len(fields) == 4
                            else (-math.inf, math.inf))
        except ValueError:
            raise ValueError(f"layout segment {part!r}: x, y_min and y_max must be numbers"
                             ) from None
        segments.append(Segment(x, fields[1], y_min, y_max))
    return tuple(segments)
