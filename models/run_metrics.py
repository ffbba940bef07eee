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
                       segment_start: float = 0.0, R_opt: float | None = None,
                       window: tuple[float, float] | None = None) -> dict:
    """Settling, time to optimum (to stay within 0.1 m of R_opt, and within ``window``, the
    ranges as good as it) and final means; invalid scans (no return) are left out."""
    ok = valid > 0
    seg = ok & (t >= segment_start)
    ts, Rs = t[seg], R[seg]
    tto = ttw = None
    if R_opt is not None and len(Rs):
        hit = stays_within(ts, Rs, R_opt, 0.1)
        tto = None if hit is None else hit - segment_start
    if window is not None and len(Rs):
        hit = stays_within(ts, Rs, 0.5 * (window[0] + window[1]), 0.5 * (window[1] - window[0]))
        ttw = None if hit is None else hit - segment_start
    final = final_window(np.flatnonzero(np.ones_like(t, dtype=bool)))
    fv = final[ok[final]]

    def mean(x, idx):
        return float(x[idx].mean()) if len(idx) else None

    return {
        "settling_time_s": settling_time(ts, Rs),
        "settling_time_trend_s": settling_time_trend(ts, Rs),
        "time_to_optimum_s": tto,
        "time_to_plateau_s": ttw,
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


# Streaming forms of the above, for runs too long to hold in memory: each takes its samples
# one at a time and gives the value the array form gives, bit for bit (tests/test_run_metrics.py).

def _pairwise(n: int):
    """A generator that is sent n floats and returns their sum as numpy's pairwise summation
    forms it (np.add.reduce of a contiguous float64 array: blocks of up to 128 in eight
    accumulators, halves split at a multiple of 8)."""
    if n < 8:
        res = 0.0
        for _ in range(n):
            res += yield
        return res
    if n <= 128:
        r = [0.0] * 8
        for j in range(8):
            r[j] = yield
        i = 8
        while i < n - n % 8:
            for j in range(8):
                r[j] += yield
            i += 8
        res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
        for _ in range(i, n):
            res += yield
        return res
    half = n // 2
    half -= half % 8
    left = yield from _pairwise(half)
    right = yield from _pairwise(n - half)
    return left + right


class StreamMean:
    """``float(np.mean(x))`` of a stream whose length n is known in advance."""

    def __init__(self, n: int) -> None:
        self.n, self.sum = n, None
        self._gen = _pairwise(n)
        try:
            next(self._gen)
        except StopIteration as done:
            self.sum = done.value

    def add(self, x: float) -> None:
        try:
            self._gen.send(x)
        except StopIteration as done:
            self.sum = done.value

    @property
    def value(self) -> float | None:
        """The mean (None for no samples)."""
        return self.sum / self.n if self.n else None


class StreamStaysWithin:
    """``stays_within`` of a stream of (t, R)."""

    def __init__(self, target: float, band: float) -> None:
        self.target, self.band = target, band
        self.first = self.after = None
        self.outside = self.pending = False

    def add(self, t: float, R: float) -> None:
        if self.first is None:
            self.first = t
        if abs(R - self.target) > self.band:
            self.outside, self.pending = True, True
        elif self.pending:
            self.after, self.pending = t, False

    @property
    def value(self) -> float | None:
        if not self.outside:
            return self.first
        return None if self.pending else self.after


def centred_mean_stream(samples, window: float):
    """``centred_mean`` of a stream of (t, x) with t increasing: yields (t, mean) in order,
    holding only the samples of one window. A sample's mean goes out when the first sample
    beyond its window comes (so every sample read before lies inside it: hi is the count so
    far); the samples before the window of the oldest one waiting are dropped (lo)."""
    from collections import deque

    half = window / 2.0
    times: deque[float] = deque()  # the held samples' times and the sums before each
    before: deque[float] = deque()
    waiting: deque[float] = deque()  # the times of the samples whose mean is still to come
    state = {"base": 0, "count": 0, "total": 0.0}

    def mean_of(t: float) -> tuple[float, float]:
        edge = t - half
        while times[0] < edge:
            times.popleft()
            before.popleft()
            state["base"] += 1
        return t, (state["total"] - before[0]) / (state["count"] - state["base"])

    for t, x in samples:
        while waiting and waiting[0] + half < t:
            yield mean_of(waiting.popleft())
        times.append(t)
        before.append(state["total"])
        state["total"] += x
        state["count"] += 1
        waiting.append(t)
    while waiting:
        yield mean_of(waiting.popleft())
