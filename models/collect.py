"""The thesis's data-collection experiment (thesis 5.2): move out slowly, record every scan."""

from __future__ import annotations

import numpy as np

from models.carrier import OmniCarrier
from models.environment import Environment
from models.features import scan_features
from models.sensor import LidarSensor, SensorParams
from models.speed_controller import heading_hold

COLUMNS = ("od", "target", "R", "I", "beta", "PN", "FOV", "valid")
TARGET_X = 10.0


def collect(od: float, target: str = "wooden_door", seed: int = 0, start_m: float = 0.5,
            speed_mps: float = 0.05, dt: float = 0.1, max_m: float = 6.0,
            vanish_scans: int = 20, visibility_m: float = float("inf"),
            sensor_params: SensorParams | None = None) -> list[dict]:
    """Scans from ``start_m`` outward until ``vanish_scans`` consecutive scans return nothing."""
    env = Environment.wall(TARGET_X, target, od=od, visibility_m=visibility_m)
    sensor = LidarSensor(sensor_params, seed=seed)
    carrier = OmniCarrier(x=TARGET_X - start_m)
    rows, empty = [], 0
    while TARGET_X - carrier.x <= max_m and empty < vanish_scans:
        f = scan_features(sensor.scan(carrier.x, carrier.y, carrier.heading, env))
        rows.append({"od": od, "target": target, **f.as_dict(), "D": TARGET_X - carrier.x})
        empty = 0 if f.valid else empty + 1
        carrier.step(-speed_mps, 0.0, heading_hold(carrier.heading), dt)
    return rows


def valid_arrays(rows: list[dict], keys=("R", "I", "PN")) -> tuple[np.ndarray, ...]:
    """Columns of the scans that returned something (a scan with no return has no range)."""
    kept = [r for r in rows if r["valid"]]
    return tuple(np.array([r[k] for r in kept], dtype=float) for k in keys)
