"""LS02A-like triangulation LiDAR (thesis 2.1, 5.1 and Appendix A; thesis-facts).

Geometry: the central 20 beams at 1 degree spacing. A flat target normal to the carrier's x axis
at distance D is seen by beam k at range D / cos(heading + theta_k), at that angle of incidence.

Every beam goes through one link budget (``models.link_budget``): its signal S is the target's
reflectivity at that beam's incidence (``models.materials``), relative to the door's mean over
the 20 beams of a scan at normal heading (what Table 5.1's mean intensities saw), x 10^-OD x
exp(-2 gamma R) x (1 m / R)^2. The detector response (``models.detector``, calibrated on
Table 5.1) turns S into the reported intensity, and a beam returns when that intensity, faded,
exceeds the detector threshold and its range is inside the position-sensitive detector's limit.

The driver's arithmetic is the robot's (thesis-facts; its n301n_lidar.cpp and prc_pub.cpp):
a beam reports its range in whole millimetres and its intensity as 100 x one byte, the width
of the laser spot on the detector in pixels. A spot of (analog) width w covers floor(w) or
floor(w) + 1 pixels, as its sub-pixel position falls; that position moves with every scan's
range noise, so it is drawn uniformly and the count is floor(w + u), u ~ U[0, 1): E[count] = w,
so the calibration (E[I | valid] = Table 5.1) holds through the steps of 100. The scan's
features are then formed as prc_pub.cpp forms them (``models.features``).

The detection fading has two parts: a fixed per-beam pattern (the beam-to-beam gain spread,
drawn once per sensor from the seed as exact Gaussian quantiles) and a temporal part drawn per
scan and bounded at ``fading_bound_sigma`` of its own sigma. Together they reproduce Table
5.2's loss of points; see ``tests/test_sensor_calibration.py`` for the measured fit.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from statistics import NormalDist

import numpy as np

from models import detector
from models.environment import Environment
from models.link_budget import log10_signal
from models.materials import material

# The mismatch studies' bounds on a sensor off its calibration (a gain of 10 is ten sensors).
MAX_RESPONSE_GAIN = 10.0
MAX_EXPONENT_SHIFT = 1.0
MAX_INTENSITY_NOISE = 1.0  # relative 1-sigma
PSD_LIMITS_M = (1.0, 10.0)  # the band a PSD limit may be set in (mismatch studies)


@dataclass(frozen=True)
class SensorParams:
    """Sensor constants. The intensity ones were calibrated against thesis Table 5.2."""

    n_beams: int = 20
    beam_spacing_deg: float = 1.0
    range_noise_frac: float = 0.005  # 1-sigma range noise as a fraction of distance
    range_noise_clip_frac: float = 0.019  # Appendix A: accuracy better than 2 % of distance
    intensity_threshold: float = 243.5  # fitted to Table 5.2 (the LS02A's nominal is 200)
    fading_sigma: float = 0.202  # log-normal detection fading, fitted to Table 5.2
    fading_temporal_fraction: float = 0.2  # std share of fading that changes scan to scan
    fading_bound_sigma: float = 4.0  # the temporal fading is clipped at this many of its sigma
    # Reported (analog) intensity noise, 1-sigma relative, before the driver's steps of 100.
    # An unknown: the thesis gives no figure; its in-experiment scatter bounds it
    # (models.identification.noise_bound).
    intensity_noise_frac: float = 0.05
    intensity_step: float = 100.0  # n301n_lidar.cpp: intensities[i] = 100 * intensity_width
    range_step_m: float = 0.001  # n301n_lidar.cpp: ranges[i] = range / 1000.0 (range in mm)
    # thesis 5.2: the PSD limits range to about 4.5 to 5 m (Table 5.2 keeps PN = 20 to 4.5 m,
    # so the outer beams reach 4.5 / cos 9.5 deg = 4.56 m; Appendix A and 5.1: up to 5 m).
    psd_range_limit_m: float = 4.9
    min_range_m: float = 0.1  # Appendix A
    # A sensor off its calibration (model-mismatch studies): the response times this gain, its
    # curves' exponents b plus this shift. 1 and 0: the calibrated LS02A of Table 5.1.
    response_gain: float = 1.0
    response_exponent_shift: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.response_gain)
                and 0.0 < self.response_gain <= MAX_RESPONSE_GAIN):
            raise ValueError(f"gain must be in (0, {MAX_RESPONSE_GAIN:g}] (1: as calibrated), "
                             f"got {self.response_gain}")
        if not (math.isfinite(self.response_exponent_shift)
                and abs(self.response_exponent_shift) <= MAX_EXPONENT_SHIFT):
            raise ValueError(f"exponent_shift must be in [-{MAX_EXPONENT_SHIFT:g}, "
                             f"{MAX_EXPONENT_SHIFT:g}] (0: as calibrated), got "
                             f"{self.response_exponent_shift}")
        if not (math.isfinite(self.intensity_noise_frac)
                and 0.0 <= self.intensity_noise_frac <= MAX_INTENSITY_NOISE):
            raise ValueError(f"intensity_noise must be in [0, {MAX_INTENSITY_NOISE:g}] (a "
                             f"relative 1-sigma), got {self.intensity_noise_frac}")
        lo, hi = PSD_LIMITS_M
        if not (math.isfinite(self.psd_range_limit_m) and lo <= self.psd_range_limit_m <= hi):
            raise ValueError(f"psd_limit_m must be in [{lo:g}, {hi:g}] m, got "
                             f"{self.psd_range_limit_m}")

    def beam_angles(self) -> np.ndarray:
        k = np.arange(self.n_beams) - (self.n_beams - 1) / 2.0
        return np.deg2rad(k * self.beam_spacing_deg)

    def pattern_quantiles(self) -> np.ndarray:
        """The fixed pattern's exact Gaussian quantiles, before scaling and shuffling."""
        inv = NormalDist().inv_cdf
        return np.array([inv((k + 0.5) / self.n_beams) for k in range(self.n_beams)])

    def max_fading(self) -> float:
        """The largest |ln fading| a beam can get: the bound of detection."""
        fixed = math.sqrt(1.0 - self.fading_temporal_fraction**2) * self.fading_sigma
        temporal = self.fading_temporal_fraction * self.fading_sigma * self.fading_bound_sigma
        return fixed * float(np.abs(self.pattern_quantiles()).max()) + temporal


