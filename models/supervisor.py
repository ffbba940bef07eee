"""Switching supervisor with protection (thesis 4.3.2, Algorithm 1; thesis-facts).

Two readings of the same supervisor:

* ``SupervisorParams()``, the robot's (its twist.py and controllers.py, thesis-facts): look-up
  follows the latest EI (its ``Lookup()`` appends the same prediction 7 times, so the "majority
  of 7" is the latest EI); once it has switched to ESC it ignores EI (``flag_initial`` stays
  set): no new look-up on an EI change and no delta_1 fallback; protection has no hysteresis.
* ``ALGORITHM_1``, the thesis text's: the initial EI is the majority of 7, an EI change (held for
  ``ei_debounce`` samples) re-initializes through the look-up (thesis 4.1), and the ESC falls
  back to the look-up beyond delta_1 (Algorithm 1). The thesis gives no delta_1, no debounce and
  no hysteresis: their values here are chosen, not the thesis's.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from enum import IntEnum

from models.stateful import Stateful
from models.thesis_tables import DEPLOYED_LOOKUP


class Mode(IntEnum):
    LOOKUP = 0
    ESC = 1
    PROTECT = 2


@dataclass(frozen=True)
class SupervisorParams:
    lookup: tuple[float, float, float, float] = tuple(DEPLOYED_LOOKUP[e] for e in (1, 2, 3, 4))
    use_lookup: bool = True  # False: the thesis's ESC-only comparison
    delta0: float = 0.4  # switch lookup -> ESC within this error (m); the robot's twist.py
    # Fall back ESC -> lookup beyond this error (m). None: never (the robot has no delta_1).
    delta1: float | None = None
    n_initial: int = 1  # the initial EI is the majority of this many EI samples (robot: latest)
    ei_debounce: int = 1  # an EI change counts once it persists this many samples
    # A counted EI change after the switch re-initializes through the look-up (thesis 4.1).
    # False: EI is ignored once the ESC runs (the robot's flag_initial).
    relookup_on_ei_change: bool = False
    r_protect_max: float = 4.8
    r_protect_min: float = 0.7
    v_protect_in: float = 0.2  # m/s toward the target beyond r_protect_max
    v_protect_out: float = 0.3  # m/s away from the target inside r_protect_min
    protect_hysteresis: float = 0.0  # m inside the limits before protection releases
    # The robot stops on reaching delta0 and hands over at its next message: twist.py (lines
    # 111-114) sets flag_initial = 2, and its callback2 then sends "ESC_Re" (lines 79-81), which
    # starts the ESC at the range measured then (controllers.py lines 104-109). False: the ESC
    # takes over on the decision itself.
    arm_switch: bool = True
    # A scan with no return: the signal is too weak or the target beyond the PSD limit, so
    # protection approaches, dead-reckoning its own travel from the last valid range, and stops
    # at r_protect_min (lost inside r_protect_min, it backs off to it). Never a return at all:
    # the target is taken at the LS02A's practical range, about 5 m (thesis-facts), so a
    # carrier that never sees anything drives at most 4.3 m blind.
    blind_start_m: float = 5.0

    def __post_init__(self) -> None:
        if not 0.0 < self.delta0:
            raise ValueError(f"need delta0 > 0, got {self.delta0}")
        if self.delta1 is not None and not self.delta0 < self.delta1:
            raise ValueError(f"need 0 < delta0 < delta1, got {self.delta0}, {self.delta1}")
        if self.r_protect_min >= self.r_protect_max:
            raise ValueError("r_protect_min must be below r_protect_max")


@dataclass(frozen=True)
class Decision:
    mode: Mode
    R_lookup: float  # the table value for the current EI (or the measured R before any EI)
    reinit_esc: bool  # re-initialize the ESC at the measured R this step
    v_protect: float  # carrier x velocity in protection mode (positive: toward the target)


class Supervisor(Stateful):
    """Decides who drives R_ref: the look-up table, the ESC, or the protection state."""

    def __init__(self, params: SupervisorParams) -> None:
        self.params = params
        self.mode = Mode.LOOKUP
        self.resume = Mode.LOOKUP
        self.started = False
        self.initial: list[int] = []
        self.ei = 0
        self.candidate = 0
        self.candidate_count = 0
        self.last_R: float | None = None
        self.blind_R: float | None = None  # dead-reckoned range while no scan returns
        self.blind_out = False  # this blind spell backs off (it began inside r_protect_min)
        self.R_model: float | None = None
        self.v_protect = 0.0
        self.armed = False  # the robot's flag_initial = 2: the ESC takes over next step

    def table(self, ei: int) -> float:
        return self.params.lookup[ei - 1]

    def _track_ei(self, ei: int) -> bool:
        """Update the supervised EI; True when a confirmed change happened."""
        p = self.params
        if ei <= 0:
            return False
        if len(self.initial) < p.n_initial:
            self.initial.append(ei)
            majority = Counter(self.initial).most_common(1)[0][0]
            changed = majority != self.ei
            self.ei = majority
            return changed
        if ei == self.ei:
            self.candidate_count = 0
            return False
        self.candidate_count = self.candidate_count + 1 if ei == self.candidate else 1
        self.candidate = ei
        if self.candidate_count >= p.ei_debounce:
            self.ei, self.candidate_count = ei, 0
            return True
        return False

    def _protection(self, R: float, valid: bool, dt: float) -> float | None:
        """Protection velocity if the scan calls for it, else None."""
        p = self.params
        margin = p.protect_hysteresis if self.mode == Mode.PROTECT else 0.0
        if not valid:
            if self.blind_R is None:
                self.blind_R = p.blind_start_m if self.last_R is None else self.last_R
                self.blind_out = self.blind_R < p.r_protect_min  # lost it too close: back off
            if self.blind_out:
                if self.blind_R >= p.r_protect_min:
                    return 0.0
                self.blind_R += p.v_protect_out * dt
                return -p.v_protect_out
            if self.blind_R <= p.r_protect_min:
                return 0.0  # as near as protection allows: wait, blind, where it is
            self.blind_R -= p.v_protect_in * dt
            return p.v_protect_in
        self.blind_R = None
        if R > p.r_protect_max - margin:
            return p.v_protect_in
        if R < p.r_protect_min + margin:
            return -p.v_protect_out
        return None

    def step(self, R: float, valid: bool, ei: int, R_model: float | None = None,
             dt: float = 0.1) -> Decision:
        """One supervisor decision. ``R_model``, if given, replaces the EI table's value: an
        off-line optimum for a finer estimate of the environment than the four EI classes."""
        p = self.params
        self.R_model = R_model
        ei_changed = self._track_ei(ei)
        reinit = self.armed  # the hand-over armed at the last step happens now, whatever follows
        if self.armed:
            self.armed, self.mode = False, Mode.ESC
        v = self._protection(R, valid, dt)
        if valid:
            self.last_R = R
        if v is not None:
            if self.mode != Mode.PROTECT:
                self.resume, self.mode = self.mode, Mode.PROTECT
            self.v_protect = v
            return Decision(Mode.PROTECT, self._lookup_or(R), reinit, v)
        if self.mode == Mode.PROTECT:
            self.mode = self.resume
        if not p.use_lookup:
            reinit = not self.started
            self.mode = Mode.ESC
        elif ei_changed and self.started and p.relookup_on_ei_change:
            self.mode = Mode.LOOKUP
        elif self.mode == Mode.LOOKUP and self.ei > 0 and abs(R - self._target()) <= p.delta0:
            if p.arm_switch:
                self.armed = True
            else:
                self.mode, reinit = Mode.ESC, True
        elif (self.mode == Mode.ESC and p.delta1 is not None
              and abs(self._target() - R) > p.delta1):
            self.mode = Mode.LOOKUP
        self.started = True
        return Decision(self.mode, self._lookup_or(R), reinit, 0.0)

    def _target(self) -> float:
        return self.R_model if self.R_model is not None else self.table(self.ei)

    def _lookup_or(self, R: float) -> float:
        return self._target() if self.ei > 0 else R


#: The thesis text's switching (Algorithm 1, thesis 4.1 and 4.3.2). delta_1 = 1.5 m, the EI
#: debounce of 3 and the 0.1 m protection hysteresis are chosen: the thesis gives none of them.
ALGORITHM_1 = SupervisorParams(delta1=1.5, n_initial=7, ei_debounce=3,
                               relookup_on_ei_change=True, protect_hysteresis=0.1,
                               arm_switch=False)
