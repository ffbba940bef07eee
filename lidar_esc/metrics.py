"""The lidar-esc plug-in: regulation metrics and the thesis-style plot for our default system.

It expects the instance names of ``scenarios/systems/loop.yaml`` (sensor, ei, esc, carrier).
"""

from __future__ import annotations

import functools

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


def _value(scenario, comp: str, var: str, default, at: float | None = None):
    """A variable's value from the system, the scenario and events up to time ``at``."""
    value = scenario.system.components[comp].parameters.get(var, default)
    value = scenario.parameters.get((comp, var), value)
    for ev in scenario.events:
        if (comp, var) in ev.values and (at is None or ev.t <= at + 1e-9):
            value = ev.values[(comp, var)]
    return value


def _od_timeline(scenario, t: np.ndarray) -> np.ndarray:
    od = np.full(len(t), float(_value(scenario, "sensor", "od", 0.0, at=-1.0)))
    for ev in scenario.events:
        if ("sensor", "od") in ev.values:
            od[t > ev.t + 1e-9] = float(ev.values[("sensor", "od")])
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


def metrics(cols: dict[str, np.ndarray], scenario) -> dict:
    t = cols["time"]
    sensor = {k: _value(scenario, "sensor", k, d) for k, d in SENSOR_DEFAULTS.items()}
    response = {k: _value(scenario, "sensor", k, d) for k, d in RESPONSE_DEFAULTS.items()}
    cost = str(_value(scenario, "esc", "cost", "deployed"))
    changes = [ev.t for ev in scenario.events if any(c == "sensor" for c, _ in ev.values)]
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
    true_ei = np.array([ei_of_od(o) for o in _od_timeline(scenario, t)])
    out["ei_accuracy"] = ei_accuracy(cols["ei.EI"], true_ei)
    return out


def plot(cols: dict[str, np.ndarray], path, scenario) -> None:
    from lidar_esc.plotting import plot_run

    method = _value(scenario, "esc", "method", "thesis-deployed")
    target = ("a corridor" if _value(scenario, "sensor", "layout", "")
              else _value(scenario, "sensor", "target", "wooden_door"))
    plot_run(cols["time"], cols["sensor.R"], cols["esc.R_ref"], cols["esc.J"], cols["ei.EI"],
             path, title=f"{method} on {target}")
