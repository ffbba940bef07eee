"""Off-line model (thesis 5.2): Power2 and piecewise-PN fits, FOV, and the optimal ranges."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from models.cost import Cost
from models.detector import intensity_at_od, intensity_at_range
from models.features import fov
from models.thesis_tables import EI_OF_OD, TABLE_5_1, TABLE_5_2, THESIS_ODS


def power2(R, a: float, b: float, c: float):
    """MATLAB cftool's Power2 model f(R) = a R^b + c (thesis 5.2)."""
    return a * np.asarray(R, dtype=float) ** b + c


def fit_power2(R: np.ndarray, I: np.ndarray) -> tuple[float, float, float]:
    """Least-squares Power2 fit with scipy's curve_fit (off-line only: no FMU calls it)."""
    from scipy.optimize import curve_fit

    R, I = np.asarray(R, float), np.asarray(I, float)
    p0 = (float(np.interp(1.0, R[np.argsort(R)], I[np.argsort(R)])) - I.min(), -1.0, I.min())
    params, _ = curve_fit(power2, R, I, p0=p0, maxfev=20000,
                          bounds=([0.0, -6.0, -2000.0], [1e5, 0.0, 2000.0]))
    return tuple(float(v) for v in params)


@dataclass(frozen=True)
class PNFit:
    """PN = 20 for R <= break, then a polynomial tail (highest power first), clipped to [0, 20]."""

    break_m: float
    tail: tuple[float, ...] | None

    def __call__(self, R):
        R = np.asarray(R, dtype=float)
        if self.tail is None:
            return np.full_like(R, 20.0)
        return np.clip(np.where(R <= self.break_m, 20.0, np.polyval(self.tail, R)), 0.0, 20.0)


def _tail_sse(R, PN, degree):
    coef = np.polyfit(R, PN, degree)
    return coef, float(((np.polyval(coef, R) - PN) ** 2).sum())


def fit_pn_piecewise(R: np.ndarray, PN: np.ndarray, degree: int | str = "auto",
                     min_tail_points: int = 8) -> PNFit:
    """Fit Table 5.2's form: search the break, least-squares the tail (degree 1, 2 or BIC)."""
    order = np.argsort(R)
    R, PN = np.asarray(R, float)[order], np.asarray(PN, float)[order]
    if np.all(PN >= 19.5):
        return PNFit(float(R.max()), None)
    degrees = (1, 2) if degree == "auto" else (int(degree),)
    n = len(R)
    best: tuple[float, PNFit] | None = None
    candidates = np.unique(np.round(R[: n - min_tail_points], 2))
    for b in candidates:
        head, tail = R <= b, R > b
        sse_head = float(((PN[head] - 20.0) ** 2).sum())
        for d in degrees:
            coef, sse_tail = _tail_sse(R[tail], PN[tail], d)
            score = n * np.log((sse_head + sse_tail) / n + 1e-12) + (d + 2) * np.log(n)
            if best is None or score < best[0]:
                best = (score, PNFit(float(b), tuple(float(c) for c in coef)))
    return best[1]


@dataclass(frozen=True)
class PerformanceModel:
    """I(R) and PN(R) of one environment; FOV follows from them (thesis Eq. 4.1)."""

    intensity: Callable[[np.ndarray], np.ndarray]
    pn: Callable[[np.ndarray], np.ndarray]

    def fov(self, R):
        return fov(np.asarray(R, float), self.pn(R))

    def cost(self, cost: Cost, R):
        return cost(self.intensity(R), self.pn(R), self.fov(R))


def thesis_models() -> dict[float, PerformanceModel]:
    """Tables 5.1 and 5.2 as models; PN stays 20 beyond the last measured range."""
    models = {}
    for od in THESIS_ODS:
        spec = TABLE_5_2[od]
        models[od] = PerformanceModel(
            intensity=lambda R, p=TABLE_5_1[od]: power2(R, *p),
            pn=PNFit(spec["break"], spec["tail"]))
    return models


def fitted_model(R: np.ndarray, I: np.ndarray, PN: np.ndarray,
                 min_pn_for_intensity: float = 10.0) -> tuple[PerformanceModel, tuple, PNFit]:
    """Fit one environment's collect data: Power2 on scans with PN >= 10, PN piecewise on all."""
    R, I, PN = (np.asarray(v, float) for v in (R, I, PN))
    use = PN >= min_pn_for_intensity
    p = fit_power2(R[use], I[use])
    pn = fit_pn_piecewise(R[PN > 0], PN[PN > 0])
    return PerformanceModel(intensity=lambda r, p=p: power2(r, *p), pn=pn), p, pn


