"""Metrics of a regulation run, computed from the measured range R (thesis Tables 5.5 to 5.9).

Each is computed once, streaming: its samples come in blocks (numpy arrays, in time order), so
that a run of any length is scored in memory that does not grow with it, and the value is the
one numpy gives over the whole arrays, bit for bit, however the samples are cut into blocks
(tests/test_run_metrics.py): a mean is numpy's pairwise mean, laid out from the count known in
advance. The array forms (``stays_within``, ``settling_time``, ``settling_time_trend``) are
the same code given one block.
"""

from __future__ import annotations

import math

import numpy as np

#: One period of the thesis's dither, 2 pi / w with w = 0.5 rad/s (thesis-facts).
DITHER_PERIOD_S = 2.0 * math.pi / 0.5
#: Values numpy's pairwise summation adds in one unrolled loop (numpy's PW_BLOCKSIZE).
_PAIRWISE_BLOCK = 128


def final_window(values: np.ndarray, fraction: float = 0.2) -> np.ndarray:
    """The last ``fraction`` of a run (the 'final state' of thesis Tables 5.6 to 5.9)."""
    n = len(values)
    return values[n - max(1, int(round(n * fraction))):]


def window_start(n: int) -> int:
    """The index at which ``final_window`` of n samples starts."""
    return n - len(final_window(range(n)))


def _leaves(n: int):
    """numpy's pairwise summation of n values as a tree: yields each leaf's length in order,
    is sent its sum, and returns the total (halves split at a multiple of 8)."""
    if n <= _PAIRWISE_BLOCK:
        return (yield n)
    half = n // 2
    half -= half % 8
    left = yield from _leaves(half)
    right = yield from _leaves(n - half)
    return left + right


class PairwiseMean:
    """``float(np.mean(x))`` of x given in blocks, its length n known in advance: each leaf
    of numpy's summation tree is summed by numpy (``np.add.reduce`` of at most 128 values is
    that leaf's loop) and the leaves are added as numpy adds them."""

    def __init__(self, n: int) -> None:
        self.n, self.sum = n, None
        self._tree = _leaves(n)
        self._need = next(self._tree)
        self._parts: list[np.ndarray] = []
        self._have = 0
        if self._need == 0:
            self._send(0.0)

    def add(self, x: np.ndarray) -> None:
        x = np.asarray(x, dtype=float)
        while len(x) and self.sum is None:
            part, x = x[: self._need - self._have], x[self._need - self._have:]
            self._parts.append(part)
            self._have += len(part)
            if self._have == self._need:
                leaf = np.concatenate(self._parts) if len(self._parts) > 1 else part
                self._send(float(np.add.reduce(np.ascontiguousarray(leaf))))

    def _send(self, leaf_sum: float) -> None:
        self._parts, self._have = [], 0
        try:
            self._need = self._tree.send(leaf_sum)
        except StopIteration as done:
            self.sum = done.value

    @property
    def value(self) -> float | None:
        """The mean (None for no samples)."""
        return self.sum / self.n if self.n else None


class StaysWithin:
    """The first time after which every sample stays within ``band`` of ``target`` (the
    first sample's time if none leaves it, None if the last one is outside)."""

    def __init__(self, target: float, band: float) -> None:
        self.target, self.band = target, band
        self.first = self.after = None
        self.outside = self.pending = False

    def add(self, t: np.ndarray, x: np.ndarray) -> None:
        if not len(t):
            return
        if self.first is None:
            self.first = float(t[0])
        out = np.flatnonzero(np.abs(x - self.target) > self.band)
        if len(out):
            self.outside = True
            self.pending = out[-1] + 1 == len(t)
            if not self.pending:
                self.after = float(t[out[-1] + 1])
        elif self.pending:
            self.after, self.pending = float(t[0]), False

    @property
    def value(self) -> float | None:
        if not self.outside:
            return self.first
        return None if self.pending else self.after


