"""Experiment I's Tables 5.5 to 5.9 as bands over the unknowns (the ``bands`` sweeps).

Each (method, OD) cell pools the runs on the in-experiment plant over every start, seed, dither
phase, intensity noise, PSD limit and gain stratum (and, for ESC-only, both starts of its ESC).
A band is the median and the 10 to 90 % quantiles (inverted-CDF, so a run that never settled
counts as never), weighted where the runs carry weights (``posterior``), and it is scored as a
forecast of the thesis value (``forecast``); the thesis value is printed to an interval
(``models.identification.printed``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lidar_esc.reproduce import analysis as an
from lidar_esc.reproduce.forecast import Forecast
from lidar_esc.reproduce.runs import RunSpec
from models import identification as idf
from models import thesis_tables as tt
from models.identification import Interval

ODS = tt.TABLE_5_5_ODS
ROW = {"model-guided": "model-guided", "esc-only": "esc-only"}
# The thesis row of each band method: both starts of the robot's ESC-only code are ESC-only.
ROW_OF = {"model-guided": "model-guided", "esc-only": "esc-only", "esc-only-measured": "esc-only"}
# The plants of the runs in the experiments' own conditions: the ESC-only runs' identified gain,
# the model-guided runs' session gain (models.identification.model_guided_gain).
IN_EXPERIMENT = ("identified", "session")
TARGET_X = 10.0
SETTLING = {  # Table 5.5 under the four readings of "settling time (10 % of final state)"
    "trend, from the start": "settling_time_trend_s",
    "raw R, from the start": "settling_time_s",
    "trend, from the hand-over": "settling_from_handover_s",
    "raw R, from the hand-over": "settling_from_handover_raw_s",
}
MAIN_SETTLING = "trend, from the start"


@dataclass(frozen=True)
class Entry:
    """One table entry: its metric, the thesis table and the role of its ESC-only row."""

    table: str
    metric: str
    thesis: dict | None  # None: the final range implied by Tables 5.8 and 5.9
    fmt: str
    identifies: bool = False  # the ESC-only row entered the identification


ENTRIES = (
    Entry("Table 5.5: settling time (s), R's trend from the start", SETTLING[MAIN_SETTLING],
          tt.TABLE_5_5_SETTLING_S, "{:.1f}"),
    Entry("Table 5.6: final mean cost (the robot's cost messages)", "final_mean_esc_cost",
          tt.TABLE_5_6_COST, "{:.2f}"),
    Entry("Table 5.7: final mean intensity", "final_mean_intensity", tt.TABLE_5_7_INTENSITY,
          "{:.0f}", identifies=True),
    Entry("Table 5.8: final mean PN", "final_mean_pn", tt.TABLE_5_8_PN, "{:.2f}",
          identifies=True),
    Entry("Table 5.9: final mean FOV (m^2)", "final_mean_fov", tt.TABLE_5_9_FOV, "{:.2f}",
          identifies=True),
    Entry("Final mean range (m), implied by Tables 5.8 and 5.9 (Eq. 4.1)", "final_mean_range_m",
          None, "{:.2f}", identifies=True),
)


@dataclass(frozen=True)
class Run:
    method: str
    od: float
    plant: str  # identified, session or calibrated
    start: float
    seed: int
    params: dict
    metrics: dict

    def value(self, name: str) -> float:
        v = self.metrics.get(name)
        return np.inf if v is None else float(v)

    @property
    def row(self) -> str:
        return ROW_OF[self.method]

    def unknown(self, name: str) -> float:
        """The run's value of one unknown (``UNKNOWNS``)."""
        return UNKNOWNS[name](self)


def load(specs: list[RunSpec], root: Path) -> list[Run]:
    out = []
    for s in specs:
        if s.experiment != "bands":
            continue
        p = dict(s.params)
        out.append(Run(s.method, float(s.od), s.target, round(TARGET_X - float(p["carrier.x0"]), 3),
                       s.seed, p, an.summary(s, root)["metrics"]))
    return out


@dataclass(frozen=True)
class Band:
    median: float
    lo: float
    hi: float
    n: int

    def fmt(self, spec: str) -> str:
        return f"{an.fmt(self.median, spec)} [{an.fmt(self.lo, spec)}, {an.fmt(self.hi, spec)}]"

    def overlaps(self, iv: Interval) -> bool:
        return self.lo <= iv.hi and iv.lo <= self.hi


def band(values) -> Band:
    v = np.sort(np.asarray(list(values), dtype=float))
    if not len(v):
        return Band(np.nan, np.nan, np.nan, 0)
    q = np.quantile(v, (0.5, 0.1, 0.9), method="inverted_cdf")
    return Band(float(q[0]), float(q[1]), float(q[2]), len(v))


def select(runs: list[Run], method: str, od: float, plant: str | None = None) -> list[Run]:
    """The runs of one thesis row (``method``: model-guided or esc-only) at one OD, on the
    in-experiment plant (or on ``plant``)."""
    plants = IN_EXPERIMENT if plant is None else (plant,)
    return [r for r in runs if r.row == method and r.od == od and r.plant in plants]


def thesis_interval(e: Entry, method: str, od: float) -> Interval:
    if e.thesis is None:
        return idf.final_state(method, od).R
    value = e.thesis[ROW[method]][ODS.index(od)]
    return idf.printed(value, cap=20.0 if e.metric == "final_mean_pn" else None)


def thesis_value(e: Entry, method: str, od: float) -> float:
    """The entry's thesis value; for the final range, the one Tables 5.8 and 5.9 imply."""
    if e.thesis is None:
        return tt.implied_final_range(method, od)
    return float(e.thesis[ROW[method]][ODS.index(od)])


