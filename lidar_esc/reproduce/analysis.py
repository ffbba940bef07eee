"""Tables and checks of the reproduction, computed from the run directories."""

from __future__ import annotations

import csv
import functools
import json
from pathlib import Path

import numpy as np

from lidar_esc.reproduce.runs import RunSpec
from models.cost import cost_preset
from models.optimum import true_optimum
from models.run_metrics import stays_within
from models.sensor_component import environment


def summary(spec: RunSpec, root: Path) -> dict:
    return json.loads((spec.directory(root) / "summary.json").read_text())


def columns(spec: RunSpec, root: Path, names: list[str]) -> dict[str, np.ndarray]:
    with open(spec.directory(root) / "results.csv") as fh:
        reader = csv.reader(fh)
        header = next(reader)
        data = np.array(list(reader), dtype=float)
    return {n: data[:, header.index(n)] for n in names}


def metric(specs, root: Path, name: str, **where) -> list[float]:
    """One metric over the runs matching ``where`` (None counts as never: inf)."""
    out = []
    for s in specs:
        if all(getattr(s, k) == v for k, v in where.items()):
            value = summary(s, root)["metrics"].get(name)
            out.append(np.inf if value is None else float(value))
    return out


def median_range(values: list[float], fmt: str = "{:.1f}") -> str:
    if not values:
        return "-"
    med, lo, hi = np.median(values), np.min(values), np.max(values)

    def f(v):
        return "never" if not np.isfinite(v) else fmt.format(v)

    return f"{f(med)} ({f(lo)} to {f(hi)})"


@functools.lru_cache(maxsize=64)
def _optimum(od: float, target: str) -> float:
    """The true optimal range on the calibrated plant (every run at this OD asks the same)."""
    return true_optimum(environment(od, 0.0, target, 10.0), cost_preset("deployed")).R


def reconvergence(spec: RunSpec, root: Path, steps) -> list[float]:
    """Seconds after each (time, OD) step until R stays within 0.1 m of that OD's true
    optimum; the last step lasts to the end of the run."""
    cols = columns(spec, root, ["time", "sensor.R", "sensor.valid"])
    t, R, ok = cols["time"], cols["sensor.R"], cols["sensor.valid"] > 0
    end = float(t[-1])
    out = []
    for i, (t0, od) in enumerate(steps):
        t1 = steps[i + 1][0] if i + 1 < len(steps) else end
        opt = _optimum(od, spec.target)
        m = ok & (t > t0) & (t <= t1)
        hit = stays_within(t[m], R[m], opt, 0.1)
        out.append(np.inf if hit is None else hit - t0)
    return out


def median(values: list[float]) -> float:
    """Median over seeds; a run that never got there is inf (and an empty list is nan)."""
    return float(np.median(values)) if len(values) else float("nan")


def switch_range(spec: RunSpec, root: Path) -> float:
    """The measured range when the run first entered ESC mode (nan if it never did)."""
    cols = columns(spec, root, ["sensor.R", "esc.mode"])
    esc = np.flatnonzero(cols["esc.mode"] == 1)
    return float(cols["sensor.R"][esc[0]]) if len(esc) else float("nan")


def expected_cost(od: float, D: float, target: str = "wooden_door", cost: str = "deployed",
                  **sensor) -> float:
    """The cost of the noise-free calibrated sensor at distance D from the target."""
    from models.optimum import expected_features
    from models.sensor import LidarSensor

    env = environment(od, 0.0, target, 10.0, **sensor)
    e = expected_features(LidarSensor(), D, env)
    return float(cost_preset(cost)(e.I, e.PN, e.FOV))


def fmt(value: float, spec: str = "{:.1f}") -> str:
    return "never" if value == np.inf else "-" if value != value else spec.format(value)


def switch_time(spec: RunSpec, root: Path) -> float:
    """The time the run first entered ESC mode (inf if it never did)."""
    cols = columns(spec, root, ["time", "esc.mode"])
    esc = np.flatnonzero(cols["esc.mode"] == 1)
    return float(cols["time"][esc[0]]) if len(esc) else float("inf")