def optimal_range(model: PerformanceModel, cost: Cost, r_min: float = 0.5,
                  r_max: float = 4.7, step_m: float = 0.001) -> tuple[float, float]:
    """R_hat* = argmin J(R) on [r_min, r_max] (thesis Eq. 3.3): dense grid, then bounded refine."""
    grid = np.arange(r_min, r_max + step_m / 2, step_m)
    J = model.cost(cost, grid)
    i = int(np.nanargmin(J))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    x, fx = golden_section(lambda r: float(model.cost(cost, r)), float(lo), float(hi), 1e-6)
    return (x, fx) if fx <= J[i] else (float(grid[i]), float(J[i]))


def golden_section(f: Callable[[float], float], lo: float, hi: float,
                   xatol: float) -> tuple[float, float]:
    """The minimum of a unimodal f on [lo, hi] to within ``xatol`` (golden-section search, in
    numpy's stead of scipy's bounded Brent so that the ESC FMU needs no scipy)."""
    inv = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = lo, hi
    c, d = b - inv * (b - a), a + inv * (b - a)
    fc, fd = f(c), f(d)
    while b - a > xatol:
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - inv * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + inv * (b - a)
            fd = f(d)
    x = (a + b) / 2.0
    return x, f(x)


def optimal_ranges(models: Mapping[float, PerformanceModel], cost: Cost, r_min: float = 0.5,
                   r_max: float = 4.7) -> dict[float, float]:
    return {od: optimal_range(m, cost, r_min, r_max)[0] for od, m in models.items()}


def per_ei(per_od: Mapping[float, float]) -> dict[int, float]:
    """One R_hat* per EI: the nearest of its ODs' optima, the rule Table 5.4 follows."""
    out: dict[int, float] = {}
    for od, R in per_od.items():
        ei = EI_OF_OD[od]
        out[ei] = min(out.get(ei, np.inf), R)
    return dict(sorted(out.items()))


def _detected_fraction(R, od: float) -> np.ndarray:
    """The sensor's detection law on the door: the share of beams that return on average."""
    from models.detector import return_probability
    from models.sensor import SensorParams

    p = SensorParams()
    return return_probability(intensity_at_od(R, od), p.intensity_threshold, p.fading_sigma,
                              p.max_fading())


def interpolated_model(od: float) -> PerformanceModel:
    """Tables 5.1 and 5.2 at any OD: the detector response's intensity (Table 5.1 at the
    tabulated ODs, as the sensor), Table 5.2 interpolated linearly in OD, and beyond OD 1.9 the
    OD 1.9 curve scaled by the detection law's loss (the link budget, not an extrapolation)."""
    odc = min(max(od, THESIS_ODS[0]), THESIS_ODS[-1])
    i = max(j for j, o in enumerate(THESIS_ODS) if o <= odc) if odc < THESIS_ODS[-1] else len(
        THESIS_ODS) - 2
    lo, hi = THESIS_ODS[i], THESIS_ODS[i + 1]
    w = (odc - lo) / (hi - lo)
    pn_lo, pn_hi = (PNFit(TABLE_5_2[o]["break"], TABLE_5_2[o]["tail"]) for o in (lo, hi))

    def pn(R):
        table = (1 - w) * pn_lo(R) + w * pn_hi(R)
        if od <= THESIS_ODS[-1]:
            return table
        with np.errstate(invalid="ignore", divide="ignore"):
            loss = _detected_fraction(R, od) / _detected_fraction(R, THESIS_ODS[-1])
        return table * np.nan_to_num(np.clip(loss, 0.0, 1.0))

    return PerformanceModel(intensity=lambda R: intensity_at_od(R, float(od)), pn=pn)


@dataclass(frozen=True)
class OptimumMap:
    """R_hat*(OD) on a fine OD grid, and the OD a scan's (R, I) points to (thesis Eq. 2.6).

    beta = R^2 I carries the attenuation, so a single scan, read against the off-line intensity
    model, locates the environment on a continuous OD scale instead of four EI classes.
    """

    ods: np.ndarray
    ranges: np.ndarray

    def od_of(self, R: float, I: float) -> float:
        curve = intensity_at_range(R, self.ods)  # intensity_at_od at R, value for value
        return float(self.ods[int(np.argmin(np.abs(curve - I)))])

    def optimum(self, od: float) -> float:
        return float(np.interp(od, self.ods, self.ranges))


#: The OD grid of an optimum map: the ND filters' range with margin, in 0.02 steps.
DEFAULT_ODS = np.round(np.arange(-0.6, 2.6001, 0.02), 6)


def optimum_map(cost: Cost, r_min: float = 0.5, r_max: float = 4.7,
                ods: np.ndarray | None = None) -> OptimumMap:
    ods = DEFAULT_ODS.copy() if ods is None else ods
    ranges = np.array([optimal_range(interpolated_model(float(o)), cost, r_min, r_max,
                                     step_m=0.005)[0] for o in ods])
    return OptimumMap(ods, ranges)
