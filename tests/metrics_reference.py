"""The run metrics as numpy computes them over whole arrays: the definitions the streaming forms
(``models.run_metrics``, ``lidar_esc.metrics``) must give bit for bit, whatever the blocks."""

from __future__ import annotations

import numpy as np

from models.corridor import segment_after, segment_views
from models.cost import cost_preset
from models.run_metrics import DITHER_PERIOD_S, window_start
from models.thesis_tables import ei_of_od


def stays_within(t: np.ndarray, x: np.ndarray, target: float, band: float) -> float | None:
    """The time of the sample after the last one outside the band (the first's if none is)."""
    out = np.flatnonzero(np.abs(x - target) > band)
    if not len(out):
        return float(t[0]) if len(t) else None
    return float(t[out[-1] + 1]) if out[-1] + 1 < len(t) else None


def centred_mean(t: np.ndarray, x: np.ndarray, window: float) -> np.ndarray:
    """The mean of x over the samples within window / 2 of each sample's time."""
    c = np.concatenate(([0.0], np.cumsum(x)))
    lo = np.searchsorted(t, t - window / 2.0, side="left")
    hi = np.searchsorted(t, t + window / 2.0, side="right")
    return (c[hi] - c[lo]) / (hi - lo)


def final_mean(x: np.ndarray) -> float:
    return float(x[window_start(len(x)):].mean())


def settling(t: np.ndarray, R: np.ndarray) -> tuple[float | None, float | None]:
    """(raw, trend) settling times: within 10 % of the final 20 %'s mean."""
    if not len(R):
        return None, None
    final = final_mean(R)
    raw = stays_within(t, R, final, 0.1 * abs(final))
    trend = centred_mean(t, R, DITHER_PERIOD_S)
    final_trend = final_mean(trend)
    settled = stays_within(t, trend, final_trend, 0.1 * abs(final_trend))
    inside = np.flatnonzero(np.abs(R - final) <= 0.1 * abs(final))
    raw = None if raw is None else raw - float(t[0])
    if settled is None or not len(inside):
        return raw, None
    return raw, max(settled - float(t[0]), float(t[inside[0]] - t[0]))


def summary(cols: dict[str, np.ndarray], run) -> dict:
    """``lidar_esc.metrics.metrics`` of whole columns, for the run ``lidar_esc.metrics._Run``
    reads from the scenario and its events."""
    t, R, ok, EI = cols["time"], cols["sensor.R"], cols["sensor.valid"] > 0, cols["ei.EI"]
    start = run.segment_start if run.segment_start is not None else float(t[0])
    seg = ok & (t >= start)
    out = dict(zip(("settling_time_s", "settling_time_trend_s"), settling(t[seg], R[seg]),
                   strict=True))
    hits = {"time_to_optimum_s": (run.opt.R, 0.1) if run.opt else None,
            "time_to_plateau_s": None if run.window is None else (
                0.5 * (run.window[0] + run.window[1]), 0.5 * (run.window[1] - run.window[0]))}
    for key, target in hits.items():
        hit = stays_within(t[seg], R[seg], *target) if target else None
        out[key] = None if hit is None else hit - start
    final = np.arange(len(t))[window_start(len(t)):]
    fv = final[ok[final]]
    J = cost_preset(run.cost_name)(cols["sensor.I"], cols["sensor.PN"], cols["sensor.FOV"])
    for key, x, rows in (("final_mean_cost", J, fv), ("final_mean_intensity", cols["sensor.I"], fv),
                         ("final_mean_pn", cols["sensor.PN"], final),
                         ("final_mean_fov", cols["sensor.FOV"], final),
                         ("final_mean_range_m", R, fv)):
        out[key] = float(x[rows].mean()) if len(rows) else None
    out["valid_fraction"] = float(ok.mean())
    out["final_mean_esc_cost"] = float(cols["esc.J"][fv].mean()) if len(fv) else None
    at = np.flatnonzero(cols["esc.mode"] == 1) if "esc.mode" in cols else []
    keys = ("handover_time_s", "handover_range_m", "handover_ei", "settling_from_handover_s",
            "settling_from_handover_raw_s")
    out.update(dict.fromkeys(keys))
    if len(at):
        t0 = float(t[at[0]])
        raw, trend = settling(t[ok & (t >= t0)], R[ok & (t >= t0)])
        out.update(zip(keys, (t0, float(R[at[0]]), int(EI[at[0]]), trend, raw), strict=True))
    out["true_optimal_range_m"] = run.opt.R if run.opt else None
    out["true_optimal_cost"] = run.opt.J if run.opt else None
    out["plateau_lo_m"], out["plateau_hi_m"] = run.plateau or (None, None)
    published = EI > 0
    od = np.full(len(t), run.od0)
    for at, value in run.od_steps:
        od[t > at] = value
    truth = np.array([ei_of_od(o) for o in od])
    out["ei_accuracy"] = (float((EI[published] == truth[published]).mean())
                          if published.any() else None)
    out["smooth_metal_passed_s"] = None
    past = segment_after(run.layout, "smooth_metal") if run.layout else None
    if past is not None and "carrier.y" in cols:  # the Experiment II tables' segment_views
        views = segment_views(t, np.zeros(len(t)), cols["carrier.y"], np.zeros(len(t)),
                              run.layout)
        out["smooth_metal_passed_s"] = views[1 + next(
            i for i, v in enumerate(views) if v.material.partition("*")[0] == "smooth_metal")
        ].centre_reached_s
    return out
