"""A band as a forecast of one thesis number: its coverage, interval score and PIT.

The 10 to 90 % band is the central 80 % prediction interval (alpha = 0.2). It is scored as
Gneiting and Raftery (2007, JASA 102: 359, Eq. 43) score interval forecasts: the interval
score is the width plus 2 / alpha = 10 times the miss, scaled here by the thesis value so
entries of different units share one scale. A band holds the value or not (coverage), and the
thesis value's probability integral transform (PIT: the share of the band's runs below it,
half the ties counted) should be uniform over many entries if the bands are calibrated.

The verdict asks more than coverage: an entry is INSIDE only when the value lies in [p10, p90]
and at least ``MIN_IN_PRINTED`` of the runs land in the interval the value was printed to. A
band that reaches "never" (a run that did not settle) is no evidence either way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from models.identification import Interval

ALPHA = 0.2  # the band [p10, p90] is the central 1 - ALPHA interval
MIN_IN_PRINTED = 0.10  # share of runs in the printed interval an INSIDE entry needs
PIT_BINS = 5
INSIDE, OUTSIDE, NO_EVIDENCE = "INSIDE", "OUTSIDE", "no evidence"


def weighted_quantiles(values, weights, qs) -> list[float]:
    """Inverted-CDF quantiles: the first sorted value whose cumulative weight reaches q (equal
    weights give numpy's ``method="inverted_cdf"``)."""
    v = np.asarray(values, dtype=float)
    w = np.asarray(weights, dtype=float)
    order = np.argsort(v, kind="stable")
    v, w = v[order], w[order]
    cum = np.cumsum(w) / w.sum()
    return [float(v[min(int(np.searchsorted(cum, q - 1e-12)), len(v) - 1)]) for q in qs]


def interval_score(lo: float, hi: float, y: float, alpha: float = ALPHA) -> float:
    """Gneiting and Raftery's interval score of [lo, hi] for the value y (lower is better)."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return math.inf
    return (hi - lo) + (2.0 / alpha) * (max(lo - y, 0.0) + max(y - hi, 0.0))


def effective_size(weights) -> float:
    """Kish's effective sample size of a weighted set of runs."""
    w = np.asarray(weights, dtype=float)
    return float(w.sum() ** 2 / (w * w).sum()) if w.sum() > 0 else 0.0


@dataclass(frozen=True)
class Forecast:
    """One entry's band, weighted by the runs' weights (all 1 for the prior bands)."""

    values: tuple[float, ...]
    weights: tuple[float, ...]
    value: float  # the thesis value (for a range entry: the one its tables imply)
    printed: Interval  # the interval the thesis value was printed to

    @staticmethod
    def of(values, value: float, printed: Interval, weights=None) -> Forecast:
        v = tuple(float(x) for x in values)
        w = tuple(1.0 for _ in v) if weights is None else tuple(float(x) for x in weights)
        return Forecast(v, w, float(value), printed)

    @property
    def n(self) -> int:
        return len(self.values)

    @property
    def ess(self) -> float:
        return effective_size(self.weights)

    @property
    def quantiles(self) -> tuple[float, float, float]:
        """(median, p10, p90)."""
        med, lo, hi = weighted_quantiles(self.values, self.weights, (0.5, ALPHA / 2,
                                                                     1 - ALPHA / 2))
        return med, lo, hi

    @property
    def never(self) -> bool:
        return not all(math.isfinite(q) for q in self.quantiles)

    @property
    def covered(self) -> bool:
        """The thesis value in [p10, p90] of a band that never reaches never."""
        _, lo, hi = self.quantiles
        return not self.never and lo <= self.value <= hi

    @property
    def score(self) -> float:
        """The interval score over the thesis value (inf for a band that reaches never)."""
        _, lo, hi = self.quantiles
        return interval_score(lo, hi, self.value) / abs(self.value)

    def share(self, accept) -> float:
        """The weighted share of runs whose value ``accept`` takes."""
        w = np.asarray(self.weights)
        hit = np.array([bool(accept(v)) for v in self.values])
        return float(w[hit].sum() / w.sum()) if w.sum() > 0 else 0.0

    @property
    def in_printed(self) -> float:
        return self.share(lambda v: v in self.printed)

    @property
    def pit(self) -> float:
        below = self.share(lambda v: v < self.value)
        return below + 0.5 * self.share(lambda v: v == self.value)

    @property
    def verdict(self) -> str:
        if self.never:
            return NO_EVIDENCE
        return INSIDE if self.covered and self.in_printed >= MIN_IN_PRINTED else OUTSIDE


def pit_histogram(forecasts: list[Forecast], bins: int = PIT_BINS) -> list[int]:
    """How many entries' PIT falls in each of ``bins`` equal bins of [0, 1]."""
    counts = [0] * bins
    for f in forecasts:
        counts[min(int(f.pit * bins), bins - 1)] += 1
    return counts


@dataclass(frozen=True)
class Summary:
    """The scores of a set of entries."""

    n: int
    covered: int
    inside: int
    no_evidence: int
    median_score: float
    pit: list[int]


def summarize(forecasts: list[Forecast]) -> Summary:
    scores = [f.score for f in forecasts]
    return Summary(len(forecasts), sum(f.covered for f in forecasts),
                   sum(f.verdict == INSIDE for f in forecasts),
                   sum(f.verdict == NO_EVIDENCE for f in forecasts),
                   float(np.median(scores)) if scores else math.nan, pit_histogram(forecasts))


def wilson(share: float, n: float, z: float = 1.645) -> tuple[float, float]:
    """The Wilson score interval (90 % for z = 1.645) of a share observed over n (an
    effective) trials."""
    if n <= 0:
        return 0.0, 1.0
    centre = (share + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(share * (1 - share) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)
