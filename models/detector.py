"""The LS02A's detector: received signal S (``models.link_budget``) -> reported intensity.

Table 5.1 is the mean intensity of valid returns on the wooden door at seven ODs, that is at
seven known signal levels S_j(R) = 10^-OD_j / R^2 at every range. It therefore calibrates the
detector response I = F(S, R), and nothing else:

* **Inside the calibrated band** (0.5 m <= R <= 4.9 m, 10^-1.9 <= S R^2 <= 1) F is Table 5.1,
  interpolated linearly in log S between the seven curves. Where two fitted curves cross (OD 1.5
  and 1.9 below 0.72 m) the seven values at that range are replaced by their isotonic
  least-squares fit (pool adjacent violators), so F never decreases with S.
* **Below the band** (a weaker signal than the door through OD 1.9: stronger filters, fog, dim
  targets) the detector is linear, I = F(S_1.9, R) S / S_1.9: the link budget itself, with no
  fitted coefficient carried beyond the data. Table 5.1's weak end is compressed (its log-slope
  per OD between OD 1.5 and 1.9 is 0.03 to 0.19, as if a gain control held the intensity up);
  the linear detector assumes that gain is spent at OD 1.9, so just beyond it the intensity
  falls ten times faster per OD than inside the band.
* **Above the band** (brighter than the door at OD 0) F keeps the compression of its top band,
  I = F(S_0, R) (S / S_0)^p with p the log-slope between the OD 0 and 0.2 curves (clipped to
  [0, 1]), up to the largest intensity the LS02A reports: its driver publishes 100 x one byte
  (the robot's ``n301n_lidar.cpp``: ``intensities[i] = 100 * intensity_width``), so 25500.
* **Outside 0.5 to 4.9 m** (the ranges Table 5.1 was measured over; 4.9 m is the PSD limit)
  F's own range dependence is held at the nearest calibrated range: only the budget's S changes.

Detection is a threshold on the faded intensity: a beam returns when F(S, R) exp(f) > T, with f
the beam's log-normal fading. F is monotone in S, so this is a threshold on the faded signal,
S exp(f') > F^-1(T; R), through the same budget. The intensity a returned beam *reports* is F
times its own 5 % noise, drawn apart from f, so that E[I | valid] = F is what Table 5.1
measured (a returned beam can report less than T). T = 243.5 and sigma_f = 0.202 were fitted to
Table 5.2 (PN RMS <= 1.3 points at all seven ODs; ``tests/test_sensor_calibration.py``); the
LS02A's nominal threshold is 200 (thesis 5.2). The fading is bounded (``SensorParams``), so a
signal whose intensity times the largest fading stays below T never returns.

Only numpy is needed at run time (the sensor FMU imports this module).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from models.thesis_tables import TABLE_5_1, THESIS_ODS

R_CAL_MIN = 0.5  # thesis 5.2: the data were taken from 0.5 m outward
R_CAL_MAX = 4.9  # the PSD limit (SensorParams.psd_range_limit_m): no return beyond it
MAX_INTENSITY = 25500.0  # the driver's 100 x one byte
_ODS = np.array(THESIS_ODS)
_A, _B, _C = (np.array([TABLE_5_1[o][k] for o in THESIS_ODS])[:, None] for k in range(3))
_LO, _SPAN = _ODS[:-1], _ODS[1:] - _ODS[:-1]  # each interval's start and width
# odc in [_ODS[0], _ODS[-1]]: how many inner nodes lie at or below it is its interval, what
# min(searchsorted(_ODS, odc, side="right") - 1, len(_ODS) - 2) gives
_INNER = _ODS[1:-1]


def _isotonic_decreasing(y: np.ndarray) -> np.ndarray:
    """Least-squares non-increasing fit of each column of y (rows ordered by OD).

    The closed form min over j <= i of max over k >= i of mean(y[j..k]), vectorized.
    """
    n = y.shape[0]
    csum = np.vstack([np.zeros((1, y.shape[1])), np.cumsum(y, axis=0)])
    out = np.empty_like(y)
    for i in range(n):
        best = np.full(y.shape[1], np.inf)
        for j in range(i + 1):
            k = np.arange(i, n)
            means = (csum[k + 1] - csum[j]) / (k + 1 - j)[:, None]
            best = np.minimum(best, means.max(axis=0))
        out[i] = best
    return out


def node_intensities(R: np.ndarray, b_shift: float = 0.0) -> np.ndarray:
    """The seven calibrated intensities at ranges R (7 x n), non-increasing in OD.

    ``b_shift`` adds to every curve's exponent b: a sensor whose response differs from the
    calibration's (a model-mismatch study; 0 is Table 5.1)."""
    Rc = np.clip(np.asarray(R, dtype=float).reshape(1, -1), R_CAL_MIN, R_CAL_MAX)
    curves = _A * Rc ** (_B + b_shift) + _C
    if np.all(curves[1:] <= curves[:-1]):
        return curves
    return _isotonic_decreasing(curves)


