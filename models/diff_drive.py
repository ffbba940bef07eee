"""A differential-drive carrier: the other plant of thesis 5.1.1's list ("differential two
wheels, omnidirectional, ackerman, mecanum"), as a second implementation of the carrier slot.

Two wheels on one axle, as far apart as the omni carrier is wide (260 mm, thesis 5.1.1), each
following its speed command through the same first-order motor lag as the omni carrier's
wheels (``models.carrier``). The body cannot move sideways (a nonholonomic constraint): a v_y
command has no effect. Wheel speeds are limited so that the body never exceeds the thesis's
1.2 m/s and 5.3 rad/s; where a command asks for both at once the wheels saturate together,
keeping the ratio of v to w (the curvature), so turning costs forward speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from models.carrier import CarrierParams, motor_lag
from models.stateful import Stateful


@dataclass(frozen=True)
class DiffDriveParams:
    track_m: float = CarrierParams.side_m  # wheel to wheel, the vehicle's width
    motor_tau_s: float = CarrierParams.motor_tau_s[0]
    v_max: float = CarrierParams.v_max
    w_max: float = CarrierParams.w_max
    substep_s: float = CarrierParams.substep_s

    @property
    def wheel_max(self) -> float:
        """A wheel's rim speed limit: v_max straight ahead, or w_max on the spot."""
        return max(self.v_max, self.w_max * self.track_m / 2.0)


class DiffDriveCarrier(Stateful):
    """Pose and the two wheels' rim speeds; ``step`` integrates with fixed sub-steps."""

    def __init__(self, params: DiffDriveParams | None = None, x: float = 0.0, y: float = 0.0,
                 heading: float = 0.0) -> None:
        self.params = p = params or DiffDriveParams()
        self._a, self._b = motor_lag(p.motor_tau_s, p.substep_s)
        self.x, self.y, self.heading = x, y, heading
        self.left = self.right = 0.0

    def wheel_targets(self, v: float, w: float) -> tuple[float, float]:
        """(left, right) rim speeds for body speed v and turn rate w, within the limits."""
        p = self.params
        v = min(max(v, -p.v_max), p.v_max)
        w = min(max(w, -p.w_max), p.w_max)
        left, right = v - w * p.track_m / 2.0, v + w * p.track_m / 2.0
        scale = min(1.0, p.wheel_max / max(abs(left), abs(right), 1e-300))
        return left * scale, right * scale

    def step(self, vx: float, vy: float, wz: float, dt: float) -> None:
        """Body-frame commands; vy cannot be followed and is ignored."""
        p = self.params
        n = max(1, round(dt / p.substep_s))
        left_cmd, right_cmd = self.wheel_targets(vx, wz)
        h = dt / n
        for _ in range(n):
            self.left = self._a * self.left + self._b * left_cmd
            self.right = self._a * self.right + self._b * right_cmd
            v = (self.left + self.right) / 2.0
            w = (self.right - self.left) / p.track_m
            self.x += v * math.cos(self.heading) * h
            self.y += v * math.sin(self.heading) * h
            self.heading += w * h