def thesis_text(e: Entry, method: str, od: float) -> str:
    if e.thesis is None:
        return thesis_interval(e, method, od).fmt("{:.2f}")
    return f"{e.thesis[ROW[method]][ODS.index(od)]}"


@dataclass(frozen=True)
class Cell:
    entry: Entry
    method: str
    od: float
    forecast: Forecast

    @property
    def band(self) -> Band:
        med, lo, hi = self.forecast.quantiles
        return Band(med, lo, hi, self.forecast.n)

    @property
    def thesis(self) -> Interval:
        return self.forecast.printed

    @property
    def inside(self) -> bool:
        return self.forecast.verdict == "INSIDE"

    @property
    def verdict(self) -> str:
        return self.forecast.verdict + (" (conditioned on)" if self.conditioned else "")

    @property
    def conditioned(self) -> bool:
        """An ESC-only entry: the identification, and the posterior, saw it."""
        return self.method == idf.IDENTIFICATION_ROWS


def cells(runs: list[Run], ods, entries=ENTRIES, plant: str | None = None,
          weights: dict | None = None) -> list[Cell]:
    """Each entry's forecast per method and OD; ``weights`` maps a run's id to its weight
    (None: every run counts once, the prior band)."""
    out = []
    for e in entries:
        for method in ROW:
            for od in ods:
                rs = select(runs, method, od, plant)
                if not rs:
                    continue
                w = None if weights is None else [weights[id(r)] for r in rs]
                f = Forecast.of([r.value(e.metric) for r in rs], thesis_value(e, method, od),
                                thesis_interval(e, method, od), w)
                out.append(Cell(e, method, od, f))
    return out


def band_table(cs: list[Cell], ods) -> str:
    """Per entry: the thesis value, the band, whether the band holds it, its interval score
    over the thesis value, the share of runs in the printed interval and the verdict."""
    from lidar_esc.reproduce.checks import table

    rows = []
    for c in cs:
        f = c.forecast
        rows.append([c.entry.table.split(":")[0], c.method, f"{c.od:g}",
                     thesis_text(c.entry, c.method, c.od), c.band.fmt(c.entry.fmt),
                     "-" if f.never else ("yes" if f.covered else "no"),
                     an.fmt(f.score, "{:.2f}"), f"{f.in_printed:.0%}", c.verdict])
    return table(["table", "method", "OD", "thesis", "band: median [p10, p90]",
                  "thesis in [p10, p90]", "interval score / thesis", "runs in printed interval",
                  "verdict"], rows)


def consistent_starts(runs: list[Run], method: str, od: float, metric: str,
                      target: Interval, also=None) -> list[float]:
    """The starts whose runs' values (min to max over the other unknowns) span the target
    interval; ``also(run)`` keeps only the runs it accepts."""
    out = []
    for s in sorted({r.start for r in select(runs, method, od)}):
        v = [r.value(metric) for r in select(runs, method, od)
             if r.start == s and (also is None or also(r))]
        if v and min(v) <= target.hi and target.lo <= max(v):
            out.append(s)
    return out


def start_ranges(runs: list[Run], method: str, od: float, metric: str) -> dict[float, Band]:
    """Per start, the band of a metric over the other unknowns."""
    rs = select(runs, method, od)
    return {s: band(r.value(metric) for r in rs if r.start == s)
            for s in sorted({r.start for r in rs})}


def definition_counts(runs: list[Run], ods) -> dict[str, int]:
    """How many Table 5.5 entries fall inside the model's band under each settling reading."""
    counts = {}
    for name, metric in SETTLING.items():
        e = Entry(name, metric, tt.TABLE_5_5_SETTLING_S, "{:.1f}")
        counts[name] = sum(c.inside for c in cells(runs, ods, (e,)))
    return counts


def paired(runs: list[Run], method: str, od: float, metric: str) -> list[tuple[float, float]]:
    """(identified, calibrated) values of runs that share a start, seed and method: the gain
    is the only difference between them (the bands draw the rest per start and seed)."""
    cal = {(r.start, r.seed): r.value(metric) for r in select(runs, method, od, "calibrated")
           if r.method == method}
    return [(r.value(metric), cal[(r.start, r.seed)]) for r in select(runs, method, od)
            if (r.start, r.seed) in cal and r.method == method]


def _r_hat0(r: Run) -> float:
    """Where the ESC-only run's ESC starts: 2 m, or the measured range (about the start)."""
    return 2.0 if r.method == "esc-only" else r.start


UNKNOWNS = {"start (m)": lambda r: r.start, "dither phase (rad)":
            lambda r: float(r.params["esc.dither_phase"]),
            "intensity noise": lambda r: float(r.params["sensor.intensity_noise"]),
            "PSD limit (m)": lambda r: float(r.params["sensor.psd_limit_m"]),
            "gain": lambda r: float(r.params["sensor.gain"]),
            "ESC-only R_hat0 (m)": _r_hat0}


def sensitivity(runs: list[Run], method: str, od: float, metric: str) -> dict[str, tuple]:
    """For each unknown, the metric's median in the lower and upper half of its range over
    this cell's runs: which unknown moves the metric (a split of the band's own runs)."""
    rs = select(runs, method, od)
    out = {}
    for name, get in UNKNOWNS.items():
        if name == "ESC-only R_hat0 (m)" and method != "esc-only":
            continue
        x = np.array([get(r) for r in rs])
        y = np.array([r.value(metric) for r in rs])
        if len(set(x)) < 2:
            continue
        cut = float(np.median(x))
        low, high = y[x <= cut], y[x > cut]
        if len(low) and len(high):
            out[name] = (cut, float(np.median(low)), float(np.median(high)))
    return out