class CentredMean:
    """The mean of x over the samples within ``window`` / 2 of each sample's time (truncated
    at the ends), for samples given in blocks with t increasing: ``add`` returns (t, mean) of
    the samples whose window is complete, ``finish`` the rest. It holds one window of samples:
    their times and the running sums before each (a cumulative sum, as ``np.cumsum`` adds)."""

    def __init__(self, window: float) -> None:
        self.half = window / 2.0
        self._t = np.zeros(0)
        self._c = np.zeros(1)  # the sum of every sample before each held one, and after the last
        self._next = 0  # the first held sample whose mean is still to come
        self._started = False

    def add(self, t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if not len(t):
            return np.zeros(0), np.zeros(0)
        sums = (np.cumsum(np.concatenate(([self._c[-1]], x)))[1:] if self._started else
                np.cumsum(x))
        self._started = True
        self._t = np.concatenate((self._t, t))
        self._c = np.concatenate((self._c, sums))
        # a sample's window is complete once a later sample lies beyond it
        ready = int(np.searchsorted(self._t[self._next:] + self.half, self._t[-1], "left"))
        return self._emit(ready)

    def finish(self) -> tuple[np.ndarray, np.ndarray]:
        return self._emit(len(self._t) - self._next)

    def _emit(self, count: int) -> tuple[np.ndarray, np.ndarray]:
        t = self._t[self._next:self._next + count]
        lo = np.searchsorted(self._t, t - self.half, side="left")
        hi = np.searchsorted(self._t, t + self.half, side="right")
        mean = (self._c[hi] - self._c[lo]) / (hi - lo)
        self._next += count
        keep = (int(np.searchsorted(self._t, self._t[self._next] - self.half, "left"))
                if self._next < len(self._t) else len(self._t))
        self._t, self._c, self._next = self._t[keep:], self._c[keep:], self._next - keep
        return t, mean


class Settling:
    """Thesis Table 5.5's settling of n samples (t, R), given in blocks in two passes
    (``first``, then ``second``): the time from the first sample after which R stays within
    ``fraction`` of its final state (the mean of its last 20 %), raw and as R's trend (its
    centred mean over one dither period, which removes the dither's own motion; the mean
    looks half a window ahead, so the trend counts as settled no earlier than R first reaches
    the band). ``targets`` (name: (target, band)) are times R stays within a fixed band, from
    the first pass."""

    def __init__(self, n: int, fraction: float = 0.1, window: float = DITHER_PERIOD_S,
                 targets: dict[str, tuple[float, float]] | None = None) -> None:
        self.n, self.fraction, self.window = n, fraction, window
        self._from, self._k, self._k_trend = window_start(n), 0, 0
        self._final, self._final_trend = PairwiseMean(n - self._from), PairwiseMean(n - self._from)
        self.targets = {k: StaysWithin(*v) for k, v in (targets or {}).items()}
        self._trend = CentredMean(window)

    def first(self, t: np.ndarray, R: np.ndarray) -> None:
        """The first pass: the final means, the fixed targets."""
        self._final.add(R[max(self._from - self._k, 0):])
        self._k += len(R)
        self._add_final_trend(*self._trend.add(t, R))
        for hit in self.targets.values():
            hit.add(t, R)

    def _add_final_trend(self, t: np.ndarray, trend: np.ndarray) -> None:
        self._final_trend.add(trend[max(self._from - self._k_trend, 0):])
        self._k_trend += len(trend)

    def start_second(self) -> None:
        self._add_final_trend(*self._trend.finish())
        final, trend = self._final.value, self._final_trend.value
        self._settled = StaysWithin(final, self.fraction * abs(final)) if self.n else None
        self._settled_trend = (StaysWithin(trend, self.fraction * abs(trend)) if self.n
                               else None)
        self._trend, self._inside, self._t0 = CentredMean(self.window), None, None

    def second(self, t: np.ndarray, R: np.ndarray) -> None:
        """The second pass: when R and its trend stay within the band of their final state."""
        if not len(t):
            return
        self._t0 = float(t[0]) if self._t0 is None else self._t0
        self._settled.add(t, R)
        self._settled_trend.add(*self._trend.add(t, R))
        if self._inside is None:
            inside = np.flatnonzero(np.abs(R - self._settled.target) <= self._settled.band)
            self._inside = float(t[inside[0]]) if len(inside) else None

    def result(self) -> tuple[float | None, float | None]:
        """(settling time, settling time of the trend), each None if it never settles."""
        if not self.n:
            return None, None
        self._settled_trend.add(*self._trend.finish())
        raw, trend = self._settled.value, self._settled_trend.value
        raw = None if raw is None else raw - self._t0
        if trend is None or self._inside is None:
            return raw, None
        return raw, max(trend - self._t0, self._inside - self._t0)


def stays_within(t: np.ndarray, R: np.ndarray, target: float, band: float) -> float | None:
    """First time after which every sample of R stays within ``band`` of ``target``."""
    hit = StaysWithin(target, band)
    hit.add(np.asarray(t, dtype=float), np.asarray(R, dtype=float))
    return hit.value


def settling_times(t: np.ndarray, R: np.ndarray, fraction: float = 0.1,
                   window: float = DITHER_PERIOD_S) -> tuple[float | None, float | None]:
    """``Settling`` of arrays: (raw, trend)."""
    t, R = np.asarray(t, dtype=float), np.asarray(R, dtype=float)
    s = Settling(len(t), fraction, window)
    s.first(t, R)
    s.start_second()
    s.second(t, R)
    return s.result()


def settling_time(t: np.ndarray, R: np.ndarray, fraction: float = 0.1) -> float | None:
    """Thesis Table 5.5: time to stay within 10 % of the final state (final = last-20 % mean)."""
    return settling_times(t, R, fraction)[0]


def settling_time_trend(t: np.ndarray, R: np.ndarray, fraction: float = 0.1,
                        window: float = DITHER_PERIOD_S) -> float | None:
    """Settling of R's trend (a centred mean over one dither period)."""
    return settling_times(t, R, fraction, window)[1]
