"""Extremum seeking controllers (thesis 2.4 and 4.2.2, Fig. 4.2).

``PerturbationESC`` is the thesis's classic sinusoidal-dither ESC with the decaying, resettable
dither; as deployed it has no washout (thesis-facts: the high-pass filter was left commented
out). ``NewtonESC`` is this project's ``improved`` design (see its
docstring for why). Both project their estimate onto [R_min, R_max]; the robot's ESC-only code
did not, so ``PerturbationESCParams.project`` can turn that off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from models.dither import DitherAmplitude, DitherParams
from models.stateful import Stateful


@dataclass(frozen=True)
class PerturbationESCParams:
    """Defaults are the deployed constants of thesis-facts."""

    gain: float = 0.01  # per update: R_hat <- R_hat - gain * J * a * sin(w t)  (K = 0.1 x 0.1)
    omega: float = 0.5  # rad/s
    update_period: float = 0.5  # s between updates
    decay_clock_step: float | None = None  # the decay clock's advance per update (None: period)
    demodulate_with_amplitude: bool = True  # thesis Eq. 2.25: the demodulation signal is a sin
    J_abn: float = 40.0
    J_stab: float = 30.0
    dither: DitherParams = field(default_factory=DitherParams)
    r_min: float = 0.5
    r_max: float = 4.7
    # Project R_hat and R_ref onto [r_min, r_max] (thesis 4.3.2). The robot's code does not.
    project: bool = True

    @property
    def clock_step(self) -> float:
        return self.update_period if self.decay_clock_step is None else self.decay_clock_step

    @property
    def continuous_gain(self) -> float:
        """k of dR_hat/dt = -k J a sin(w t), whose averaged rate is k a^2 J'' / 2 (Eq. 2.27)."""
        return self.gain / self.update_period


class PerturbationESC(Stateful):
    """Classic perturbation ESC; one ``update`` per cost sample."""

    def __init__(self, params: PerturbationESCParams, R0: float = 1.0) -> None:
        self.params = params
        self.dither = DitherAmplitude(params.dither)
        self.reset(R0)

    def reset(self, R0: float) -> None:
        self.R_hat = self._project(float(R0))
        self.t = 0.0
        self.dither.restart()
        self.R_ref = self.R_hat


    @property
    def a(self) -> float:
        return self.dither.a

    def _project(self, R: float) -> float:
        p = self.params
        return min(max(R, p.r_min), p.r_max) if p.project else R

    def update(self, J: float, R_meas: float | None = None, t: float | None = None) -> float:
        """One update; ``t`` is the dither's time (default: its own update clock)."""
        p = self.params
        t = self.t if t is None else t
        robot = p.dither.robot_counters  # the robot's code sets a first, then steps with it
        if robot:
            self.dither.update(J > p.J_abn, J < p.J_stab, p.clock_step)
        a = self.dither.a
        s = math.sin(p.omega * t)
        demod = a * s if p.demodulate_with_amplitude else s
        self.R_hat = self._project(self.R_hat - p.gain * J * demod)
        if not robot:
            a = self.dither.update(J > p.J_abn, J < p.J_stab, p.clock_step)
        self.R_ref = self._project(self.R_hat + a * s)
        self.t = t + p.update_period
        return self.R_ref


@dataclass(frozen=True)
class NewtonESCParams:
    omega: float = 1.0  # rad/s; fast enough to excite, slow enough for the carrier to follow
    update_period: float = 0.1  # one update per scan
    window: int = 40  # scans in the local quadratic fit (4 s)
    min_samples: int = 12
    # std of R in the window below which the fit is not trusted; below a_min / sqrt(2), the
    # spread of a followed a_min dither, or a converged estimate could never move again
    min_spread_m: float = 0.01
    newton_gain: float = 0.25  # fraction of the Newton step taken per update
    curvature_smoothing: float = 0.2  # weight of a new curvature fit at full excitation
    curvature_spread_m: float = 0.08  # window spread regarded as full excitation
    h_floor: float = 4.0  # curvature floor: flat or concave fits fall back to bounded steps
    max_step_m: float = 0.06  # per update (0.6 m/s)
    stable_distance_m: float = 0.04  # |g / h| below this counts as converged
    significance: float = 2.5  # gradient standard errors ignored as noise
    # The quadratic is local: samples further than this from R_hat (the approach, a jump) stay
    # out of the fit, or their curvature would freeze a wrong h_est at a small dither.
    local_radius_m: float = 0.3
    anchor_gain: float = 0.02  # per update, toward the model's optimum when the data can't tell
    innovation_sigmas: float = 5.0
    innovation_floor: float = 5.0  # cost units; innovations below this are never abnormal
    dither: DitherParams = field(default_factory=lambda: DitherParams(
        a0=0.08, decay_rate=0.25, a_min=0.02, n_abnormal=4, n_stable=5))
    r_min: float = 0.5
    # The robot's protection limit, 4.8 m (twist.py line 105): the thesis text's 4.7 m would
    # hold the ESC short of optima that lie against the limit (OD 0), where the robot's own
    # ESC, which does not project, holds the carrier.
    r_max: float = 4.8


