"""The lidar-esc live view (``lidar-esc live``): the loop's plots, its main controls and a top
view of the scene, registered in pyproject.toml as the ``cosim.live`` plug-in ``lidar-esc``.

The top view is a view, not the sensor's scan: the sensor component reports only scan
features (R, I, PN, ...), so each beam is recomputed here from the carrier's recorded pose and
the scenario's current environment with the sensor model's noise-free optics
(``models.sensor.LidarSensor.expected_returns``): a beam is drawn as a return where its return
probability is at least one half. It expects the instance names of
``scenarios/systems/loop.yaml``; without a carrier pose it draws nothing.
"""

from __future__ import annotations

import functools
import math

from lidar_esc.plotting import EI_COLOURS
from models.cost import COST_PRESETS
from models.materials import MATERIALS
from models.model_guided import ESC_PRESETS
from models.sensor import LidarSensor, SensorParams
from models.sensor_component import environment
from models.supervisor import Mode

MATERIAL_COLOURS = {"wooden_door": "#8b5a2b", "white_paper": "#fdfdfd", "white_wall": "#d9d9d9",
                    "matte_metal": "#8c9aa6", "smooth_metal": "#3f6e9a",
                    "wood_wall_mix": "#c4a27a"}
RETURN, MISS, NOTHING = "#2e8b57", "#d62728", "#9aa5b1"
OD_SHOWN = 4.0  # the slider's end: beyond OD 4 no scan returns beyond 0.5 m (README)
VISIBILITY_SHOWN_M = 50.0  # the slider's end; 0 is clear air
REFLECTIVITY_SHOWN = 3.0
POSE = ("carrier.x", "carrier.y", "carrier.heading")


def panels(scenario) -> list[dict]:
    """R with R_ref, J, I, PN, the EI as a colour band and the mode (thesis Figs. 5.11 to
    5.16 show R, R_ref, J and the EI band)."""
    return [
        {"title": "range (m)", "series": [
            {"ref": "sensor.R", "label": "R (measured)", "color": "#5aa9e6"},
            {"ref": "esc.R_ref", "label": "R_ref", "color": "#08306b"}]},
        # J stays 0, its start value, until the ESC's first cost (lidar_esc.plotting).
        {"title": "cost J (1)", "series": [{"ref": "esc.J", "label": "J", "color": "#ff7f0e",
                                            "hide_start": True}]},
        {"title": "intensity I (1)", "series": [{"ref": "sensor.I", "label": "I",
                                                 "color": "#9467bd"}]},
        {"title": "points PN (1)", "series": [{"ref": "sensor.PN", "label": "PN",
                                               "color": "#2ca02c"}]},
        {"title": "EI", "band": "ei.EI", "colors": {str(k): v for k, v in EI_COLOURS.items()}},
        {"title": "mode", "shape": "hv", "series": [{"ref": "esc.mode", "label": "mode",
                                                     "color": "#444444"}],
         "ticks": {str(int(m)): m.name.lower() for m in Mode}},
    ]


def controls(scenario) -> list[dict]:
    """OD, visibility, the target (unless a layout sets the targets), the ESC method and the
    cost, each with its valid choices from the models."""
    layout = _start(scenario, "sensor", "layout", "")
    return [
        {"ref": "sensor.od", "label": "OD (ND filter)", "min": 0.0, "max": OD_SHOWN,
         "step": 0.05},
        {"ref": "sensor.visibility_m", "label": "visibility (m, 0 clear)", "min": 0.0,
         "max": VISIBILITY_SHOWN_M, "step": 0.5},
        {"ref": "sensor.target", "label": "target", "choices": list(MATERIALS),
         "disabled": "this scenario's layout sets the targets" if layout else None},
        {"ref": "sensor.reflectivity", "label": "reflectivity scale", "min": 0.0,
         "max": REFLECTIVITY_SHOWN, "step": 0.05},
        {"ref": "esc.method", "label": "ESC method", "choices": list(ESC_PRESETS)},
        {"ref": "esc.cost", "label": "cost", "choices": list(COST_PRESETS)},
    ]


