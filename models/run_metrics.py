"""Metrics of a regulation run, computed from the measured range R (thesis Tables 5.5 to 5.9)."""

from __future__ import annotations

import math

import numpy as np

#: One period of the thesis's dither, 2 pi / w with w = 0.5 rad/s (thesis-facts).
DITHER_PERIOD_S = 2.0 * math.pi / 0.5


def final_window(values: np.ndarray, fraction: float = 0.2) -> np.ndarray:
    """The last ``fraction`` of a run (the 'final state' of thesis Tables 5.6 to 5.9)."""
    n = len(values)
    return values[n - max(1, int(round(n * fraction))):]


def stays_within(t: np.ndarray, R: np.ndarray, target: float, band: float) -> float | None:
    """First time after which every sample of R stays within ``band`` of ``target``."""
    outside = np.flatnonzero(np.abs(R - target) > band)
    if len(outside) == 0:
        return float(t[0]) if len(t) else None
    last = outside[-1]
    return float(t[last + 1]) if last + 1 < len(t) else None


def settling_time(t: np.ndarray, R: np.ndarray, fraction: float = 0.1) -> float | None:
    """Thesis Table 5.5: time to stay within 10 % of the final state (final = last-20 % mean)."""
    if len(R) == 0:
        return None
    final = float(final_window(R).mean())
    settled = stays_within(t, R, final, fraction * abs(final))
    return None if settled is None else settled - float(t[0])


def centred_mean(t: np.ndarray, x: np.ndarray, window: float) -> np.ndarray:
    """Mean of x over the samples within window / 2 of each sample's time (truncated at the
    ends of the run)."""
    c = np.concatenate(([0.0], np.cumsum(x)))
    lo = np.searchsorted(t, t - window / 2.0, side="left")
    hi = np.searchsorted(t, t + window / 2.0, side="right")
    return (c[hi] - c[lo]) / (hi - lo)


def settling_time_trend(t: np.ndarray, R: np.ndarray, fraction: float = 0.1,
                        window: float = DITHER_PERIOD_S) -> float | None:
    """Settling of R's trend: the same 10 % rule on a centred moving mean over one dither
    period, which removes the dither's own motion. The mean looks half a window ahead, so a
    run counts as settled no earlier than R itself first reaches the band."""
    if len(R) == 0:
        return None
    trend = settling_time(t, centred_mean(t, R, window), fraction)
    final = float(final_window(R).mean())
    inside = np.flatnonzero(np.abs(R - final) <= fraction * abs(final))
    if trend is None or len(inside) == 0:
        return None
    return max(trend, float(t[inside[0]] - t[0]))


def regulation_metrics(t: np.ndarray, R: np.ndarray, valid: np.ndarray, J: np.ndarray,
                       I: np.ndarray, PN: np.ndarray, FOV: np.ndarray,
                       segment_start: float = 0.0, R_opt: float | None = None) -> dict:
    """Settling, time to optimum and final means; invalid scans (no return) are left out."""
    ok = valid > 0
    seg = ok & (t >= segment_start)
    ts, Rs = t[seg], R[seg]
    tto = None
    if R_opt is not None and len(Rs):
        hit = stays_within(ts, Rs, R_opt, 0.1)
        tto = None if hit is None else hit - segment_start
    final = final_window(np.flatnonzero(np.ones_like(t, dtype=bool)))
    fv = final[ok[final]]

    def mean(x, idx):
        return float(x[idx].mean()) if len(idx) else None

    return {
        "settling_time_s": settling_time(ts, Rs),
        "settling_time_trend_s": settling_time_trend(ts, Rs),
        "time_to_optimum_s": tto,
        "final_mean_cost": mean(J, fv),
        "final_mean_intensity": mean(I, fv),
        "final_mean_pn": mean(PN, final),
        "final_mean_fov": mean(FOV, final),
        "final_mean_range_m": mean(R, fv),
        "valid_fraction": float(ok.mean()) if len(ok) else 0.0,
    }


def ei_accuracy(EI: np.ndarray, true_ei: np.ndarray) -> float | None:
    """Share of published EI values (EI > 0) that equal the true EI of the current OD."""
    published = EI > 0
    return float((EI[published] == true_ei[published]).mean()) if published.any() else None
