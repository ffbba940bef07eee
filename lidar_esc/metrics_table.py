"""The lidar-esc metrics and plot from a run's results file, in memory flat in run length.

``metrics_table`` gives what ``lidar_esc.metrics.metrics`` gives from the rows in memory, value
for value (``tests/test_metrics_table.py``), from streaming passes over results.csv
(``cosim.observers.ResultsTable``): first the counts, so that every final window and numpy's
pairwise means are known in advance; then the final-window means; then the settling times,
which need those means. ``plot_table`` plots at most ``MAX_PLOT_ROWS`` rows (every k-th of a
longer run).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from lidar_esc import metrics as m
from models.cost import cost_preset
from models.run_metrics import (
    DITHER_PERIOD_S,
    StreamMean,
    StreamStaysWithin,
    centred_mean_stream,
    final_window,
)
from models.thesis_tables import ei_of_od

MAX_PLOT_ROWS = 20_000  # 2,000 s at 10 Hz: every shorter run is plotted from every row
# Up to this many rows (5,000 s at 10 Hz; 4.4 MB of the 11 columns the metrics read) the
# metrics read those columns in one pass and are computed from arrays, as from the rows in
# memory; a longer run takes the streaming passes, in memory that does not grow with it.
IN_MEMORY_ROWS = 50_000
SCAN = ["time", "sensor.R", "sensor.valid", "sensor.I", "sensor.PN", "sensor.FOV", "esc.J",
        "ei.EI"]


def _window_start(n: int) -> int:
    """The index at which ``final_window`` of n samples starts."""
    return n - len(final_window(range(n)))


def _valid(table, start: float):
    """(t, R) of the valid scans from ``start`` on."""
    for t, R, valid in table.rows(["time", "sensor.R", "sensor.valid"]):
        if valid > 0 and t >= start:
            yield t, R


def _both(table, start: float):
    """(t, R) and (t, R's centred mean over one dither period), sample by sample."""
    trend = centred_mean_stream(_valid(table, start), DITHER_PERIOD_S)
    return zip(_valid(table, start), trend, strict=True)


def _segment(table, start: float, n: int, R_opt: float | None = None,
             window: tuple[float, float] | None = None) -> dict:
    """``regulation_metrics``' settling times of the n valid scans from ``start`` on."""
    out = {"settling_time_s": None, "settling_time_trend_s": None, "time_to_optimum_s": None,
           "time_to_plateau_s": None}
    if n == 0:
        return out
    w0 = _window_start(n)
    R_mean, trend_mean = StreamMean(n - w0), StreamMean(n - w0)
    hits = {"time_to_optimum_s": StreamStaysWithin(R_opt, 0.1) if R_opt is not None else None,
            "time_to_plateau_s": None if window is None else StreamStaysWithin(
                0.5 * (window[0] + window[1]), 0.5 * (window[1] - window[0]))}
    first = None
    for k, ((t, R), (_, trend)) in enumerate(_both(table, start)):
        first = t if first is None else first
        if k >= w0:
            R_mean.add(R)
            trend_mean.add(trend)
        for hit in hits.values():
            if hit is not None:
                hit.add(t, R)
    for key, hit in hits.items():
        if hit is not None and hit.value is not None:
            out[key] = hit.value - start
    final, final_trend = R_mean.value, trend_mean.value
    band = 0.1 * abs(final)
    settled = StreamStaysWithin(final, band)
    settled_trend = StreamStaysWithin(final_trend, 0.1 * abs(final_trend))
    inside = None
    for (t, R), (_, trend) in _both(table, start):
        settled.add(t, R)
        settled_trend.add(t, trend)
        if inside is None and abs(R - final) <= band:
            inside = t
    if settled.value is not None:
        out["settling_time_s"] = settled.value - first
    if settled_trend.value is not None and inside is not None:
        out["settling_time_trend_s"] = max(settled_trend.value - first, inside - first)
    return out


@functools.lru_cache(maxsize=64)
def _ei(od: float) -> int:
    return ei_of_od(od)


class _Counts:
    """Pass 1: how many rows each mean and window holds, the handover, the EI score."""

    def __init__(self, table, segment_start: float | None, od_steps: list, od0: float) -> None:
        n = self.n = len(table)
        self.final_from = _window_start(n)
        self.ok = self.ok_final = self.in_segment = self.after_handover = 0
        self.published = self.right = 0
        self.first_t = self.handover = None
        mode = "esc.mode" in table.columns
        names = ["time", "sensor.valid", "ei.EI", *(["esc.mode", "sensor.R"] if mode else [])]
        for k, row in enumerate(table.rows(names)):
            t, valid, ei = row[:3]
            self.first_t = t if self.first_t is None else self.first_t
            start = self.first_t if segment_start is None else segment_start
            if mode and self.handover is None and row[3] == 1:
                self.handover = (t, row[4], int(ei))
            ok = valid > 0
            self.ok += ok
            self.ok_final += ok and k >= self.final_from
            self.in_segment += ok and t >= start
            self.after_handover += ok and self.handover is not None
            if ei > 0:
                od = od0
                for at, value in od_steps:
                    od = value if t > at else od
                self.published += 1
                self.right += ei == _ei(od)


def metrics_table(table, scenario, applied: list) -> dict:
    """``lidar_esc.metrics.metrics`` from the results file (``cosim.observers.ResultsTable``)."""
    if m._missing(table.columns):
        return m.metrics({c: None for c in table.columns}, scenario, applied)
    if len(table) <= IN_MEMORY_ROWS:  # one pass instead of the streaming ones
        names = ["time", *m.NEEDED, *(["esc.mode"] if "esc.mode" in table.columns else [])]
        return m.metrics(table.arrays(names), scenario, applied)
    sensor = {k: m._final(scenario, applied, "sensor", k, d) for k, d in m.SENSOR_DEFAULTS.items()}
    response = {k: m._final(scenario, applied, "sensor", k, d)
                for k, d in m.RESPONSE_DEFAULTS.items()}
    cost_name = str(m._final(scenario, applied, "esc", "cost", "deployed"))
    changes = [ev["t"] for ev in applied if any(k.startswith("sensor.") for k in ev["set"])]
    opt = window = None
    if not sensor["layout"]:
        key = (tuple(sorted(sensor.items())), tuple(sorted(response.items())), cost_name)
        opt, window = m._true_optimum(*key), m._window(*key)
    od_steps = [(ev["t"], float(ev["set"]["sensor.od"])) for ev in applied
                if "sensor.od" in ev["set"]]
    c = _Counts(table, max(changes) if changes else None, od_steps,
                float(m._start(scenario, "sensor", "od", 0.0)))
    out = _segment(table, max(changes) if changes else c.first_t, c.in_segment,
                   opt.R if opt else None, window)
    out = {k: out[k] for k in ("settling_time_s", "settling_time_trend_s", "time_to_optimum_s",
                               "time_to_plateau_s")}
    out.update(_final_means(table, c, cost_preset(cost_name)))
    if c.handover is None:
        out.update(dict.fromkeys(m.HANDOVER_KEYS))
    else:
        t0, R0, ei0 = c.handover
        h = _segment(table, t0, c.after_handover)
        out.update({"handover_time_s": t0, "handover_range_m": R0, "handover_ei": ei0,
                    "settling_from_handover_s": h["settling_time_trend_s"],
                    "settling_from_handover_raw_s": h["settling_time_s"]})
    out["true_optimal_range_m"] = opt.R if opt else None
    out["true_optimal_cost"] = opt.J if opt else None
    out["plateau_lo_m"], out["plateau_hi_m"] = m._plateau(*key) if opt else (None, None)
    out["ei_accuracy"] = c.right / c.published if c.published else None
    return out


def _final_means(table, c: _Counts, cost) -> dict:
    """Pass 2 over every row: the final window's means (valid scans only for J, I and R)."""
    valid_means = {k: StreamMean(c.ok_final) for k in ("J", "I", "R", "esc_J")}
    all_means = {k: StreamMean(c.n - c.final_from) for k in ("PN", "FOV")}
    for k, (_, R, valid, I, PN, FOV, esc_J, _) in enumerate(table.rows(SCAN)):
        if k < c.final_from:
            continue
        all_means["PN"].add(PN)
        all_means["FOV"].add(FOV)
        if valid > 0:
            for key, v in (("J", cost.of_scan(I, PN, FOV)), ("I", I), ("R", R),
                           ("esc_J", esc_J)):
                valid_means[key].add(v)
    return {"final_mean_cost": valid_means["J"].value,
            "final_mean_intensity": valid_means["I"].value,
            "final_mean_pn": all_means["PN"].value, "final_mean_fov": all_means["FOV"].value,
            "final_mean_range_m": valid_means["R"].value,
            "valid_fraction": c.ok / c.n if c.n else 0.0,
            "final_mean_esc_cost": valid_means["esc_J"].value}


def plot_table(table, path, summary: dict) -> None:
    """``lidar_esc.metrics.plot`` from the results file, from at most MAX_PLOT_ROWS rows."""
    if m._missing(table.columns):
        return
    has_y = "carrier.y" in table.columns
    names = ["time", *m.NEEDED, *(["carrier.y"] if has_y else [])]
    every = max(1, math.ceil(len(table) / MAX_PLOT_ROWS))
    kept, lo, hi = [], math.inf, -math.inf
    for k, row in enumerate(table.rows(names)):
        if has_y:
            lo, hi = min(lo, row[-1]), max(hi, row[-1])
        if k % every == 0:
            kept.append(row)
    data = np.array(kept, dtype=float).reshape(len(kept), len(names))
    cols = {name: data[:, i] for i, name in enumerate(names)}
    m.plot(cols, path, summary, y_span=(hi - lo) if has_y and len(table) > 1 else None)
