"""The lidar-esc plug-in: regulation metrics and the thesis-style plot for our default system.

It expects the instance names of ``scenarios/systems/loop.yaml`` (sensor, ei, esc, carrier).
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import BinaryIO

import numpy as np

from models.cost import cost_preset
from models.optimum import cost_resolution, plateau, true_optimum
from models.run_metrics import (
    ei_accuracy,
    regulation_metrics,
)
from models.sensor import SensorParams
from models.sensor_component import environment
from models.thesis_tables import ei_of_od

SENSOR_DEFAULTS = {"od": 0.0, "visibility_m": 0.0, "target": "wooden_door", "target_x": 10.0,
                   "layout": "", "reflectivity": 1.0}
RESPONSE_DEFAULTS = {"gain": 1.0, "exponent_shift": 0.0, "psd_limit_m": 4.9}


def _start(scenario, comp: str, var: str, default):
    """A variable's value at the start: the system's parameters, then the scenario's."""
    comps = scenario.system.components  # a box of several components has no 'sensor'
    value = comps[comp].parameters.get(var, default) if comp in comps else default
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
                          response_exponent_shift=float(r["exponent_shift"]),
                          psd_range_limit_m=float(r["psd_limit_m"]))
    try:
        return true_optimum(environment(**dict(sensor)), cost_preset(cost), sensor_params=params)
    except ValueError:  # an environment where nothing ever returns
        return None


@functools.lru_cache(maxsize=256)
def _plateau(sensor: tuple, response: tuple, cost: str) -> tuple[float, float] | None:
    """The ranges around the true optimum within one resolvable cost step of it (cached)."""
    opt = _true_optimum(sensor, response, cost)
    if opt is None:
        return None
    r = dict(response)
    params = SensorParams(response_gain=float(r["gain"]),
                          response_exponent_shift=float(r["exponent_shift"]),
                          psd_range_limit_m=float(r["psd_limit_m"]))
    c = cost_preset(cost)
    return plateau(environment(**dict(sensor)), c, opt, cost_resolution(c),
                   sensor_params=params)


def _window(sensor: tuple, response: tuple, cost: str) -> tuple[float, float] | None:
    """The ranges as good as the optimum: within 0.1 m of it, or on its plateau."""
    opt, flat = _true_optimum(sensor, response, cost), _plateau(sensor, response, cost)
    if opt is None or flat is None:
        return None
    return min(flat[0], opt.R - 0.1), max(flat[1], opt.R + 0.1)


# The columns the metrics and the plot read; a run that records fewer (--record) gets neither.
NEEDED = ("sensor.R", "sensor.valid", "sensor.I", "sensor.PN", "sensor.FOV", "esc.J",
          "esc.R_ref", "ei.EI")


def _missing(cols) -> list[str]:
    return [c for c in NEEDED if c not in cols]


def metrics(cols: dict[str, np.ndarray], scenario, applied: list) -> dict:
    if _missing(cols):
        return {"not_computed": f"the run did not record {', '.join(_missing(cols))}"}
    t = cols["time"]
    sensor = {k: _final(scenario, applied, "sensor", k, d) for k, d in SENSOR_DEFAULTS.items()}
    response = {k: _final(scenario, applied, "sensor", k, d)
                for k, d in RESPONSE_DEFAULTS.items()}
    cost = str(_final(scenario, applied, "esc", "cost", "deployed"))
    changes = [ev["t"] for ev in applied if any(k.startswith("sensor.") for k in ev["set"])]
    segment_start = max(changes) if changes else float(t[0])
    opt = window = None
    if not sensor["layout"]:  # one target: the optimum is defined; a corridor has none
        key = (tuple(sorted(sensor.items())), tuple(sorted(response.items())), cost)
        opt, window = _true_optimum(*key), _window(*key)
    # Every method is scored with the same per-scan cost of its features; esc.J is what the
    # ESC itself saw (a median of 3 for the deployed preset, which biases it low).
    I, PN, FOV = cols["sensor.I"], cols["sensor.PN"], cols["sensor.FOV"]
    J_scan = cost_preset(cost)(I, PN, FOV)
    out = regulation_metrics(t, cols["sensor.R"], cols["sensor.valid"], J_scan, I, PN, FOV,
                             segment_start, opt.R if opt else None, window)
    out["final_mean_esc_cost"] = regulation_metrics(
        t, cols["sensor.R"], cols["sensor.valid"], cols["esc.J"], I, PN, FOV)["final_mean_cost"]
    out.update(_from_handover(cols, J_scan))
    out["true_optimal_range_m"] = opt.R if opt else None
    out["true_optimal_cost"] = opt.J if opt else None
    out["plateau_lo_m"], out["plateau_hi_m"] = _plateau(*key) if opt else (None, None)
    true_ei = np.array([ei_of_od(o) for o in _od_timeline(scenario, applied, t)])
    out["ei_accuracy"] = ei_accuracy(cols["ei.EI"], true_ei)
    return out