@functools.lru_cache(maxsize=64)
def _material(name: str):
    return material(name)


@functools.lru_cache(maxsize=64)
def _full_band(clip: float, s: float) -> np.ndarray:
    from models.normal import ndtr

    return ndtr(clip / s) - ndtr(-clip / s)  # P(the clipped range noise lies in its band)


@functools.lru_cache(maxsize=64)
def _max_fading(params: SensorParams) -> float:
    return params.max_fading()  # 20 inverse normal CDFs: once per set of constants


@dataclass
class Scan:
    """One scan's beams. Invalid beams carry range 0 and intensity 0, like the LS02A driver."""

    ranges: np.ndarray
    intensities: np.ndarray
    valid: np.ndarray


@dataclass
class BeamOptics:
    """Noise-free per-beam quantities for one pose."""

    ranges: np.ndarray
    hit: np.ndarray
    observed: np.ndarray  # E[I | valid] of each beam: the calibrated response


class LidarSensor:
    """A seeded LS02A-like sensor. The same seed gives identical scans."""

    DERIVED = ("_memo",)  # models.stateful: the last scan's aim, rebuilt when missing
    _memo: _Aim | None = None

    def __init__(self, params: SensorParams | None = None, seed: int = 0) -> None:
        self.params = params or SensorParams()
        self._theta = self.params.beam_angles()
        # Table 5.1 is the mean over the 20 beams, each seeing the door at its own incidence:
        # reflectivities are relative to the door as that calibration scan saw it on average.
        self._door_scan = float(np.mean(material("wooden_door").reflectivity(self._theta)))
        self.reset(seed)

    def reset(self, seed: int) -> None:
        p = self.params
        self.rng = np.random.default_rng(seed)
        # Exact Gaussian quantiles, shuffled: the fixed pattern's spread is exact for any seed.
        quantiles = p.pattern_quantiles()
        fixed = math.sqrt(1.0 - p.fading_temporal_fraction**2)
        self.pattern = fixed * p.fading_sigma * self.rng.permutation(quantiles)

    def optics(self, x: float, y: float, heading: float, env: Environment) -> BeamOptics:
        """Per-beam range, hit mask and calibrated response, without noise."""
        p = self.params
        phi = heading + self._theta
        cos, tan = np.cos(phi), np.tan(phi)
        ranges = np.full(p.n_beams, np.inf)
        rho = np.zeros(p.n_beams)
        for seg in env.segments:
            dx = seg.x - x
            if dx <= 0.0:
                continue
            r = np.where(cos > 1e-6, dx / np.maximum(cos, 1e-6), np.inf)
            y_hit = y + dx * tan
            nearer = (y_hit >= seg.y_min) & (y_hit <= seg.y_max) & (r < ranges)
            ranges = np.where(nearer, r, ranges)
            rho = np.where(nearer, material(seg.material).reflectivity(phi), rho)
        rho = rho * (env.reflectivity / self._door_scan)
        hit = np.isfinite(ranges) & (rho > 0.0)
        r = np.where(hit, ranges, 1.0)
        log_s = log10_signal(np.where(hit, rho, 1.0), env.od, env.gamma, r)
        observed = np.where(hit, detector.intensity(log_s, r, p.response_gain,
                                                     p.response_exponent_shift), 0.0)
        return BeamOptics(ranges=np.where(hit, ranges, 0.0), hit=hit, observed=observed)

    def scan(self, x: float, y: float, heading: float, env: Environment) -> Scan:
        """One noisy scan at the carrier pose. Always draws the same number of variates.

        ``optics`` and ``_noisy`` written for speed: the same arithmetic, value for value
        (``tests/test_fast_paths.py`` holds it to the plain version), in fewer numpy calls."""
        p = self.params
        o = self._beams(x, y, heading, env)
        rng = self.rng
        z = rng.standard_normal(3 * p.n_beams)  # three draws of n_beams, as one
        phase = rng.random(p.n_beams)  # the spot's sub-pixel position
        return self._noisy(o, z, phase)

    def _noisy(self, o: BeamOptics, z: np.ndarray, phase: np.ndarray) -> Scan:
        """The scan of beams ``o`` with standard normals ``z`` (range noise, temporal fading,
        intensity noise: n_beams each) and uniforms ``phase``."""
        p = self.params
        n = p.n_beams
        clip = p.range_noise_clip_frac
        range_noise = np.minimum(np.maximum(z[:n] * p.range_noise_frac, -clip), clip)
        b = p.fading_bound_sigma
        fading = self.pattern + (p.fading_temporal_fraction * p.fading_sigma
                                 * np.minimum(np.maximum(z[n:2 * n], -b), b))
        s = p.intensity_noise_frac
        noise = np.exp(s * z[2 * n:] - 0.5 * s * s)  # mean 1
        measured = np.rint(o.ranges * (1.0 + range_noise) / p.range_step_m) * p.range_step_m
        detection = o.observed * np.exp(fading)
        analog = np.minimum(o.observed * noise, detector.MAX_INTENSITY)
        intensity = p.intensity_step * np.floor(analog / p.intensity_step + phase)
        intensity = np.minimum(intensity, detector.MAX_INTENSITY)
        valid = (o.hit & (detection > p.intensity_threshold)
                 & (measured <= p.psd_range_limit_m) & (measured >= p.min_range_m))
        return Scan(ranges=np.where(valid, measured, 0.0),
                    intensities=np.where(valid, intensity, 0.0), valid=valid)

    def _beams(self, x: float, y: float, heading: float, env: Environment) -> BeamOptics:
        """``optics``, value for value: the forward case (every beam's cos(phi) above 1e-6)
        skips what cannot change the result there; anything else is ``optics`` itself. What
        depends on the heading and the environment only is kept from the last scan."""
        memo = self._aim(heading, env)
        if not memo.forward:
            return self.optics(x, y, heading, env)
        if memo.wall is None:
            return self._forward(x, y, env, memo)
        dx = memo.wall.x - x
        if dx <= 0.0:  # behind the carrier: no segment seen
            return _no_return(self.params.n_beams)
        if not math.isfinite(dx / memo.cos_min):  # a range beyond any float: not memo's hit
            return self._forward(x, y, env, memo)
        # optics' np.maximum(cos, 1e-6) is cos here
        return self._respond(dx / memo.cos, memo.hit, memo.every, memo.log_rho_od, memo.fog)

    def _aim(self, heading: float, env: Environment) -> _Aim:
        """The kept aim, taken again when the heading or the environment changed."""
        memo = self._memo
        if memo is None or memo.heading != heading or memo.env is not env:
            memo = self._memo = _Aim(self, heading, env)
        return memo

    def _forward(self, x: float, y: float, env: Environment, memo: _Aim) -> BeamOptics:
        """The forward case over any layout of segments."""
        p = self.params
        cos, tan = memo.cos, memo.tan
        ranges = rho = None  # None: no segment seen yet (every range infinite)
        for k, seg in enumerate(env.segments):
            dx = seg.x - x
            if dx <= 0.0:
                continue
            r = dx / cos  # optics' np.maximum(cos, 1e-6) is cos here
            if seg.y_min == -math.inf and seg.y_max == math.inf and ranges is None:
                ranges, rho = r, memo.reflectivity(k)
                continue
            y_hit = y + dx * tan
            nearer = (y_hit >= seg.y_min) & (y_hit <= seg.y_max)
            if ranges is not None:
                nearer &= r < ranges
            if not nearer.any():
                continue
            refl = memo.reflectivity(k)
            if ranges is None:
                ranges, rho = np.where(nearer, r, np.inf), np.where(nearer, refl, 0.0)
            else:
                ranges, rho = np.where(nearer, r, ranges), np.where(nearer, refl, rho)
        if ranges is None:
            return _no_return(p.n_beams)
        rho = rho * memo.scale
        hit = np.isfinite(ranges) & (rho > 0.0)
        every = bool(hit.all())
        log_rho_od = np.log10(rho if every else np.where(hit, rho, 1.0)) - env.od
        return self._respond(ranges, hit, every, log_rho_od, memo.fog)

    def _respond(self, ranges: np.ndarray, hit: np.ndarray, every: bool,
                 log_rho_od: np.ndarray, fog: float, width: int | None = None) -> BeamOptics:
        """The beams' calibrated response at ``ranges`` (the hit ones), from the link budget's
        log10(rho) - OD and fog coefficient 2 gamma / ln 10 (``models.link_budget``).
        ``width``: the beams are several scans of ``width`` (``detector.Response.nodes``)."""
        r = ranges if every else np.where(hit, ranges, 1.0)
        two_log_r = 2.0 * np.log10(r)
        log_s = log_rho_od
        if fog:  # 0 for clear air: subtracting 0 * R changes nothing
            log_s = log_s - fog * r
        log_s = log_s - two_log_r
        p = self.params
        observed = detector.response(p.response_gain, p.response_exponent_shift).of_beams(
            log_s, r, two_log_r, width)
        if every:
            return BeamOptics(ranges=ranges, hit=hit, observed=observed)
        return BeamOptics(ranges=np.where(hit, ranges, 0.0), hit=hit,
                          observed=np.where(hit, observed, 0.0))

    def expected_returns(self, x: float, y: float, heading: float,
                         env: Environment) -> tuple[np.ndarray, BeamOptics]:
        """Noise-free return probability of each beam (the 'noiseless sensor'); the optics
        are the scan's own (``_beams``, ``optics`` value for value), so a search over ranges
        at one heading keeps its aim."""
        p = self.params
        o = self._beams(x, y, heading, env)
        prob = detector.return_probability(o.observed, p.intensity_threshold, p.fading_sigma,
                                           _max_fading(p))
        return np.where(o.hit, prob * self._in_range_probability(o.ranges), 0.0), o

    def expected_returns_grid(self, xs: np.ndarray, y: float, heading: float,
                              env: Environment) -> tuple[np.ndarray, BeamOptics] | None:
        """``expected_returns`` at each carrier x of ``xs`` (one row a position, the same
        values as a call per position), for one wall across the whole view, seen by every
        beam, at ranges and signals whose log10 stays below 1e300 / (the number of values) in
        size (so no sum over them overflows: the detector's check for a signal beyond any
        float holds for every row and for the grid); None for anything else (call it per
        position). The optics' arrays are flat, row after row."""
        memo = self._aim(heading, env)
        if not (memo.forward and memo.wall is not None and memo.every):
            return None
        dx = memo.wall.x - np.asarray(xs, dtype=float)
        ranges = (dx[:, None] / memo.cos).ravel()  # optics' np.maximum(cos, 1e-6) is cos here
        if not (dx > 0.0).all() or not np.isfinite(ranges).all():
            return None
        # |log10 S| and the detector's |OD| are at most this (log10 of the band's ranges <= 0.7)
        r_lo, r_hi = float(ranges.min()), float(ranges.max())
        bound = (float(np.abs(memo.log_rho_od).max()) + memo.fog * r_hi + 2.0 * max(
            abs(math.log10(r_lo)), abs(math.log10(r_hi))) + 2.0)
        if not bound * ranges.size < 1e300:
            return None
        n, rows = self.params.n_beams, len(dx)
        o = self._respond(ranges, np.tile(memo.hit, rows), True, np.tile(memo.log_rho_od, rows),
                          memo.fog, width=n)
        p = self.params
        prob = detector.return_probability(o.observed, p.intensity_threshold, p.fading_sigma,
                                           _max_fading(p))
        prob = np.where(o.hit, prob * self._in_range_probability(o.ranges), 0.0)
        return prob.reshape(rows, n), o

    def _in_range_probability(self, ranges: np.ndarray) -> np.ndarray:
        """P(the noisy measured range lies in [min_range, PSD limit]), as ``scan`` decides."""
        from models.normal import ndtr

        p = self.params
        clip, s = p.range_noise_clip_frac, p.range_noise_frac
        n = len(ranges)
        bounds = np.empty(2 * n)  # hi, then lo: one ndtr over both (it is elementwise)
        with np.errstate(divide="ignore", invalid="ignore"):
            np.divide(p.psd_range_limit_m, ranges, out=bounds[:n])
            np.divide(p.min_range_m, ranges, out=bounds[n:])
            bounds -= 1.0
            bounds /= s
        np.minimum(np.maximum(bounds, -clip / s, out=bounds), clip / s, out=bounds)  # np.clip
        phi = ndtr(bounds)
        return np.where(ranges > 0.0, (phi[:n] - phi[n:]) / _full_band(clip, s), 0.0)


