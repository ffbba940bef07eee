"""Experiment I's Tables 5.5 to 5.9 as bands over the unknowns (the ``bands`` sweep).

Each (method, OD) cell pools the runs on the identified plant over every start, seed, dither
phase, intensity noise, PSD limit and gain stratum. A band is the median and the 10 to 90 %
quantiles (inverted-CDF, so a run that never settled counts as never); the thesis value is the
interval it was printed to (``models.identification.printed``), and a band is INSIDE when it
overlaps that interval.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lidar_esc.reproduce import analysis as an
from lidar_esc.reproduce.runs import RunSpec
from models import identification as idf
from models import thesis_tables as tt
from models.identification import Interval

ODS = tt.TABLE_5_5_ODS
ROW = {"model-guided": "model-guided", "esc-only": "esc-only"}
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
    plant: str  # identified or calibrated
    start: float
    seed: int
    params: dict
    metrics: dict

    def value(self, name: str) -> float:
        v = self.metrics.get(name)
        return np.inf if v is None else float(v)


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


def select(runs: list[Run], method: str, od: float, plant: str = "identified") -> list[Run]:
    return [r for r in runs if r.method == method and r.od == od and r.plant == plant]


def thesis_interval(e: Entry, method: str, od: float) -> Interval:
    if e.thesis is None:
        return idf.final_state(method, od).R
    value = e.thesis[ROW[method]][ODS.index(od)]
    return idf.printed(value, cap=20.0 if e.metric == "final_mean_pn" else None)


def _thesis_text(e: Entry, method: str, od: float) -> str:
    if e.thesis is None:
        return thesis_interval(e, method, od).fmt("{:.2f}")
    return f"{e.thesis[ROW[method]][ODS.index(od)]}"


@dataclass(frozen=True)
class Cell:
    entry: Entry
    method: str
    od: float
    band: Band
    thesis: Interval

    @property
    def inside(self) -> bool:
        return self.band.overlaps(self.thesis)

    @property
    def verdict(self) -> str:
        v = "INSIDE" if self.inside else "OUTSIDE"
        return v + (" (identification input)" if self.identified else "")

    @property
    def identified(self) -> bool:
        return self.entry.identifies and self.method == idf.IDENTIFICATION_ROWS


def cells(runs: list[Run], ods, entries=ENTRIES, plant: str = "identified") -> list[Cell]:
    out = []
    for e in entries:
        for method in ROW:
            for od in ods:
                b = band(r.value(e.metric) for r in select(runs, method, od, plant))
                if b.n:
                    out.append(Cell(e, method, od, b, thesis_interval(e, method, od)))
    return out


def band_table(cs: list[Cell], ods) -> str:
    from lidar_esc.reproduce.checks import table

    parts = []
    for e in dict.fromkeys(c.entry.table for c in cs):
        e = next(c.entry for c in cs if c.entry.table == e)
        rows = []
        for method in ROW:
            row = [method]
            for od in ods:
                c = next((c for c in cs if c.entry is e and c.method == method and c.od == od),
                         None)
                row += (["-"] * 3 if c is None else
                        [_thesis_text(e, method, od), c.band.fmt(e.fmt), c.verdict])
            rows.append(row)
        header = ["method"] + [h for od in ods for h in (f"OD {od:g} thesis", "model",
                                                         "verdict")]
        parts += [f"**{e.table}**", table(header, rows)]
    return "\n\n".join(parts)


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
    cal = {(r.start, r.seed): r.value(metric) for r in select(runs, method, od, "calibrated")}
    return [(r.value(metric), cal[(r.start, r.seed)]) for r in select(runs, method, od)
            if (r.start, r.seed) in cal]


UNKNOWNS = {"start (m)": lambda r: r.start, "dither phase (rad)":
            lambda r: float(r.params["esc.dither_phase"]),
            "intensity noise": lambda r: float(r.params["sensor.intensity_noise"]),
            "PSD limit (m)": lambda r: float(r.params["sensor.psd_limit_m"]),
            "gain": lambda r: float(r.params["sensor.gain"])}


def sensitivity(runs: list[Run], method: str, od: float, metric: str) -> dict[str, tuple]:
    """For each unknown, the metric's median in the lower and upper half of its range over
    this cell's runs: which unknown moves the metric (a split of the band's own runs)."""
    rs = select(runs, method, od)
    out = {}
    for name, get in UNKNOWNS.items():
        x = np.array([get(r) for r in rs])
        y = np.array([r.value(metric) for r in rs])
        if len(set(x)) < 2:
            continue
        cut = float(np.median(x))
        low, high = y[x <= cut], y[x > cut]
        if len(low) and len(high):
            out[name] = (cut, float(np.median(low)), float(np.median(high)))
    return out
