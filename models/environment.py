"""The environment a scan sees: ND filter, weather and the target layout."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from models.materials import material

LN10 = math.log(10.0)


def attenuation_from_visibility(visibility_m: float) -> float:
    """Extinction coefficient gamma (1/m) from the meteorological optical range.

    MOR is the distance at which a collimated beam falls to 5 %: exp(-gamma V) = 0.05, so
    gamma = ln(20) / V. An infinite visibility is clear air (gamma = 0).
    """
    if visibility_m <= 0.0:
        raise ValueError(f"visibility must be positive, got {visibility_m}")
    return 0.0 if math.isinf(visibility_m) else math.log(20.0) / visibility_m


def weather_od(gamma: float, r):
    """Two-way Beer-Lambert loss exp(-2 gamma r) (thesis Eq. 2.8) as an optical density.

    T = 10^-OD = exp(-2 gamma r)  =>  OD = 2 gamma r / ln 10.
    """
    return 2.0 * gamma * r / LN10


@dataclass(frozen=True)
class Segment:
    """A flat target surface normal to the x axis at ``x``, spanning [y_min, y_max]."""

    x: float
    material: str
    y_min: float = -math.inf
    y_max: float = math.inf

    def __post_init__(self) -> None:
        material(self.material)
        if self.y_min >= self.y_max:
            raise ValueError(f"segment y_min {self.y_min} must be below y_max {self.y_max}")


@dataclass(frozen=True)
class Environment:
    """ND filter OD on the emitter, fog/rain visibility and the targets.

    ``wall(x, target)`` builds Experiment I's single target; Experiment II lists segments along y.
    """

    od: float = 0.0
    visibility_m: float = math.inf
    segments: tuple[Segment, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if self.od < 0.0:
            raise ValueError(f"OD must be >= 0, got {self.od}")
        attenuation_from_visibility(self.visibility_m)

    @property
    def gamma(self) -> float:
        return attenuation_from_visibility(self.visibility_m)

    @staticmethod
    def wall(x: float, target: str = "wooden_door", od: float = 0.0,
             visibility_m: float = math.inf) -> Environment:
        return Environment(od=od, visibility_m=visibility_m, segments=(Segment(x, target),))


def parse_layout(text: str) -> tuple[Segment, ...]:
    """Segments from 'x:material:y_min:y_max;...' (y bounds optional), the FMU parameter form."""
    segments = []
    for part in filter(None, (p.strip() for p in text.split(";"))):
        fields = part.split(":")
        if len(fields) not in (2, 4):
            raise ValueError(f"layout segment {part!r} must be 'x:material' or "
                             "'x:material:y_min:y_max'")
        x, name = float(fields[0]), fields[1]
        y_min, y_max = (float(fields[2]), float(fields[3])) if len(fields) == 4 else (-math.inf,
                                                                                   math.inf)
        segments.append(Segment(x, name, y_min, y_max))
    return tuple(segments)
