"""Running a component slower than the scan rate that calls it."""

from __future__ import annotations

from models.stateful import Stateful


class Every(Stateful):
    """``tick(dt)`` is True once per ``period`` of accumulated time (1 ns tolerance)."""

    def __init__(self, period: float) -> None:
        self.period = period
        self.clock = 0.0

    def reset(self) -> None:
        self.clock = 0.0

    def tick(self, dt: float) -> bool:
        self.clock += dt
        if self.clock + 1e-9 < self.period:
            return False
        self.clock -= self.period
        return True