class NewtonESC(Stateful):
    """Least-squares Newton ESC on the *measured* range (the project's ``improved`` preset).

    Why this design: the thesis's gradient ESC converges at k a^2 J''/2 (Eq. 2.27), and J'' of
    the cost varies by two orders of magnitude across ODs (about 2 at OD 0.6 to about 350 at
    OD 1.9 with the deployed cost), so no single gain is both fast and stable. A Newton step
    -g / h is invariant to that curvature. The gradient g and curvature h come from a
    least-squares quadratic fit of J against the range the LiDAR actually measured over a short
    window, so the phase lag of the carrier between R_ref and R does not bias the estimate (a
    demodulating ESC loses cos(phase lag) of its gradient), and averaging over the window
    filters sensor noise. Steps are bounded and the curvature floored, which keeps flat or
    boundary optima (OD 0, where J keeps falling up to R_max) moving at the bounded rate.
    The dither decays once the estimated distance to the optimum is small, and the step gain
    decays with it, so noise moves a converged estimate little; both reset (with the window
    cleared) when the cost departs from the fitted model: an environment change.
    """

    def __init__(self, params: NewtonESCParams, R0: float = 1.0) -> None:
        self.params = params
        self.dither = DitherAmplitude(params.dither)
        self.reset(R0)

    def reset(self, R0: float) -> None:
        p = self.params
        self.R_hat = float(np.clip(R0, p.r_min, p.r_max))
        self.t = 0.0
        self.dither.reset()
        self._clear()
        self.R_ref = self.R_hat

    def _clear(self) -> None:
        self.h_est: float | None = None
        self._R = np.zeros(self.params.window)
        self._J = np.zeros(self.params.window)
        self._anchors = np.full(self.params.window, np.nan)
        self._n = 0

    @property
    def a(self) -> float:
        return self.dither.a

    def _fit(self) -> tuple[float, float, float, float, float, float] | None:
        """Least-squares J = c + g x + h x^2 / 2 around the window mean R0.

        Returns (R0, c, g, h, residual std, standard error of g), or None while the window is
        too short or too narrow.
        """
        p = self.params
        n = min(self._n, p.window)
        near = self._local()
        R, J = self._R[:n][near], self._J[:n][near]
        n = len(R)
        if n < p.min_samples:
            return None
        centre = float(R.mean())
        x = R - centre
        spread = float(x.std())
        if spread < p.min_spread_m:
            return None
        A = np.column_stack((np.ones(n), x, 0.5 * x * x))
        coef, *_ = np.linalg.lstsq(A, J, rcond=None)
        resid = J - A @ coef
        sigma = float(np.sqrt((resid @ resid) / max(n - 3, 1)))
        se_g = sigma * float(np.sqrt(np.linalg.inv(A.T @ A)[1, 1]))
        # The curvature's variance grows as spread^-4: a small dither barely informs it, so it
        # is smoothed with a weight that falls with the spread.
        h = float(coef[2])
        w = p.curvature_smoothing * min(1.0, (spread / p.curvature_spread_m) ** 4)
        self.h_est = h if self.h_est is None else (1.0 - w) * self.h_est + w * h
        return centre, float(coef[0]), float(coef[1]), self.h_est, sigma, se_g

    def _local(self) -> np.ndarray:
        """Which of the window's samples are near enough to R_hat for its local fits."""
        n = min(self._n, self.params.window)
        return np.abs(self._R[:n] - self.R_hat) <= self.params.local_radius_m

    def _anchor_here(self) -> float | None:
        """The model's optimum as the window's scans give it at R_hat: the intercept at R_hat
        of a least-squares line of the window's anchors against their measured ranges.

        Under a mismatched plant the OD the scans point to depends on the range they were
        taken at, so the dither modulates the anchor (measured at OD 0.6 with the response
        exponent 0.2 low: the map falls from 4.8 m to 4.0 m between OD 0.6 and 0.7, and the
        per-scan anchor swung between 4.2 and 4.8 m with the dither while its mean stayed at
        4.64 m). The line takes that modulation out and averages the OD estimate's noise over
        the same local window the quadratic fit uses, where the raw anchor pulled R_hat out of
        the flat optimum.
        """
        p = self.params
        n = min(self._n, p.window)
        R, A = self._R[:n], self._anchors[:n]
        use = np.isfinite(A) & self._local()
        R, A = R[use], A[use]
        if len(A) == 0:
            return None
        if len(A) < p.min_samples or float(R.std()) < p.min_spread_m:
            return float(A.mean())
        x = R - self.R_hat
        coef, *_ = np.linalg.lstsq(np.column_stack((np.ones(len(x)), x)), A, rcond=None)
        return float(coef[0])

    def update(self, J: float, R_meas: float | None = None, anchor: float | None = None) -> float:
        """One update. ``anchor`` is a model's estimate of the optimum: where the measured
        gradient is not significant, R_hat relaxes toward it instead of staying put."""
        p = self.params
        R = self.R_ref if R_meas is None else R_meas
        fit = self._fit()
        i = self._n % p.window
        self._R[i], self._J[i] = R, J
        self._anchors[i] = np.nan if anchor is None else anchor
        self._n += 1
        stable = abnormal = False
        if fit is not None:
            centre, c, g0, h, sigma, se_g = fit
            x = R - centre
            innovation = J - (c + g0 * x + 0.5 * h * x * x)
            abnormal = innovation > max(p.innovation_sigmas * sigma, p.innovation_floor)
            hh = max(h, p.h_floor)
            g = g0 + h * (self.R_hat - centre)
            # Only the statistically significant part of the gradient moves the estimate, so
            # noise alone (a low-curvature or boundary optimum) does not make it wander.
            g_raw, g = g, math.copysign(max(abs(g) - p.significance * se_g, 0.0), g)
            # Steps shrink with the dither: near the optimum the same noise moves R_hat less.
            gain = p.newton_gain * self.dither.a / p.dither.a0
            step = min(max(-gain * g / hh, -p.max_step_m), p.max_step_m)
            here = self._anchor_here() if g == 0.0 and anchor is not None else None
            if here is not None:
                step = p.anchor_gain * (here - self.R_hat)
            # Trust region: never extrapolate the local fit beyond the ranges it has seen by
            # more than the dither explores around them, times how many noise thresholds the
            # slope stands above its noise. (A fixed 0.1 m, the goal's whole tolerance, let a
            # barely significant, noise-made gradient of a small-dither fit carry R_hat 0.12 m
            # out of the goal within a second: measured at OD 0.6 with the sensor gain 0.8;
            # a clear slope, after an environment change, still reaches as far as before.)
            # An estimate already outside that interval (the window slid on, the dither
            # decayed) may step back toward it but not further out.
            seen = self._R[: min(self._n, p.window)]
            margin = self.dither.a * max(1.0, abs(g_raw) / (p.significance * se_g)
                                         if se_g > 0.0 else math.inf)
            lo = min(float(seen.min()) - margin, self.R_hat)
            hi = max(float(seen.max()) + margin, self.R_hat)
            R_new = min(max(self.R_hat + step, lo), hi)
            self.R_hat = min(max(R_new, p.r_min), p.r_max)
            at_bound = self.R_hat in (p.r_min, p.r_max) and step * (self.R_hat - centre) >= 0
            # Converged only when even the unfiltered gradient says so: an insignificant but
            # real gradient keeps the dither up, which is what makes it significant.
            stable = abs(g_raw / hh) < p.stable_distance_m or at_bound
        resets = self.dither.resets
        a = self.dither.update(abnormal, stable, p.update_period)
        if self.dither.resets != resets:
            self._clear()
        self.R_ref = min(max(self.R_hat + a * math.sin(p.omega * self.t), p.r_min), p.r_max)
        self.t += p.update_period
        return self.R_ref