def _no_return(n: int) -> BeamOptics:
    return BeamOptics(ranges=np.zeros(n), hit=np.zeros(n, dtype=bool), observed=np.zeros(n))


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False  # shared by every scan at this aim: never changed in place
    return a


class _Aim:
    """What a scan's optics take from the heading and the environment alone, computed by the
    same numpy calls the scan made before, once per heading and environment (a carrier that
    does not turn scans at one heading for a whole run)."""

    def __init__(self, sensor: LidarSensor, heading: float, env: Environment) -> None:
        self.heading, self.env = heading, env
        self.cos = _frozen(np.cos(heading + sensor._theta))
        self.cos_min = float(self.cos.min())
        self.forward = self.cos_min > 1e-6
        if not self.forward:
            return
        self.tan = _frozen(np.tan(heading + sensor._theta))
        self._refl: dict[int, np.ndarray] = {}
        self.scale = env.reflectivity / sensor._door_scan
        gamma = env.gamma
        self.fog = (2.0 * gamma / math.log(10.0)) if gamma else 0.0
        seg = env.segments[0] if len(env.segments) == 1 else None
        self.wall = seg if seg and seg.y_min == -math.inf and seg.y_max == math.inf else None
        if self.wall is None:
            return
        rho = self.reflectivity(0) * self.scale
        self.hit = _frozen(rho > 0.0)  # every range in front is finite (checked per scan)
        self.every = bool(self.hit.all())
        self.log_rho_od = _frozen(np.log10(rho if self.every else np.where(self.hit, rho, 1.0))
                                  - env.od)

    def reflectivity(self, k: int) -> np.ndarray:
        """Segment k's reflectivity at each beam's incidence."""
        if k not in self._refl:
            seg = self.env.segments[k]
            self._refl[k] = _frozen(_material(seg.material).reflectivity_forward(self.cos,
                                                                                  self.tan))
        return self._refl[k]
