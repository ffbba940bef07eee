"""The execution's time: communication points from an integer step index.

Like libcosim's integer nanoseconds, time is counted, not summed: t_k = (T0 + k H) / D in
integers, where T0 / D and H / D are the start time and the step exactly as written (their
shortest decimal forms), and one correctly rounded division gives the float. So the 600th
step of 0.1 s from 0 is 60.0, not the 60.00000000000001 of 0 + 600 * 0.1.

Whether a time or a length is a whole number of steps is answered the same way, exactly:
3 steps of 0.1 s are 0.3 s (not 0.30000000000000004), and 10.000000001 s are no whole number
of them. It is the one such check of the master (a scenario's stop time, its components'
steps, the output interval, the checkpoint interval, an SSP's step hints).
"""

from __future__ import annotations

import math
from fractions import Fraction

from cosim.errors import ConfigError


class Clock:
    def __init__(self, t0: float, h: float) -> None:
        start, step = _exact(t0), _exact(h)
        self._start, self._step = start, step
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

    def steps(self, seconds: float) -> Fraction:
        """``seconds`` in macro steps, exactly (a whole number of them if its denominator is
        1)."""
        return _exact(seconds) / self._step

    def index(self, t: float) -> Fraction:
        """The macro steps from t0 to ``t``, exactly: ``time(k) == t`` for a whole k."""
        return (_exact(t) - self._start) / self._step

    def whole_steps(self, seconds: float, where: str, *, since_t0: bool = False) -> int:
        """``seconds`` (finite, a length; with ``since_t0`` a time) in whole macro steps, else
        one line: ``where`` (what names the value) and the nearest two that are."""
        n = self.index(seconds) if since_t0 else self.steps(seconds)
        if n.denominator == 1:
            return n.numerator
        k = math.floor(n)
        near = [self.time(j) if since_t0 else self.span(j) for j in (k, k + 1)
                if since_t0 or j > 0]
        after = f" from {self.t0:.15g} s" if since_t0 else ""
        raise ConfigError(f"{where}: must be a whole number of steps of {self.h:.15g} s{after}; "
                          f"use {' or '.join(f'{x:.15g}' for x in near)}")


def _exact(x: float) -> Fraction:
    """A float as written: its shortest decimal form (repr), which round-trips."""
    return Fraction(repr(float(x)))
