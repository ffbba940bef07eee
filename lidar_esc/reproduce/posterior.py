"""Experiment I's unknowns conditioned on the ESC-only rows, and the model-guided rows
predicted from them, held out.

**Step 1, conditioning (sees the ESC-only rows of Tables 5.5 to 5.9 at one OD, nothing else).**
Approximate Bayesian computation over the band sweep: each ESC-only run at the OD is as
likely as its metrics are near the five ESC-only entries. Its distance to an entry is how far
the run's value lies outside the interval the entry was printed to, in units of that metric's
spread over the cell's runs (the median absolute deviation, never below the printed
interval's half-width; settling times on a log scale, a run that never settled infinitely
far), less the closest run's: what no run reaches is the model's own error at that entry (a
discrepancy, the same for every run), and only how much further a run lies tells its
unknowns apart. A run's distance is the root mean square over the entries, and its weight
the Gaussian kernel exp(-D^2 / 2 eps^2) with eps the ``TOLERANCE_QUANTILE`` of the cell's
distances (the usual adaptive ABC tolerance). The sweep draws every unknown from its prior, so these
weights are the posterior's importance weights.

**Step 2, prediction (sees step 1's weights, never a model-guided number).** The model-guided
runs share some unknowns with the ESC-only runs: the sensor's (its intensity noise and PSD
limit) always, and, if both experiments started each OD from the same place, the start
(hypothesis ``SHARED``, the report's main one; ``INDEPENDENT`` draws the model-guided start
from its prior). A model-guided run's weight is the product, over the shared unknowns, of
the posterior-over-prior density ratio that step 1's weights give at its value (a
Nadaraya-Watson estimate; the start is discrete). The dither phase and the seed are each
run's own, and the model-guided gain has its own prior (the session ratio), so they carry no
weight. Their weighted bands are the posterior predictive bands of the held-out rows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lidar_esc.reproduce import bands as bd
from lidar_esc.reproduce.forecast import effective_size, weighted_quantiles
from models import identification as idf

CONDITION_ON = tuple(e for e in bd.ENTRIES if e.thesis is not None)  # Tables 5.5 to 5.9
TOLERANCE_QUANTILE = 0.25
START, NOISE, PSD = "start (m)", "intensity noise", "PSD limit (m)"
R_HAT0 = "ESC-only R_hat0 (m)"
SHARED, INDEPENDENT = "same start", "own start"
HYPOTHESES = {SHARED: (START, NOISE, PSD), INDEPENDENT: (NOISE, PSD)}
MAIN = SHARED
# The unknowns whose posterior the report shows (the ESC-only runs' own).
SHOWN = (START, "dither phase (rad)", NOISE, PSD, "gain", R_HAT0)
DISCRETE = (START, "gain", R_HAT0)
BANDWIDTH = 0.25  # of an unknown's prior range: the kernel of the density ratio


def _transform(e: bd.Entry, x: np.ndarray) -> np.ndarray:
    return np.log1p(np.maximum(x, 0.0)) if e.metric == bd.SETTLING[bd.MAIN_SETTLING] else x


def distances(runs: list[bd.Run], od: float, entries=CONDITION_ON) -> np.ndarray:
    """Each ESC-only run's distance to the ESC-only entries at this OD."""
    d2 = np.zeros(len(runs))
    for e in entries:
        iv = bd.thesis_interval(e, "esc-only", od)
        x = _transform(e, np.array([r.value(e.metric) for r in runs]))
        lo, hi = _transform(e, np.array([iv.lo, iv.hi]))
        finite = x[np.isfinite(x)]
        mad = 1.4826 * float(np.median(np.abs(finite - np.median(finite)))) if len(finite) else 0
        scale = max(mad, 0.5 * (hi - lo))
        off = np.where(x < lo, lo - x, np.where(x > hi, x - hi, 0.0))
        reached = off[np.isfinite(off)]
        off = off - (reached.min() if len(reached) else 0.0)  # the discrepancy
        d2 += (off / scale) ** 2
    return np.sqrt(d2 / len(entries))


