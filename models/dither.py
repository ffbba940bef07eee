"""Decaying, resettable dither amplitude (thesis 4.2.2, Fig. 4.2; thesis-facts)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from models.stateful import Stateful


@dataclass(frozen=True)
class DitherParams:
    a0: float = 0.2
    decay_rate: float = 0.07  # lambda in a0 exp(-lambda tau), 1/s
    a_min: float = 0.01
    n_abnormal: int = 5  # consecutive abnormal samples before a reset
    n_stable: int = 3  # consecutive stable samples before decay runs
    # The robot's counters (its controllers.py): a stable sample clears the abnormal count and
    # an abnormal one the stable count, a sample in between clears neither, and the decay
    # clock advances on every update. False: consecutive counts, a clock that runs only while
    # stable (thesis-facts' description).
    robot_counters: bool = False


class DitherAmplitude(Stateful):
    """a(tau) = max(a0 exp(-lambda tau), a_min), with a reset and decay logic.

    After ``n_abnormal`` consecutive abnormal samples a returns to a0 and the decay clock tau to 0.
    While the last ``n_stable`` samples were stable, tau advances and a decays; otherwise a holds.
    With ``robot_counters`` the counts and the clock follow the robot's code instead.
    """

    def __init__(self, params: DitherParams) -> None:
        self.params = params
        self.reset()

    def reset(self) -> None:
        self.a = self.params.a0
        self.tau = 0.0
        self.n_abn = 0
        self.n_stab = 0
        self.resets = 0

    def restart(self) -> None:
        """An ESC re-initialization: the robot's code only zeroes the decay clock."""
        if self.params.robot_counters:
            self.tau = 0.0
        else:
            self.reset()

    def update(self, abnormal: bool, stable: bool, dt: float) -> float:
        if self.params.robot_counters:
            return self._update_robot(abnormal, stable, dt)
        p = self.params
        self.n_abn = self.n_abn + 1 if abnormal else 0
        self.n_stab = self.n_stab + 1 if stable else 0
        if self.n_abn >= p.n_abnormal:
            self.a, self.tau, self.n_abn = p.a0, 0.0, 0
            self.resets += 1
        elif self.n_stab >= p.n_stable:
            self.tau += dt
            self.a = max(p.a0 * math.exp(-p.decay_rate * self.tau), p.a_min)
        return self.a

    def count(self, abnormal: bool, stable: bool) -> None:
        """The robot's cost callback, which counts every cost sample in every mode."""
        if stable:
            self.n_stab, self.n_abn = self.n_stab + 1, 0
        elif abnormal:
            self.n_abn, self.n_stab = self.n_abn + 1, 0

    def _update_robot(self, abnormal: bool, stable: bool, dt: float) -> float:
        p = self.params
        self.count(abnormal, stable)
        if self.n_abn >= p.n_abnormal:  # the count is not cleared: every further one resets
            self.a, self.tau = p.a0, 0.0
            self.resets += 1
        if self.n_stab >= p.n_stable:
            self.a = max(p.a0 * math.exp(-p.decay_rate * self.tau), p.a_min)
        self.tau += dt
        return self.a
