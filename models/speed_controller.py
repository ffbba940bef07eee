"""Speed controllers (thesis 4.3.3): the deployed scheduled law and a designed discrete PID.

Sign convention (thesis-facts): e = R - R_ref and positive x velocity moves the carrier toward
the target, so a positive error drives forward.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from models.rate import Every
from models.stateful import Stateful
from models.supervisor import Mode


def heading_hold(heading: float) -> float:
    """thesis-facts: angular z = -sin(heading / 2)."""
    return -math.sin(heading / 2.0)


Schedule = tuple[tuple[float, float], ...]
# The robot's deployed speed node (Model-guided ESC/src/twist.py, callback_Rd, lines 127-137):
# in ESC mode no branch at all for |u| >= 1.2, so the carrier keeps its last speed there.
_ESC_SCHEDULE: Schedule = ((0.01, 0.0), (0.15, 2.0), (0.4, 1.0), (0.8, 0.5), (1.2, 0.2))
_LOOKUP_SCHEDULE: Schedule = ((0.4, 1.0), (0.8, 0.5), (math.inf, 0.1))  # lines 116-121
# The robot's ESC-only speed node (its ESC_only/twist.py, lines 116-126): other bounds, and the
# same missing branch for |u| >= 1.2.
_ESC_ONLY_SCHEDULE: Schedule = ((0.01, 0.0), (0.15, 2.0), (0.3, 1.0), (0.6, 0.5), (1.2, 0.2))


def _scheduled(u: float, schedule: Schedule) -> float | None:
    """factor * u for the first bound above |u|; None when |u| is beyond every bound."""
    for bound, factor in schedule:
        if abs(u) < bound:
            return factor * u
    return None


@dataclass(frozen=True)
class DeployedLawParams:
    kp: float = 0.15
    ks: float = 0.15  # on (e + e_prev)
    kd: float = 0.2  # on (e - e_prev)
    esc_schedule: Schedule = _ESC_SCHEDULE
    # The robot runs its speed law once per R_d message (twist.py callback_Rd), and controllers.py
    # sends one R_d per pred.py message, which comes after every 3rd scan with a return (pred.py
    # line 42; prc_pub.cpp line 51 publishes nothing for a scan without one, so a return is a
    # measured R > 0). Between messages, and on a scan with no return, twist.py re-sends its
    # last command (its 3 Hz loop, lines 158-160). None: the law runs on a free ``period`` timer.
    scans_per_message: int | None = 3
    period: float = 0.3  # s, the free timer of scans_per_message=None (about 3 Hz)
    # twist.py line 102: an error within this sets the speed to 0 before the branches (a branch
    # that sets none, |u| >= 1.2 in ESC mode, leaves it at 0).
    zero_error: float = 0.01
    # twist.py lines 112-114: in look-up mode an error within delta0 stops the carrier (the
    # supervisor hands over to the ESC at the next message).
    lookup_stop: float | None = 0.4
    # The robot keeps its error history through protection (err_last = err runs first in every
    # callback_Rd, lines 100-101) and starts from the protection speed, which a missing branch
    # then holds. False: the law restarts from rest after protection.
    keep_through_protection: bool = True


class DeployedSpeedLaw(Stateful):
    """u = 0.15 e + 0.15 (e + e_prev) + 0.2 (e - e_prev), gain-scheduled by mode (thesis-facts),
    evaluated once per R_d message (``due``) and held in between."""

    def __init__(self, params: DeployedLawParams | None = None) -> None:
        self.params = params or DeployedLawParams()
        self.reset()

    def reset(self) -> None:
        self.e_prev = 0.0
        self.rate = Every(self.params.period)
        self.returns = 0
        self.v = 0.0

    def due(self, R: float, dt: float) -> bool:
        """True when the law runs this scan: an R_d message, or the free timer's tick."""
        n = self.params.scans_per_message
        if n is None:
            return self.rate.tick(dt)
        if R <= 0.0:  # no return: prc_pub.cpp publishes nothing, so nothing follows
            return False
        self.returns += 1
        if self.returns < n:
            return False
        self.returns = 0
        return True

    def step(self, e: float, mode: Mode, dt: float | None = None) -> float:
        """One evaluation of the law (its caller decides when: ``due``)."""
        p = self.params
        u = p.kp * e + p.ks * (e + self.e_prev) + p.kd * (e - self.e_prev)
        self.e_prev = e
        if abs(e) <= p.zero_error:
            self.v = 0.0
        if mode == Mode.LOOKUP and p.lookup_stop is not None and abs(e) <= p.lookup_stop:
            self.v = 0.0
            return self.v
        v = _scheduled(u, p.esc_schedule if mode == Mode.ESC else _LOOKUP_SCHEDULE)
        self.v = self.v if v is None else v
        return self.v

    def override(self, e: float, v: float, dt: float | None = None) -> None:
        """Protection sets the speed; the law keeps its error history (the robot) or
        restarts."""
        if not self.params.keep_through_protection:
            self.reset()
            return
        self.e_prev = e
        self.v = v


