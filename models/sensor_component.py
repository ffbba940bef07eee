"""The sensor as a co-simulation component: pose and environment parameters in, features out."""

from __future__ import annotations

import math
from dataclasses import replace

from models.environment import Environment, Segment, parse_layout
from models.features import ScanFeatures, scan_features
from models.sensor import LidarSensor
from models.stateful import Stateful


def environment(od: float, visibility_m: float, target: str, target_x: float,
                layout: str = "", reflectivity: float = 1.0) -> Environment:
    """An environment from flat parameters; a visibility of exactly 0 means clear air.

    ``target`` and ``target_x`` are checked even when a ``layout`` replaces them."""
    single = Segment(target_x, target)
    segments = parse_layout(layout) if layout else (single,)
    return Environment(od=od, visibility_m=math.inf if visibility_m == 0 else visibility_m,
                       segments=segments, reflectivity=reflectivity)


class SensorComponent(Stateful):
    DERIVED = ("_given",)  # models.stateful: the settings configure last applied
    _given: tuple | None = None

    def __init__(self, seed: int = 0) -> None:
        self.sensor = LidarSensor(seed=seed)
        self._key: tuple | None = None
        self._env: Environment | None = None

    def configure(self, od: float, visibility_m: float, target: str, target_x: float,
                  layout: str = "", reflectivity: float = 1.0, gain: float = 1.0,
                  exponent_shift: float = 0.0, intensity_noise: float = 0.05,
                  psd_limit_m: float = 4.9) -> None:
        """Build (and so validate) the environment and the sensor's constants; only what
        changed."""
        given = (od, visibility_m, target, target_x, layout, reflectivity, gain, exponent_shift,
                 intensity_noise, psd_limit_m)
        if given == self._given:  # as the last scan's (a tuple compares in one call)
            return
        key = given[:6]
        if key != self._key:
            self._env, self._key = environment(*key), key
        p = self.sensor.params
        wanted = {"response_gain": gain, "response_exponent_shift": exponent_shift,
                  "intensity_noise_frac": intensity_noise, "psd_range_limit_m": psd_limit_m}
        if any(getattr(p, k) != v for k, v in wanted.items()):
            self.sensor.params = replace(p, **wanted)
        self._given = given

    def step(self, x: float, y: float, heading: float, *settings, **named) -> ScanFeatures:
        """One scan at the pose; ``settings`` are ``configure``'s (every one is tunable)."""
        self.configure(*settings, **named)
        return scan_features(self.sensor.scan(x, y, heading, self._env))
