"""The lidar-esc plug-in: regulation metrics and the thesis-style plot for our default system.

It expects the instance names of ``scenarios/systems/loop.yaml`` (sensor, ei, esc, carrier).
Both read the run's results table (``cosim.observers.ResultsTable``; ``ColumnsTable`` for
columns in memory) in blocks: the metrics in three passes (``models.run_metrics``), the plot in
one (``lidar_esc.plotting.plot_table``).
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import BinaryIO

import numpy as np

from lidar_esc.plotting import plot_table
from models.corridor import centre_on, segment_after
from models.cost import cost_preset
from models.optimum import cost_resolution, plateau, true_optimum
from models.run_metrics import PairwiseMean, Settling, window_start
from models.sensor import SensorParams
from models.sensor_component import environment
from models.thesis_tables import ei_of_od

SENSOR_DEFAULTS = {"od": 0.0, "visibility_m": 0.0, "target": "wooden_door", "target_x": 10.0,
                   "layout": "", "reflectivity": 1.0}
RESPONSE_DEFAULTS = {"gain": 1.0, "exponent_shift": 0.0, "psd_limit_m": 4.9}
# The columns the metrics and the plot read; a run that records fewer (--record) gets neither.
NEEDED = ("sensor.R", "sensor.valid", "sensor.I", "sensor.PN", "sensor.FOV", "esc.J",
          "esc.R_ref", "ei.EI")
MODE = "esc.mode"  # the hand-over's metrics need it
LATERAL = "carrier.y"  # the corridor's metric needs it
PASSED = "smooth_metal"  # Experiment II's last disturbance (thesis 5.3.2): passed, and when
# Up to this many values (4 MB: 5,000 s at 10 Hz of the 10 columns read, 11 in a corridor)
# the table is parsed once and its blocks kept for the three passes; a longer run's file is
# read for each.
KEEP_VALUES = 500_000
# The hand-over's metrics: its time, range and the EI then (the look-up value it aimed at).
HANDOVER_KEYS = ("handover_time_s", "handover_range_m", "handover_ei",
                 "settling_from_handover_s", "settling_from_handover_raw_s")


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


@functools.lru_cache(maxsize=256)
def _true_optimum(sensor: tuple, response: tuple, cost: str):
    """Cached: a sweep scores many runs in the same environment, and the search takes 0.4 s."""
    try:
        return true_optimum(environment(**dict(sensor)), cost_preset(cost),
                            sensor_params=_params(response))
    except ValueError:  # an environment where nothing ever returns
        return None


def _params(response: tuple) -> SensorParams:
    r = dict(response)
    return SensorParams(response_gain=float(r["gain"]),
                        response_exponent_shift=float(r["exponent_shift"]),
                        psd_range_limit_m=float(r["psd_limit_m"]))


@functools.lru_cache(maxsize=256)
def _plateau(sensor: tuple, response: tuple, cost: str) -> tuple[float, float] | None:
    """The ranges around the true optimum within one resolvable cost step of it (cached)."""
    opt = _true_optimum(sensor, response, cost)
    if opt is None:
        return None
    c = cost_preset(cost)
    return plateau(environment(**dict(sensor)), c, opt, cost_resolution(c),
                   sensor_params=_params(response))


def _window(sensor: tuple, response: tuple, cost: str) -> tuple[float, float] | None:
    """The ranges as good as the optimum: within 0.1 m of it, or on its plateau."""
    opt, flat = _true_optimum(sensor, response, cost), _plateau(sensor, response, cost)
    if opt is None or flat is None:
        return None
    return min(flat[0], opt.R - 0.1), max(flat[1], opt.R + 0.1)


def _missing(cols) -> list[str]:
    return [c for c in NEEDED if c not in cols]


class _Run:
    """What the scenario and the events the run applied say: the final environment and its
    optimum, where the last environment's segment starts, the OD at each time."""

    def __init__(self, scenario, applied: list) -> None:
        sensor = {k: _final(scenario, applied, "sensor", k, d) for k, d in SENSOR_DEFAULTS.items()}
        response = {k: _final(scenario, applied, "sensor", k, d)
                    for k, d in RESPONSE_DEFAULTS.items()}
        self.cost_name = str(_final(scenario, applied, "esc", "cost", "deployed"))
        changes = [ev["t"] for ev in applied if any(k.startswith("sensor.") for k in ev["set"])]
        self.segment_start = max(changes) if changes else None  # else the first row's time
        self.opt = self.window = self.plateau = None
        self.layout = str(sensor["layout"])
        self.past = segment_after(self.layout, PASSED) if self.layout else None
        if not sensor["layout"]:  # one target: the optimum is defined; a corridor has none
            key = (tuple(sorted(sensor.items())), tuple(sorted(response.items())),
                   self.cost_name)
            self.opt, self.window = _true_optimum(*key), _window(*key)
            self.plateau = _plateau(*key) if self.opt else None
        self.od0 = float(_start(scenario, "sensor", "od", 0.0))
        self.od_steps = [(ev["t"], float(ev["set"]["sensor.od"])) for ev in applied
                         if "sensor.od" in ev["set"]]

    def true_ei(self, t: np.ndarray) -> np.ndarray:
        """The EI of the OD each row saw: a change applied before the step at t shows from
        the row after it (t + h) on."""
        od = np.full(len(t), self.od0)
        for at, value in self.od_steps:
            od[t > at] = value
        values, index = np.unique(od, return_inverse=True)
        return np.array([_ei(v) for v in values], dtype=int)[index]