@dataclass(frozen=True)
class PIDParams:
    """Gains designed by ``models.pid_design.design_pid`` on the carrier model."""

    kp: float = 1.8
    ki: float = 0.01
    kd: float = 0.1
    tf: float = 0.2  # derivative filter time constant (s)
    u_max: float = 1.2  # m/s, the carrier's speed limit
    dt: float = 0.1


class DiscretePID(Stateful):
    """Discrete PID: filtered derivative, output saturation, conditional-integration anti-windup.

    The integrator holds while the output is saturated and the error would drive it further
    into saturation. (Back-calculation was tried first: with a proportional-dominant law it
    stores v - kp e during a long saturated approach, which then pushes the wrong way.)
    """

    def __init__(self, params: PIDParams | None = None) -> None:
        self.params = params or PIDParams()
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0
        self.d_state = 0.0
        self.e_prev: float | None = None

    def override(self, e: float, v: float, dt: float) -> None:
        self.reset()

    def due(self, R: float, dt: float) -> bool:
        return True  # every scan

    def step(self, e: float, mode: Mode = Mode.ESC, dt: float | None = None) -> float:
        p = self.params
        dt = p.dt if dt is None else dt
        de = 0.0 if self.e_prev is None else (e - self.e_prev) / dt
        self.e_prev = e
        alpha = dt / (p.tf + dt)  # backward-Euler first-order filter on the derivative
        self.d_state += alpha * (de - self.d_state)
        u = p.kp * e + p.ki * self.integral + p.kd * self.d_state
        v = min(max(u, -p.u_max), p.u_max)
        if v == u or (u > v) != (e > 0):
            self.integral += dt * e
        return v


CONTROLLERS = ("thesis-deployed", "thesis-esc-only", "pid")


def speed_law(controller: str) -> DeployedSpeedLaw | DiscretePID:
    if controller == "thesis-deployed":
        return DeployedSpeedLaw()
    if controller == "thesis-esc-only":
        # ESC_only/twist.py: its look-up branch (lines 106-111) is never reached, as its
        # callback2 hands every first message to the ESC (lines 71-73).
        return DeployedSpeedLaw(DeployedLawParams(esc_schedule=_ESC_ONLY_SCHEDULE,
                                                  lookup_stop=None))
    return DiscretePID()


class CarrierCommand(Stateful):
    """What the carrier is told: the speed law, the protection override, Experiment II's
    lateral motion (held while the ESC component says so) and the heading hold."""

    def __init__(self, controller: str = "thesis-deployed", lateral_speed_mps: float = 0.0) -> None:
        self.controller = ""
        self.configure(controller, lateral_speed_mps)

    def configure(self, controller: str, lateral_speed_mps: float) -> None:
        """Take the tunable settings; a new controller starts its law afresh."""
        if controller not in CONTROLLERS:
            valid = ", ".join(CONTROLLERS)
            raise ValueError(f"unknown controller {controller!r}; valid: {valid}")
        if controller != self.controller:
            self.controller, self.law = controller, speed_law(controller)
            self.last = (0.0, 0.0, 0.0)  # twist.py starts from a zero Twist()
        self.lateral_speed_mps = lateral_speed_mps

    def step(self, R: float, R_ref: float, mode: Mode, v_protect: float, hold_lateral: bool,
             heading: float, dt: float) -> tuple[float, float, float]:
        if not self.law.due(R, dt):
            # The robot re-sends its last command (after a protection message, its protection
            # speed); our supervisors' protection, blind too, drives at every scan.
            if mode == Mode.PROTECT:
                self.last = (v_protect, 0.0, self.last[2])
            return self.last
        if mode == Mode.PROTECT:
            # Protection overrides the law; the robot's keeps its history, ours restart
            # afterwards instead of resuming from state stale by the whole episode.
            self.law.override(R - R_ref, v_protect, dt)
            v_x = v_protect
        else:
            v_x = self.law.step(R - R_ref, mode, dt)
        v_y = 0.0 if hold_lateral or mode == Mode.PROTECT else self.lateral_speed_mps
        self.last = (v_x, v_y, heading_hold(heading))
        return self.last