def _start(scenario, comp: str, var: str, default):
    value = scenario.system.components[comp].parameters.get(var, default) \
        if comp in scenario.system.components else default
    return scenario.parameters.get((comp, var), value)


@functools.lru_cache(maxsize=8)
def _sensor(gain: float, exponent_shift: float) -> LidarSensor:
    return LidarSensor(SensorParams(response_gain=gain, response_exponent_shift=exponent_shift))


def scene(scenario, values: dict) -> dict | None:
    """The carrier with its heading, each beam (return, miss, or no target within the PSD
    limit) and the targets coloured by material."""
    if any(ref not in values for ref in POSE):
        return None
    x, y, heading = (float(values[r]) for r in POSE)
    s = {k.split(".", 1)[1]: v for k, v in values.items() if k.startswith("sensor.")}
    env = environment(float(s.get("od", 0.0)), float(s.get("visibility_m", 0.0)),
                      str(s.get("target", "wooden_door")), float(s.get("target_x", 10.0)),
                      str(s.get("layout", "")), float(s.get("reflectivity", 1.0)))
    sensor = _sensor(float(s.get("gain", 1.0)), float(s.get("exponent_shift", 0.0)))
    prob, optics = sensor.expected_returns(x, y, heading, env)
    far = max(seg.x for seg in env.segments)
    x0, x1 = min(x - 0.8, far - 5.6), far + 0.6
    half = 0.5 * (x1 - x0) * 360 / 520  # the canvas's aspect
    bounds = [x0, x1, y - half, y + half]
    shapes = _targets(env, bounds) + _beams(sensor, x, y, heading, prob, optics)
    shapes += _carrier(x, y, heading)
    returns = int((prob >= 0.5).sum())
    used = dict.fromkeys(seg.material for seg in env.segments)
    legend = [{"label": m, "color": MATERIAL_COLOURS.get(m, "#555555")} for m in used]
    legend += [{"label": "beam returns", "color": RETURN}, {"label": "beam misses", "color": MISS},
               {"label": "no target within the PSD limit", "color": NOTHING}]
    pn = values.get("sensor.PN")
    return {"bounds": bounds, "shapes": shapes, "legend": legend,
            "note": f"{returns} of {len(prob)} beams expected to return"
                    + (f" (the sensor's PN now: {pn:g})" if isinstance(pn, int | float) else "")
                    + ". Beams recomputed from the carrier's pose and the environment with the "
                      "sensor model's noise-free optics: a view, not the sensor's own scan."}


def _targets(env, bounds) -> list[dict]:
    out = []
    for seg in env.segments:
        lo, hi = max(seg.y_min, bounds[2] - 1.0), min(seg.y_max, bounds[3] + 1.0)
        if lo >= hi:
            continue
        pts = [[seg.x, lo], [seg.x, hi]]
        out.append({"kind": "line", "points": pts, "color": "#333333", "width": 9})
        out.append({"kind": "line", "points": pts, "width": 6,
                    "color": MATERIAL_COLOURS.get(seg.material, "#555555")})
    return out


def _beams(sensor, x, y, heading, prob, optics) -> list[dict]:
    out = []
    limit = sensor.params.psd_range_limit_m
    for angle, p, r, hit in zip(sensor.params.beam_angles(), prob, optics.ranges, optics.hit,
                                strict=True):
        phi = heading + angle
        length = r if hit else limit
        end = [x + length * math.cos(phi), y + length * math.sin(phi)]
        colour = (RETURN if p >= 0.5 else MISS) if hit else NOTHING
        out.append({"kind": "line", "points": [[x, y], end], "color": colour, "width": 1.2,
                    "dash": None if hit else [4, 4]})
    return out


def _carrier(x, y, heading) -> list[dict]:
    """A triangle pointing along the heading, 0.4 m long."""
    c, s = math.cos(heading), math.sin(heading)

    def at(u, v):
        return [x + u * c - v * s, y + u * s + v * c]

    return [{"kind": "polygon", "points": [at(0.25, 0), at(-0.15, 0.15), at(-0.15, -0.15)],
             "fill": "#1f2d3d", "color": "#1f2d3d"},
            {"kind": "text", "at": at(-0.2, -0.35), "text": "carrier"}]