@functools.lru_cache(maxsize=64)
def _ei(od: float) -> int:
    return ei_of_od(od)


def _passes(table, names: list[str]):
    """A callable giving a new pass over the columns ``names``, block by block."""
    if len(table) * len(names) <= KEEP_VALUES:
        kept = list(table.blocks(names))
        return lambda: iter(kept)
    return lambda: table.blocks(names)


def _columns(passes, names: list[str]):
    for block in passes():
        yield dict(zip(names, block.T, strict=True))


def metrics(table, scenario, applied: list) -> dict:
    """The run's summary metrics from its results table, in three passes over its blocks:
    the counts (so that every final window and mean is laid out in advance), the means of
    the final windows, then the settling times, which need those means. R counts valid scans
    (those with a return) only; ``applied`` lists what the run's events set, and when."""
    if _missing(table.columns):
        return {"not_computed": f"the run did not record {', '.join(_missing(table.columns))}"}
    run = _Run(scenario, applied)
    wanted = (MODE, *([LATERAL] if run.past is not None else []))
    names = ["time", *NEEDED, *(c for c in wanted if c in table.columns)]
    passes = _passes(table, names)
    counts = _Counts(_columns(passes, names), run)
    means = _Means(counts, run)
    for cols in _columns(passes, names):
        means.first(cols)
    means.start_second()
    for cols in _columns(passes, names):
        means.second(cols)
    return means.result(counts, run)


class _Counts:
    """Pass 1: the rows, the valid scans in each segment, the hand-over, the EI score, when
    the central beam passed the corridor's smooth metal."""

    def __init__(self, blocks, run: _Run) -> None:
        self.n = self.ok = self.in_segment = self.after_handover = 0
        self.published = self.right = 0
        self.start = run.segment_start
        self.handover = self.passed = None
        for cols in blocks:
            self._add(cols, run)

    def _add(self, cols: dict, run: _Run) -> None:
        t, ok, ei = cols["time"], cols["sensor.valid"] > 0, cols["ei.EI"]
        if self.start is None and len(t):
            self.start = float(t[0])
        self.n += len(t)
        self.ok += int(ok.sum())
        self.in_segment += int((ok & (t >= self.start)).sum())
        mode = cols.get(MODE)
        if mode is not None and self.handover is None:
            at = np.flatnonzero(mode == 1)
            if len(at):
                k = at[0]
                self.handover = (float(t[k]), float(cols["sensor.R"][k]), int(ei[k]))
        if self.handover is not None:
            self.after_handover += int((ok & (t >= self.handover[0])).sum())
        y = cols.get(LATERAL)
        if y is not None and run.past is not None and self.passed is None:
            on = np.flatnonzero(centre_on(y, run.past))
            self.passed = float(t[on[0]]) if len(on) else None
        published = ei > 0
        self.published += int(published.sum())
        self.right += int((ei[published] == run.true_ei(t[published])).sum())