def intensity(log10_s: np.ndarray, R: np.ndarray, gain: float = 1.0,
              b_shift: float = 0.0) -> np.ndarray:
    """Expected reported intensity F(S, R) of a beam with signal log10 S at range R.

    ``gain`` scales the response (a sensor whose intensity is off its calibration) and
    ``b_shift`` its curves' exponents; both are 1 and 0 for the calibrated LS02A."""
    log10_s = np.asarray(log10_s, dtype=float)
    shape = np.broadcast_shapes(log10_s.shape, np.shape(R))
    u = np.broadcast_to(log10_s, shape).reshape(-1)
    R = np.broadcast_to(np.asarray(R, dtype=float), shape).reshape(-1)
    nodes = gain * node_intensities(R, b_shift)
    Rc = np.clip(R, R_CAL_MIN, R_CAL_MAX)
    od = -u - 2.0 * np.log10(Rc)  # the door's OD that gives this signal at Rc
    odc = np.clip(od, _ODS[0], _ODS[-1])
    i = np.clip(np.searchsorted(_ODS, odc, side="right") - 1, 0, len(_ODS) - 2)
    w = (odc - _ODS[i]) / (_ODS[i + 1] - _ODS[i])
    cols = np.arange(u.size)
    inside = (1.0 - w) * nodes[i, cols] + w * nodes[i + 1, cols]
    with np.errstate(over="ignore", invalid="ignore"):
        below = nodes[-1] * 10.0 ** (_ODS[-1] - od)  # linear detector
        top = np.clip(np.log10(nodes[0] / nodes[1]) / (_ODS[1] - _ODS[0]), 0.0, 1.0)
        above = nodes[0] * 10.0 ** (top * (_ODS[0] - od))
    out = np.where(od > _ODS[-1], below, np.where(od < _ODS[0], above, inside))
    # The driver's ceiling holds in every branch (a gained or reshaped response reaches it
    # inside the band too), so F stays monotone in S.
    return np.where(np.isfinite(u), np.minimum(out, MAX_INTENSITY), 0.0).reshape(shape)


