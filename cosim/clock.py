"""The execution's time: communication points from an integer step index.

Like libcosim's integer nanoseconds, time is counted, not summed: t_k = (T0 + k H) / D in
integers, where T0 / D and H / D are the start time and the step exactly as written (their
shortest decimal forms), and one correctly rounded division gives the float. So the 600th
step of 0.1 s from 0 is 60.0, not the 60.00000000000001 of 0 + 600 * 0.1.
"""

from __future__ import annotations

import math
from fractions import Fraction


class Clock:
    def __init__(self, t0: float, h: float) -> None:
        start, step = Fraction(repr(float(t0))), Fraction(repr(float(h)))
        self.denominator = math.lcm(start.denominator, step.denominator)
        self._t0 = int(start * self.denominator)
        self._h = int(step * self.denominator)
        self.t0, self.h = float(t0), float(h)

    def time(self, k: int) -> float:
        """The communication point after k macro steps."""
        return (self._t0 + k * self._h) / self.denominator

    def span(self, m: int) -> float:
        """The length of m macro steps."""
        return m * self._h / self.denominator