def abc_weights(runs: list[bd.Run], od: float) -> np.ndarray:
    D = distances(runs, od)
    finite = D[np.isfinite(D)]
    if not len(finite):
        return np.zeros(len(runs))
    eps = max(float(np.quantile(finite, TOLERANCE_QUANTILE)), 1e-9)
    return np.exp(-0.5 * (D / eps) ** 2)


def _prior_range(name: str) -> tuple[float, float]:
    return {NOISE: (0.0, idf.INTENSITY_NOISE_MAX), PSD: idf.PSD_LIMIT_RANGE_M,
            START: idf.START_RANGE_M, "dither phase (rad)": idf.PHASE_RANGE}[name]


def density_ratio(name: str, x_cond: np.ndarray, w: np.ndarray, x: np.ndarray) -> np.ndarray:
    """posterior / prior density of one unknown at the values x, from the conditioned runs'
    values and weights (runs drawn from the prior)."""
    mean = w.mean()
    if mean <= 0:
        return np.zeros(len(x))
    if name in DISCRETE:
        out = np.zeros(len(x))
        for v in np.unique(x):
            at = x_cond == v
            out[x == v] = w[at].mean() / mean if at.any() else 0.0
        return out
    lo, hi = _prior_range(name)
    h = BANDWIDTH * (hi - lo)
    K = np.exp(-0.5 * ((x[:, None] - x_cond[None, :]) / h) ** 2)
    return (K @ w) / K.sum(axis=1) / mean


@dataclass(frozen=True)
class Conditioned:
    """One OD: the ESC-only runs with their posterior weights, and the model-guided runs with
    their predictive weights under each hypothesis."""

    od: float
    esc_only: list[bd.Run]
    w: np.ndarray
    model_guided: list[bd.Run]
    v: dict[str, np.ndarray]

    @property
    def ess(self) -> float:
        return effective_size(self.w)


def condition(runs: list[bd.Run], od: float) -> Conditioned:
    eo = bd.select(runs, "esc-only", od)
    mg = bd.select(runs, "model-guided", od)
    w = abc_weights(eo, od) if eo else np.zeros(0)
    v = {}
    for hyp, shared in HYPOTHESES.items():
        weight = np.ones(len(mg))
        for name in shared:
            x_cond = np.array([r.unknown(name) for r in eo])
            x = np.array([r.unknown(name) for r in mg])
            weight = weight * density_ratio(name, x_cond, w, x)
        v[hyp] = weight
    return Conditioned(od, eo, w, mg, v)


def weights(conds: list[Conditioned], hypothesis: str = MAIN) -> dict[int, float]:
    """Run id -> weight, for ``bands.cells``: ESC-only runs their posterior, model-guided runs
    their predictive weight under the hypothesis."""
    out = {}
    for c in conds:
        out.update({id(r): float(x) for r, x in zip(c.esc_only, c.w, strict=True)})
        out.update({id(r): float(x) for r, x in zip(c.model_guided, c.v[hypothesis],
                                                   strict=True)})
    return out


def summary(values, w=None) -> str:
    """mean [p10, p90] of one unknown's values, weighted."""
    v = np.asarray(values, dtype=float)
    w = np.ones(len(v)) if w is None else np.asarray(w, dtype=float)
    if not len(v) or w.sum() <= 0:
        return "-"
    mean = float((v * w).sum() / w.sum())
    _, lo, hi = weighted_quantiles(v, w, (0.5, 0.1, 0.9))
    return f"{mean:.3g} [{lo:.3g}, {hi:.3g}]"


def shares(values, w=None) -> str:
    """The weighted share of each value of a discrete unknown."""
    v = np.asarray(values, dtype=float)
    w = np.ones(len(v)) if w is None else np.asarray(w, dtype=float)
    if not len(v) or w.sum() <= 0:
        return "-"
    return ", ".join(f"{x:g}: {w[v == x].sum() / w.sum():.0%}" for x in np.unique(v))


def r_hat0_shares(c: Conditioned) -> tuple[float, float]:
    """Prior and posterior share of the ESC-only runs that start their ESC at 2 m."""
    fixed = np.array([r.method == "esc-only" for r in c.esc_only])
    if not len(fixed) or c.w.sum() <= 0:
        return math.nan, math.nan
    return float(fixed.mean()), float(c.w[fixed].sum() / c.w.sum())