class _Means:
    """Passes 2 and 3: the final 20 % of the rows (valid scans only for J, I and R) and the
    settling of R from the last environment change and from the hand-over."""

    def __init__(self, c: _Counts, run: _Run) -> None:
        self.cost = cost_preset(run.cost_name)
        self.k, self.final_from, self.ok_final = 0, window_start(c.n), 0
        self.all_rows = {k: PairwiseMean(c.n - self.final_from) for k in ("sensor.PN",
                                                                           "sensor.FOV")}
        targets = {}
        if run.opt is not None:
            targets["time_to_optimum_s"] = (run.opt.R, 0.1)
        if run.window is not None:
            lo, hi = run.window
            targets["time_to_plateau_s"] = (0.5 * (lo + hi), 0.5 * (hi - lo))
        self.segments = {"run": (c.start, Settling(c.in_segment, targets=targets))}
        if c.handover is not None:
            self.segments["handover"] = (c.handover[0], Settling(c.after_handover))

    def _segment(self, cols: dict, start: float):
        t = cols["time"]
        seg = (cols["sensor.valid"] > 0) & (t >= start)
        return t[seg], cols["sensor.R"][seg]

    def first(self, cols: dict) -> None:
        tail = slice(max(self.final_from - self.k, 0), None)
        for name, mean in self.all_rows.items():
            mean.add(cols[name][tail])
        self.ok_final += int((cols["sensor.valid"][tail] > 0).sum())
        self.k += len(cols["time"])
        for start, settling in self.segments.values():
            settling.first(*self._segment(cols, start))

    def start_second(self) -> None:
        self.k = 0
        self.valid = {k: PairwiseMean(self.ok_final) for k in ("J", "sensor.I", "sensor.R",
                                                                "esc.J")}
        for _, settling in self.segments.values():
            settling.start_second()

    def second(self, cols: dict) -> None:
        tail = slice(max(self.final_from - self.k, 0), None)
        self.k += len(cols["time"])
        ok = cols["sensor.valid"][tail] > 0
        final = {k: cols[k][tail][ok] for k in ("sensor.I", "sensor.PN", "sensor.FOV",
                                                "sensor.R", "esc.J")}
        # Every method is scored with the same per-scan cost of its features; esc.J is what
        # the ESC itself saw (a median of 3 for the deployed preset, which biases it low).
        final["J"] = self.cost(final["sensor.I"], final["sensor.PN"], final["sensor.FOV"])
        for k, mean in self.valid.items():
            mean.add(final[k])
        for start, settling in self.segments.values():
            settling.second(*self._segment(cols, start))

    def result(self, c: _Counts, run: _Run) -> dict:
        start, settling = self.segments["run"]
        raw, trend = settling.result()
        hits = {k: (None if hit.value is None else hit.value - start)
                for k, hit in settling.targets.items()}
        out = {"settling_time_s": raw, "settling_time_trend_s": trend,
               "time_to_optimum_s": hits.get("time_to_optimum_s"),
               "time_to_plateau_s": hits.get("time_to_plateau_s"),
               "final_mean_cost": self.valid["J"].value,
               "final_mean_intensity": self.valid["sensor.I"].value,
               "final_mean_pn": self.all_rows["sensor.PN"].value,
               "final_mean_fov": self.all_rows["sensor.FOV"].value,
               "final_mean_range_m": self.valid["sensor.R"].value,
               "valid_fraction": c.ok / c.n if c.n else 0.0,
               "final_mean_esc_cost": self.valid["esc.J"].value}
        out.update(self._handover(c))
        out["true_optimal_range_m"] = run.opt.R if run.opt else None
        out["true_optimal_cost"] = run.opt.J if run.opt else None
        out["plateau_lo_m"], out["plateau_hi_m"] = run.plateau or (None, None)
        out["ei_accuracy"] = c.right / c.published if c.published else None
        out["smooth_metal_passed_s"] = c.passed
        return out

    def _handover(self, c: _Counts) -> dict:
        """The time the look-up first handed over to the ESC, and the settling times measured
        from then on (thesis Table 5.5 may count from there: the thesis does not say)."""
        if c.handover is None:
            return dict.fromkeys(HANDOVER_KEYS)
        raw, trend = self.segments["handover"][1].result()
        t0, R0, ei0 = c.handover
        return {"handover_time_s": t0, "handover_range_m": R0, "handover_ei": ei0,
                "settling_from_handover_s": trend, "settling_from_handover_raw_s": raw}


def plot(table, out: Path | BinaryIO, summary: dict) -> None:
    """The run plot from its results table and its summary.json (``plotting.plot_table``),
    if the run recorded what the metrics read."""
    if not _missing(table.columns):
        plot_table(table, out, summary)