class Response:
    """``intensity`` for the beams of one scan, with its set-up done once per sensor: the same
    arithmetic, value for value, in fewer numpy calls (a scan calls it at 10 Hz).

    ``of_beams(u, R, two_log10_R)`` is ``intensity(u, R, gain, b_shift)`` for finite log10
    signals ``u`` at ranges ``R`` (1-D), given 2 log10 R (the link budget computed it)."""

    def __init__(self, gain: float = 1.0, b_shift: float = 0.0) -> None:
        self.gain, self.b_shift = gain, b_shift
        self._exponent = _B + b_shift

    def nodes(self, Rc: np.ndarray, width: int | None = None) -> np.ndarray:
        """``gain * node_intensities(Rc, b_shift)`` for ranges already in the calibrated band.

        ``width``: Rc holds several scans of ``width`` beams, one after the other, and each
        scan's nodes are what its own call would give (the isotonic fit, which is not exact
        for curves already in order, is applied to the scans whose curves cross only)."""
        curves = _A * Rc ** self._exponent + _C
        ordered = curves[1:] <= curves[:-1]
        if width is None or width == Rc.size:
            if not ordered.all():
                curves = _isotonic_decreasing(curves)
        elif not ordered.all():
            crossed = ~ordered.reshape(-1, Rc.size // width, width).all(axis=(0, 2))
            cols = (np.flatnonzero(crossed)[:, None] * width + _columns(width)).ravel()
            curves[:, cols] = _isotonic_decreasing(curves[:, cols])
        return curves if self.gain == 1.0 else self.gain * curves  # x * 1.0 is x

    def of_beams(self, u: np.ndarray, R: np.ndarray, two_log10_R: np.ndarray,
                 width: int | None = None) -> np.ndarray:
        """R is one range per signal u, or one range for all of them. ``width``: u and R
        hold several scans of ``width`` beams (``nodes``), each value
        what its scan's own call gives, for signals too small in size for any sum over them
        to overflow (``LidarSensor.expected_returns_grid`` makes sure), so that the check
        below decides alike for the grid and for every scan."""
        ranges = R.tolist()
        clipped = min(ranges) < R_CAL_MIN or max(ranges) > R_CAL_MAX
        Rc = np.minimum(np.maximum(R, R_CAL_MIN), R_CAL_MAX) if clipped else R  # np.clip
        nodes = self.nodes(Rc, width)
        od = -u - (2.0 * np.log10(Rc) if clipped else two_log10_R)
        ods = od.tolist()
        if not math.isfinite(sum(ods)):  # a signal of 0 or one beyond any float
            if width is not None:  # each scan's own sum decides there: not one of its cases
                raise ValueError("of_beams over several scans takes signals whose sum is "
                                 "finite only")
            return intensity(u, R, self.gain, self.b_shift)
        lo, hi = min(ods), max(ods)
        inside = lo >= _ODS[0] and hi <= _ODS[-1]
        odc = od if inside else np.minimum(np.maximum(od, _ODS[0]), _ODS[-1])  # np.clip
        i = np.searchsorted(_INNER, odc, side="right")  # the interval, 0 .. len(_ODS) - 2
        w = (odc - _LO[i]) / _SPAN[i]
        # nodes[i, cols] and nodes[i + 1, cols], as flat takes (one index array for both)
        n = R.size
        at = i * n + _columns(n) if n > 1 else i
        flat = nodes.ravel()
        out = (1.0 - w) * flat.take(at) + w * flat.take(at + n)
        if not inside:  # each beam's value as on the beams beyond the band alone, kept there
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                if hi > _ODS[-1]:  # linear detector
                    np.copyto(out, nodes[-1] * 10.0 ** (_ODS[-1] - od), where=od > _ODS[-1])
                if lo < _ODS[0]:
                    top = np.minimum(np.maximum(np.log10(nodes[0] / nodes[1])
                                                / (_ODS[1] - _ODS[0]), 0.0), 1.0)  # np.clip
                    np.copyto(out, nodes[0] * 10.0 ** (top * (_ODS[0] - od)),
                              where=od < _ODS[0])
        return np.minimum(out, MAX_INTENSITY, out=out)


@functools.lru_cache(maxsize=8)
def _columns(n: int) -> np.ndarray:
    return np.arange(n)


@functools.lru_cache(maxsize=64)
def response(gain: float, b_shift: float) -> Response:
    """The Response of a sensor with this gain and exponent shift (one per mismatch case)."""
    return Response(gain, b_shift)


def return_probability(mean_intensity: np.ndarray, threshold: float, sigma: float,
                       bound: float) -> np.ndarray:
    """P(I exp(f) > T) for fading f ~ N(0, sigma^2) truncated to [-bound, bound] (in ln)."""
    from models.normal import ndtr

    mean_intensity = np.asarray(mean_intensity, dtype=float)
    with np.errstate(divide="ignore"):
        margin = np.log(np.maximum(mean_intensity, 0.0) / threshold)
    lo, span = _fading_band(bound, sigma)
    p = (ndtr(np.minimum(np.maximum(margin, -bound), bound) / sigma) - lo) / span  # np.clip
    return np.where(mean_intensity > 0.0, p, 0.0)


@functools.lru_cache(maxsize=64)
def _fading_band(bound: float, sigma: float) -> tuple:
    from models.normal import ndtr

    return ndtr(-bound / sigma), ndtr(bound / sigma) - ndtr(-bound / sigma)


def intensity_at_od(R: np.ndarray, od: np.ndarray) -> np.ndarray:
    """F for the door at optical density od: Table 5.1 at a tabulated OD, the response between
    and beyond (the off-line model's intensity curve)."""
    R = np.asarray(R, dtype=float)
    od = np.broadcast_to(np.asarray(od, dtype=float), R.shape)
    return intensity(-od - 2.0 * np.log10(R), R)


def intensity_at_range(R: float, od: np.ndarray) -> np.ndarray:
    """``intensity_at_od(np.full(od.shape, R), od)`` value for value, for a 1-D grid of ODs:
    F along the grid at one range, its calibration nodes taken once instead of once per OD
    (an OD estimate reads the whole grid every scan)."""
    if not (math.isfinite(R) and R > 0.0) or od.size == 0:
        return intensity_at_od(np.full(od.shape, R), od)
    Rv = np.array([R])
    two_log_r = 2.0 * np.log10(Rv)
    return response(1.0, 0.0).of_beams(-od - two_log_r, Rv, two_log_r)
