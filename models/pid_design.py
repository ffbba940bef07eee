"""Design and verification of the range loop with python-control.

The loop from the carrier's x velocity command v to the range error e = R - R_ref:
R = D - x, x' = v_actual and v_actual = v / (tau s + 1), so e responds to v through
G(s) = 1 / (s (tau s + 1)) with negative feedback, plus the scan's sampling delay.
"""

from __future__ import annotations

from dataclasses import dataclass

import control

from models.carrier import CarrierParams
from models.speed_controller import PIDParams


def range_plant(tau: float, dt: float) -> control.TransferFunction:
    """Discrete plant v -> R (negated), ZOH at the controller rate, with one sample of delay."""
    G = control.tf([1.0], [tau, 1.0, 0.0])
    Gd = control.c2d(G, dt, method="zoh")
    z = control.tf([1.0, 0.0], [1.0], dt)
    return Gd / z  # the scan used at step k was taken one step earlier


def pid_controller(p: PIDParams) -> control.TransferFunction:
    """The discrete PID of ``DiscretePID`` (backward-Euler integral and filtered derivative)."""
    z = control.tf([1.0, 0.0], [1.0], p.dt)
    integral = p.dt * z / (z - 1)
    alpha = p.dt / (p.tf + p.dt)
    derivative = (1 - 1 / z) / p.dt * alpha / (1 - (1 - alpha) / z)
    return p.kp + p.ki * integral + p.kd * derivative


@dataclass(frozen=True)
class LoopMargins:
    gain_margin_db: float
    phase_margin_deg: float
    crossover_rad_s: float


def open_loop(p: PIDParams, carrier: CarrierParams | None = None) -> control.TransferFunction:
    carrier = carrier or CarrierParams()
    return pid_controller(p) * range_plant(carrier.motor_tau_s[0], p.dt)


def loop_margins(p: PIDParams, carrier: CarrierParams | None = None) -> LoopMargins:
    gm, pm, _, wc = control.margin(open_loop(p, carrier))
    gm_db = float(control.mag2db(gm)) if gm and gm != float("inf") else float("inf")
    return LoopMargins(gain_margin_db=gm_db, phase_margin_deg=float(pm), crossover_rad_s=float(wc))


def design_pid(min_pm_deg: float = 60.0, min_gm_db: float = 10.0, max_overshoot: float = 1.0,
               carrier: CarrierParams | None = None) -> PIDParams:
    """The fastest PID on a gain grid that meets the margin and overshoot specs.

    The plant already integrates, so the integral gain only has to remove offsets (a bias in
    the carrier's velocity); a small one avoids the overshoot and slow tail a large one adds.
    Overshoot is held to 1 %: the optimum often sits 0.1 m below the 4.8 m protection limit.
    """
    best: tuple[float, PIDParams] | None = None
    for kp in (0.6, 0.8, 1.0, 1.2, 1.5, 1.8, 2.2):
        for kd in (0.0, 0.05, 0.1, 0.2):
            for ki in (0.01, 0.02, 0.05):
                p = PIDParams(kp=kp, ki=ki, kd=kd)
                best = _better(best, p, carrier, min_pm_deg, min_gm_db, max_overshoot)
    if best is None:
        raise ValueError("no PID on the grid meets the specs")
    return best[1]


def _better(best, p: PIDParams, carrier, min_pm_deg, min_gm_db, max_overshoot):
    """``best`` or (settling time, p), whichever settles faster within the specs."""
    m = loop_margins(p, carrier)
    if m.phase_margin_deg < min_pm_deg or m.gain_margin_db < min_gm_db:
        return best
    info = control.step_info(closed_loop(p, carrier))
    if info["Overshoot"] > max_overshoot:
        return best
    if best is None or info["SettlingTime"] < best[0]:
        return (info["SettlingTime"], p)
    return best


def closed_loop(p: PIDParams, carrier: CarrierParams | None = None) -> control.TransferFunction:
    return control.feedback(open_loop(p, carrier), 1)
