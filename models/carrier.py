"""Omni-wheel carrier (thesis 5.1.1, Fig. 5.6; thesis-facts).

Four omni wheels sit at the corners of a 260 mm square, their rollers at 45 degrees (phi = 45,
so the wheels are orthogonal). Body velocity commands map to wheel speeds through the inverse
kinematics; each wheel follows its command through a first-order motor lag, discretized once
with python-control (zero-order hold); the forward kinematics (pseudo-inverse) map the wheel
speeds back to the body twist, which is integrated into the pose x, y, heading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from models.stateful import Stateful


@dataclass(frozen=True)
class CarrierParams:
    side_m: float = 0.26  # thesis 5.1.1: each side 260 mm
    # An unknown: the thesis says four PID loops make the wheels track their commands
    # (5.1.1) but gives no time constant for them. 0.12 s is a chosen value, not a sourced
    # one, and the reproduction does not band it.
    motor_tau_s: tuple[float, float, float, float] = (0.12, 0.12, 0.12, 0.12)
    v_max: float = 1.2  # m/s, thesis 5.1.1 and the robot's code (thesis-facts)
    w_max: float = 5.3  # rad/s, thesis 5.1.1 and the robot's code (thesis-facts)
    substep_s: float = 0.01  # numerical: the carrier's integration step inside one macro step

    @property
    def arm_m(self) -> float:
        """Distance from the centre to each wheel."""
        return self.side_m / math.sqrt(2.0)

    def check_state(self) -> None:
        """A restored state's parameters in range: the sub-step bounds a step's work."""
        numbers = {"side_m": self.side_m, "v_max": self.v_max, "w_max": self.w_max,
                   **{f"motor_tau_s[{i}]": t for i, t in enumerate(self.motor_tau_s)}}
        if len(self.motor_tau_s) != 4 or not all(
                isinstance(v, float | int) and math.isfinite(v) and v > 0
                for v in numbers.values()):
            raise ValueError(f"carrier parameters out of range: {numbers}")
        if not (isinstance(self.substep_s, float | int) and 1e-4 <= self.substep_s <= 0.1):
            raise ValueError(f"carrier substep_s={self.substep_s!r} is outside [1e-4, 0.1] s")


def wheel_matrix(arm: float) -> np.ndarray:
    """Inverse kinematics: wheel rim speeds = M @ (vx, vy, wz), body frame (Fig. 5.6).

    The wheels sit at 45, 135, 225 and 315 degrees around the centre, where every sine and
    cosine is +-sqrt(1/2): one float for all of them keeps the four wheels exactly symmetric
    (sin and cos of the four angles differ in their last bits, which turned a carrier driven
    straight by about 1e-17 rad a step)."""
    r = math.sqrt(0.5)
    sin, cos = np.array([r, r, -r, -r]), np.array([r, -r, -r, r])
    return np.column_stack((-sin, cos, np.full(4, arm)))


def forward_matrix(M: np.ndarray) -> np.ndarray:
    """Forward kinematics, the pseudo-inverse of M: M's columns are orthogonal, so it is each
    column over its squared norm (M^T M is diagonal), with M's exact symmetry: a pure
    translation gives an angular speed of exactly 0."""
    return M.T / (M * M).sum(axis=0)[:, None]


def motor_lag(tau: float, h: float) -> tuple[float, float]:
    """ZOH discretization of 1 / (tau s + 1): w[n+1] = A w[n] + B u[n], in closed form
    (A = e^(-h/tau), B = 1 - A); tests check it against python-control's c2d."""
    a = math.exp(-h / tau)
    return a, 1.0 - a


class OmniCarrier(Stateful):
    """Pose and wheel-speed state; ``step`` integrates over any dt with fixed internal sub-steps."""

    DERIVED = ("_floats",)  # models.stateful: the lags and _Minv as floats, taken once
    _floats: tuple | None = None

    def __init__(self, params: CarrierParams | None = None, x: float = 0.0, y: float = 0.0,
                 heading: float = 0.0) -> None:
        self.params = p = params or CarrierParams()
        self._M = wheel_matrix(p.arm_m)
        self._Minv = forward_matrix(self._M)
        lags = [motor_lag(t, p.substep_s) for t in p.motor_tau_s]
        self._A = np.array([a for a, _ in lags])
        self._B = np.array([b for _, b in lags])
        self.x, self.y, self.heading = x, y, heading
        self.wheels = np.zeros(4)

    def saturate(self, vx: float, vy: float, wz: float) -> tuple[float, float, float]:
        """Speed limits: |v| <= v_max (scaling the planar velocity), |wz| <= w_max."""
        p = self.params
        speed = math.hypot(vx, vy)
        scale = min(1.0, p.v_max / speed) if speed > 0.0 else 1.0
        return vx * scale, vy * scale, min(max(wz, -p.w_max), p.w_max)

    @property
    def twist(self) -> np.ndarray:
        """Body-frame (vx, vy, wz) from the wheel speeds."""
        return self._Minv @ self.wheels

    def step(self, vx: float, vy: float, wz: float, dt: float) -> None:
        """Integrate over dt in fixed sub-steps. The sub-steps run on plain floats: numpy's
        call overhead on 4-vectors was most of the carrier's time. Each value is the one the
        array form gives: the lag is the same multiply-add per wheel, and the twist sums
        ``_Minv @ wheels`` as OpenBLAS's dgemv does for 4 columns, the even and odd products
        apart, then together (``tests/test_fast_paths.py``)."""
        h = self.params.substep_s
        n = max(1, round(dt / h))
        t0, t1, t2, t3 = (self._M @ np.array(self.saturate(vx, vy, wz))).tolist()
        if self._floats is None:
            self._floats = (*self._A.tolist(), *self._B.tolist(), *self._Minv.tolist())
        a0, a1, a2, a3, b0, b1, b2, b3, (m0, m1, m2, m3), (n0, n1, n2, n3), \
            (k0, k1, k2, k3) = self._floats
        w0, w1, w2, w3 = self.wheels.tolist()
        x, y, heading = self.x, self.y, self.heading
        step = dt / n
        for _ in range(n):
            w0, w1, w2, w3 = a0 * w0 + b0 * t0, a1 * w1 + b1 * t1, a2 * w2 + b2 * t2, \
                a3 * w3 + b3 * t3
            bx = (m0 * w0 + m2 * w2) + (m1 * w1 + m3 * w3)
            by = (n0 * w0 + n2 * w2) + (n1 * w1 + n3 * w3)
            bw = (k0 * w0 + k2 * w2) + (k1 * w1 + k3 * w3)
            c, s = math.cos(heading), math.sin(heading)
            x += (bx * c - by * s) * step
            y += (bx * s + by * c) * step
            heading += bw * step
        self.wheels = np.array([w0, w1, w2, w3])
        self.x, self.y, self.heading = x, y, heading
