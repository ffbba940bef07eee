"""The model-mismatch study of the reproduction: the plant differs from the off-line model."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lidar_esc.reproduce import analysis as an
from lidar_esc.reproduce import improved_goal
from lidar_esc.reproduce.checks import Check, table
from lidar_esc.reproduce.runs import METHODS, MISMATCH_SWEEP

GOAL_S = improved_goal.GOAL_S
PLANT = {"sensor.reflectivity": "reflectivity", "sensor.visibility_m": "visibility_m",
         "sensor.gain": "gain", "sensor.exponent_shift": "exponent_shift"}


def _true_cost(spec, R: float) -> float:
    """The true plant's noise-free cost at measured range R (the door at the case's OD)."""
    from models.cost import cost_preset
    from models.optimum import expected_features
    from models.sensor import LidarSensor, SensorParams
    from models.sensor_component import environment

    p = {PLANT[k]: float(v) for k, v in spec.params if k in PLANT}
    env = environment(float(spec.od), p.get("visibility_m", 0.0), "wooden_door", 10.0,
                      reflectivity=p.get("reflectivity", 1.0))
    sensor = LidarSensor(SensorParams(response_gain=p.get("gain", 1.0),
                                      response_exponent_shift=p.get("exponent_shift", 0.0)))
    D = R / float(np.mean(1.0 / np.cos(sensor.params.beam_angles())))
    e = expected_features(sensor, D, env)
    return float(cost_preset("deployed")(e.I, e.PN, e.FOV))


def _reason(specs, root, case, od, cell) -> str:
    tto, ci, cm = cell.time_s, cell.cost, cell.cost_mg
    runs = [s for s in specs if s.experiment == "mismatch" and s.method == "improved"
            and s.target == case and s.od == od]
    final = an.median(_values(specs, root, "final_mean_range_m", "improved", case, od))
    opt = an.median(_values(specs, root, "true_optimal_range_m", "improved", case, od))
    j_opt = an.median(_values(specs, root, "true_optimal_cost", "improved", case, od))
    where = (f"it ends at {final:.2f} m (median), where the true plant's cost is "
             f"{_true_cost(runs[0], final):.3f}, against {j_opt:.3f} at its optimum {opt:.2f} m")
    parts = []
    if not cell.time_ok:
        parts.append(where + (f", and gets within 0.1 m (or onto the plateau) in a median of "
                              f"{an.fmt(tto)} s" if np.isfinite(tto) else "") + f"; {cell.where()}")
    if not cell.cost_ok:
        parts.append(f"its final cost {ci:.3f} is above model-guided's {cm:.3f}")
    return "; ".join(parts)


def _values(specs, root, name, method, case, od):
    return an.metric(specs, root, name, experiment="mismatch", method=method, target=case,
                     od=od)


def section(specs, root: Path) -> tuple[str, list[Check]]:
    runs = [s for s in specs if s.experiment == "mismatch"]
    if not runs:
        from cosim.sweep.spec import load_sweep

        planned = sorted({f"{p.axes['sensor.od']:g}" for p in load_sweep(MISMATCH_SWEEP).runs})
        return (f"## 7. Model mismatch\n\nNo mismatch runs in this reproduction: the study "
                f"runs at OD {', '.join(planned)}."), []
    cases = list(dict.fromkeys(s.target for s in runs))
    ods = list(dict.fromkeys(s.od for s in runs))
    rows, checks, misses = [], [], []
    for od in ods:
        for case in cases:
            row = [f"{od}", case]
            for method in METHODS:
                tto = _values(specs, root, "time_to_optimum_s", method, case, od)
                cost = _values(specs, root, "final_mean_cost", method, case, od)
                row += [an.median_range(tto), f"{an.median(cost):.2f}"]
            opt = _values(specs, root, "true_optimal_range_m", METHODS[0], case, od)
            row.append(f"{an.median(opt):.2f}")
            rows.append(row)
            cell = improved_goal.cell(
                lambda name, c=case, o=od: _values(specs, root, name, "improved", c, o),
                lambda name, c=case, o=od: _values(specs, root, name, "model-guided", c, o))
            ok = cell.time_ok and cell.cost_ok
            tol = f" + {cell.tolerance:.3g}"
            checks.append(Check.of(
                f"improved within 0.1 m (or on the plateau) in <= {GOAL_S:g} s, cost <= "
                f"model-guided{tol}: {case}, OD {od}",
                f"{an.fmt(cell.time_s)} s; {cell.cost:.2f} vs {cell.cost_mg:.2f}", ok,
                "" if ok else _reason(specs, root, case, od, cell)))
            if not ok:
                misses.append(f"{case} at OD {od}")
    header = ["OD", "case"] + [h for m in METHODS for h in (f"{m}: time to 0.1 m (s)",
                                                             f"{m}: final cost")]
    header.append("true optimum (m)")
    met = len(checks) - len(misses)
    summary = (f"`improved` meets its goal (median time within 0.1 m of the true optimum, or "
               f"on its plateau where the cost is flat, <= {GOAL_S:g} s, and a final cost no "
               f"higher than model-guided's) in {met} of "
               f"{len(checks)} cells" + (f"; it misses {', '.join(misses)}." if misses else "."))
    return "\n\n".join([
        "## 7. Model mismatch",
        "The plant differs from the controllers' off-line model (Tables 5.1, 5.2, the EI "
        f"network) as a real robot's does; the plan is `scenarios/sweeps/{MISMATCH_SWEEP.name}` "
        "(`lidar-esc sweep` runs it alone). Time to stay within 0.1 m of the true optimum of "
        "the *true* plant: median (min to max) over seeds; final cost: median.",
        table(header, rows), summary, _no_ops(specs, root, cases, ods)]), checks


def _no_ops(specs, root: Path, cases, ods) -> str:
    """Which method runs a case without any change from the calibrated plant (measured: every
    seed's final range and cost identical): such a cell is no evidence about that case."""
    same = []
    for case in cases:
        if case == "calibrated":
            continue
        for method in METHODS:
            pairs = [(_values(specs, root, k, method, case, od),
                      _values(specs, root, k, method, "calibrated", od))
                     for od in ods for k in ("final_mean_range_m", "final_mean_cost")]
            if pairs and all(a == b and a for a, b in pairs):
                same.append(f"{method} in {case}")
    return ("Runs identical to the calibrated plant's, seed by seed (the case changes nothing "
            "for that method, so its cells say nothing about it): "
            + (", ".join(same) if same else "none") + ".")
