"""The true optimum: dense search of J on the noiseless sensor model."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.cost import Cost
from models.environment import Environment
from models.features import fov
from models.sensor import LidarSensor, SensorParams


@dataclass(frozen=True)
class ExpectedFeatures:
    R: float
    I: float
    PN: float
    FOV: float


def expected_features(sensor: LidarSensor, D: float, env: Environment, y: float = 0.0,
                      heading: float = 0.0) -> ExpectedFeatures:
    """Noise-free features at distance D from a target whose surface is at x = 0 + D."""
    x_target = env.segments[0].x if env.segments else 0.0
    p, o = sensor.expected_returns(x_target - D, y, heading, env)
    pn = float(p.sum())
    if pn <= 1e-9:
        return ExpectedFeatures(0.0, 0.0, 0.0, 0.0)
    R = float((p * o.ranges).sum() / pn)
    intensity = float((p * o.observed).sum() / pn)
    return ExpectedFeatures(R=R, I=intensity, PN=pn, FOV=float(fov(R, pn)))


def features_along(sensor: LidarSensor, Ds: np.ndarray, env: Environment, y: float = 0.0,
                   heading: float = 0.0) -> list[ExpectedFeatures]:
    """``expected_features`` at each distance of ``Ds``, the same values, as one array
    computation where the sensor's optics allow it (``LidarSensor.expected_returns_grid``)."""
    x_target = env.segments[0].x if env.segments else 0.0
    grid = sensor.expected_returns_grid(x_target - np.asarray(Ds, dtype=float), y, heading, env)
    if grid is None:
        return [expected_features(sensor, float(D), env, y, heading) for D in Ds]
    p, o = grid
    shape = p.shape
    pns = p.sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):  # rows with no return are not kept
        Rs = (p * o.ranges.reshape(shape)).sum(axis=1) / pns
        Is = (p * o.observed.reshape(shape)).sum(axis=1) / pns
    return [ExpectedFeatures(R=R, I=i, PN=pn, FOV=float(fov(R, pn))) if pn > 1e-9 else
            ExpectedFeatures(0.0, 0.0, 0.0, 0.0)
            for pn, R, i in zip(pns.tolist(), Rs.tolist(), Is.tolist(), strict=True)]


@dataclass(frozen=True)
class TrueOptimum:
    R: float  # optimal measured range (m)
    D: float  # optimal distance to the target surface (m)
    J: float


#: The largest range the loop holds: the robot's protection limit, 4.8 m (twist.py line 105).
#: (The thesis text's R_max = 4.7 m would put the optimum of every cost still falling there,
#: OD 0, short of where the robot's code, which does not project, holds the carrier.)
R_HOLD_MAX = 4.8


def true_optimum(env: Environment, cost: Cost, r_min: float = 0.5, r_max: float = R_HOLD_MAX,
                 sensor_params: SensorParams | None = None, step_m: float = 0.002,
                 y: float = 0.0) -> TrueOptimum:
    """argmin of J over ranges in [r_min, r_max], on a grid of ``step_m`` then refined."""
    sensor = LidarSensor(sensor_params)

    def scan_grid(Ds: np.ndarray) -> tuple[float, float, float]:
        best = (np.inf, 0.0, 0.0)
        for D, e in zip(Ds, features_along(sensor, Ds, env, y), strict=True):
            if e.PN <= 0.0 or not r_min <= e.R <= r_max:
                continue
            J = float(cost(e.I, e.PN, e.FOV))
            if J < best[0]:
                best = (J, e.R, float(D))
        return best

    J, R, D = scan_grid(np.arange(r_min * 0.98, r_max + step_m, step_m))
    if not np.isfinite(J):
        raise ValueError("no range in [r_min, r_max] returns any point")
    J, R, D = scan_grid(np.linspace(D - step_m, D + step_m, 41))
    return TrueOptimum(R=R, D=D, J=J)


def cost_resolution(cost: Cost, intensity_step: float = 100.0, beams: int = 20) -> float:
    """The smallest change of J a scan resolves near I*: one driver step on one of the 20 beams
    (n301n_lidar.cpp's steps of 100) moves the scan's mean intensity by step / beams
    (prc_pub.cpp), which moves J by w_I (step / beams)^2 at I = I* (thesis Eq. 3.2)."""
    return cost.weights[0] * (intensity_step / beams) ** 2


def plateau(env: Environment, cost: Cost, opt: TrueOptimum, tol: float,
            sensor_params: SensorParams | None = None, r_min: float = 0.5,
            r_max: float = R_HOLD_MAX, step_m: float = 0.005, y: float = 0.0
            ) -> tuple[float, float]:
    """The measured ranges around the optimum over which the noise-free J stays within ``tol``
    of J*: where the cost is flat, every range of it is as good as the optimum to a scan."""
    sensor = LidarSensor(sensor_params)
    Ds = np.arange(max(opt.D - 2.0, 0.05), opt.D + 2.0, step_m)
    feats = features_along(sensor, Ds, env, y)
    R = np.array([e.R for e in feats])
    ok = np.array([e.PN > 0.0 and r_min <= e.R <= r_max
                   and float(cost(e.I, e.PN, e.FOV)) <= opt.J + tol for e in feats])
    i = int(np.argmin(np.abs(Ds - opt.D)))
    lo = hi = i
    while lo > 0 and ok[lo - 1]:
        lo -= 1
    while hi < len(ok) - 1 and ok[hi + 1]:
        hi += 1
    return float(min(R[lo], opt.R)), float(max(R[hi], opt.R))
