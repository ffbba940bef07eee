"""The lidar-esc plug-in: regulation metrics and the thesis-style plot for our default system.

It expects the instance names of ``scenarios/systems/loop.yaml`` (sensor, ei, esc, carrier).
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from models.cost import cost_preset
from models.optimum import true_optimum
from models.run_metrics import ei_accuracy, regulation_metrics
from models.sensor import SensorParams
from models.sensor_component import environment
from models.thesis_tables import ei_of_od

SENSOR_DEFAULTS = {"od": 0.0, "visibility_m": 0.0, "target": "wooden_door", "target_x": 10.0,
                   "layout": "", "reflectivity": 1.0}
RESPONSE_DEFAULTS = {"gain": 1.0, "exponent_shift": 0.0}


def _start(scenario, comp: str, var: str, default):
    """A variable's value at the start: the system's parameters, then the scenario's."""
    value = scenario.system.components[comp].parameters.get(var, default)
    return scenario.parameters.get((comp, var), value)


def _final(scenario, applied: list, comp: str, var: str, default):
    """Its value at the end: the start value, then every change the run applied."""
    value = _start(scenario, comp, var, default)
    for ev in applied:
        value = ev["set"].get(f"{comp}.{var}", value)
    return value


def _od_timeline(scenario, applied: list, t: np.ndarray) -> np.ndarray:
    """The OD each recorded row saw: a change applied before the step at t shows from the
    row after it (t + h) on."""
    od = np.full(len(t), float(_start(scenario, "sensor", "od", 0.0)))
    for ev in applied:
        if "sensor.od" in ev["set"]:
            od[t > ev["t"]] = float(ev["set"]["sensor.od"])
    return od


@functools.lru_cache(maxsize=256)
def _true_optimum(sensor: tuple, response: tuple, cost: str):
    """Cached: a sweep scores many runs in the same environment, and the search takes 0.4 s."""
    r = dict(response)
    params = SensorParams(response_gain=float(r["gain"]),
                          response_exponent_shift=float(r["exponent_shift"]))
    try:
        return true_optimum(environment(**dict(sensor)), cost_preset(cost), sensor_params=params)
    except ValueError:  # an environment where nothing ever returns
        return None


def metrics(cols: dict[str, np.ndarray], scenario, applied: list) -> dict:
    t = cols["time"]
    sensor = {k: _final(scenario, applied, "sensor", k, d) for k, d in SENSOR_DEFAULTS.items()}
    response = {k: _final(scenario, applied, "sensor", k, d)
                for k, d in RESPONSE_DEFAULTS.items()}
    cost = str(_final(scenario, applied, "esc", "cost", "deployed"))
    changes = [ev["t"] for ev in applied if any(k.startswith("sensor.") for k in ev["set"])]
    segment_start = max(changes) if changes else float(t[0])
    opt = None
    if not sensor["layout"]:  # one target: the optimum is defined; a corridor has none
        opt = _true_optimum(tuple(sorted(sensor.items())), tuple(sorted(response.items())), cost)
    # Every method is scored with the same per-scan cost of its features; esc.J is what the
    # ESC itself saw (a median of 3 for the deployed preset, which biases it low).
    I, PN, FOV = cols["sensor.I"], cols["sensor.PN"], cols["sensor.FOV"]
    J_scan = cost_preset(cost)(I, PN, FOV)
    out = regulation_metrics(t, cols["sensor.R"], cols["sensor.valid"], J_scan, I, PN, FOV,
                             segment_start, opt.R if opt else None)
    out["final_mean_esc_cost"] = regulation_metrics(
        t, cols["sensor.R"], cols["sensor.valid"], cols["esc.J"], I, PN, FOV)["final_mean_cost"]
    out["true_optimal_range_m"] = opt.R if opt else None
    out["true_optimal_cost"] = opt.J if opt else None
    true_ei = np.array([ei_of_od(o) for o in _od_timeline(scenario, applied, t)])
    out["ei_accuracy"] = ei_accuracy(cols["ei.EI"], true_ei)
    return out


def plot(cols: dict[str, np.ndarray], path: Path, scenario) -> None:
    from lidar_esc.plotting import plot_run

    method = _start(scenario, "esc", "method", "thesis-deployed")
    target = ("a corridor" if _start(scenario, "sensor", "layout", "")
              else _start(scenario, "sensor", "target", "wooden_door"))
    plot_run(cols["time"], cols["sensor.R"], cols["esc.R_ref"], cols["esc.J"], cols["ei.EI"],
             path, title=f"{method} on {target}")