def metrics_table(table, scenario, applied: list) -> dict:
    """``metrics`` from the run's results file, in memory flat in run length (the master
    calls this one when a plug-in has it; ``lidar_esc.metrics_table``)."""
    from lidar_esc.metrics_table import metrics_table as streamed

    return streamed(table, scenario, applied)


def plot_table(table, path: Path | BinaryIO, summary: dict) -> None:
    """``plot`` from the run's results file (``lidar_esc.metrics_table``)."""
    from lidar_esc.metrics_table import plot_table as streamed

    streamed(table, path, summary)


def _from_handover(cols: dict[str, np.ndarray], J: np.ndarray) -> dict:
    """The time the look-up first handed over to the ESC, and the settling times measured from
    then on (thesis Table 5.5 may count from there: the thesis does not say)."""
    t, mode = cols["time"], cols.get("esc.mode")
    esc = np.flatnonzero(mode == 1) if mode is not None else np.array([], dtype=int)
    if not len(esc):
        return dict.fromkeys(HANDOVER_KEYS)
    t0 = float(t[esc[0]])
    m = regulation_metrics(t, cols["sensor.R"], cols["sensor.valid"], J, cols["sensor.I"],
                           cols["sensor.PN"], cols["sensor.FOV"], segment_start=t0)
    return {"handover_time_s": t0, "handover_range_m": float(cols["sensor.R"][esc[0]]),
            "handover_ei": int(cols["ei.EI"][esc[0]]),
            "settling_from_handover_s": m["settling_time_trend_s"],
            "settling_from_handover_raw_s": m["settling_time_s"]}


# The hand-over's metrics: its time, range and the EI then (the look-up value it aimed at).
HANDOVER_KEYS = ("handover_time_s", "handover_range_m", "handover_ei",
                 "settling_from_handover_s", "settling_from_handover_raw_s")


# How a title names the ESC presets: the deployed one is the thesis's model-guided method.
METHOD_LABELS = {"thesis-deployed": "model-guided (thesis-deployed)",
                 "algorithm1": "model-guided (thesis Algorithm 1)",
                 "thesis-0.5s": "model-guided (updates every 0.5 s)",
                 "esc-only": "ESC-only (the robot's)",
                 "esc-only-measured": "ESC-only (the robot's, started at the measured range)",
                 "no-lookup": "ESC without look-up",
                 "improved": "improved (Newton ESC)"}


def _setting(summary: dict, ref: str, default):
    """A variable's start value from a summary's resolved scenario."""
    resolved = summary.get("scenario") or {}
    comp, var = ref.split(".", 1)
    value = ((resolved.get("components") or {}).get(comp) or {}).get("parameters", {}).get(
        var, default)
    return (resolved.get("parameters") or {}).get(ref, value)


def plot(cols: dict[str, np.ndarray], path: Path | BinaryIO, summary: dict,
         y_span: float | None = None) -> None:
    """The run plot from its columns and its summary.json (so a finished run can be plotted
    again from its folder): the title, the OD at each change, carrier y for a corridor.
    ``y_span``: carrier y's range over the whole run, when ``cols`` holds only some rows."""
    from lidar_esc.plotting import plot_run

    if _missing(cols):
        return
    od = _setting(summary, "sensor.od", 0.0)
    steps = [(ev["t"], float(ev["set"]["sensor.od"])) for ev in summary.get("applied") or []
             if "sensor.od" in ev["set"]]
    changes = [(t, f"OD {x:g}") for t, x in steps]
    ods = " -> ".join(f"{x:g}" for x in [float(od), *(x for _, x in steps)])
    layout = _setting(summary, "sensor.layout", "")
    method = str(_setting(summary, "esc.method", "thesis-deployed"))
    where = "a corridor" if layout else _setting(summary, "sensor.target", "wooden_door")
    title = f"{METHOD_LABELS.get(method, method)} on {where}, OD {ods}"
    description = ((summary.get("scenario") or {}).get("description") or "").strip()
    y = cols.get("carrier.y")
    if y_span is None:
        y_span = float(np.ptp(y)) if y is not None and len(y) > 1 else 0.0
    moves = y is not None and len(y) > 1 and y_span > 1e-6
    plot_run(cols["time"], cols["sensor.R"], cols["esc.R_ref"], cols["esc.J"], cols["ei.EI"],
             path, title=f"{description}\n{title}" if description else title, changes=changes,
             y=y if (layout or moves) else None)
