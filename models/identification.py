"""Experiment I's in-experiment plant, identified from the thesis's ESC-only rows alone.

The thesis gives the final states of Experiment I (Tables 5.6 to 5.9), not the plant they ran
on. Two things about that plant can be read from the tables without touching the results the
model is asked to reproduce, if the rows are split:

* **Identification** uses the ESC-only rows of Tables 5.7 to 5.9 (and 5.6 for the noise bound).
* **Validation** uses the model-guided rows, which no identified number may depend on
  (``tests/test_identification.py`` checks it by perturbing them).

Every table entry is known only to its printed precision: an entry with one decimal lies
within +/- 0.05, an integer within +/- 0.5, and a PN never exceeds 20. Intervals propagate
that rounding, so an identified value is an interval, never a point.

**Gain.** At a final state the robot measured the mean intensity I (Table 5.7) at the range
R = sqrt(360 FOV / (3.14 PN)) that Tables 5.8 and 5.9 imply (Eq. 4.1 as its prc_pub.cpp
computed it). Table 5.1 gives the intensity of the calibration at that range, so the plant's
response gain (``SensorParams.response_gain``) is I / I_5.1(R). Neglected, each below 0.1 %:
the final state's range wobble (I is convex in R: +0.03 % at OD 0.6 for a 0.2 m dither), and
the integer mean of prc_pub.cpp (at most 1 intensity unit low).

**Between the experiments.** The model-guided rows ran on another day than the ESC-only ones,
and the plant moved between them: the gain a model-guided row implies differs from its OD's
identified gain by 3 to 5 % (``session_ratio``). The model-guided runs' gain is therefore the
identified gain times a session ratio r, whose size no table of the predicted OD may set: at
each OD, |r - 1| is bounded by the largest difference the *other* ODs' rows state
(``session_spread``, leave-one-OD-out), and the sign is unknown. Which rows each number sees is
in ``SEES``.

**Noise.** A final state's mean cost exceeds the cost of its mean features by the scatter
E[J] - J(E[I], E[PN], E[FOV]) >= 0 (J is convex in I and PN, linear in FOV), and sensor noise
is one part of that scatter, the loop's own motion another. A consistent ESC-only row's scatter
therefore bounds the sensor's intensity noise from above (``noise_bound``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from models import thesis_tables as tt
from models.cost import cost_preset
from models.features import ROBOT_PI

IDENTIFICATION_ROWS = "esc-only"
VALIDATION_ROWS = "model-guided"

# Experiment I's unknowns that no table identifies, with their documented ranges:
#: The carrier's start (m from the target). The thesis gives none for Experiment I (for
#: Experiment II "the distance ... is arbitrary"); inside the robot's protection limits, 0.7
#: and 4.8 m (twist.py), by 0.1 m, a start is the loop's and not protection's.
START_RANGE_M = (0.8, 4.7)
#: The PSD's range limit: Table 5.2 keeps all 20 points to 4.5 m at OD 0 to 0.8, so the outer
#: beams (9.5 deg) reach 4.5 / cos(9.5 deg) = 4.56 m; thesis 4.3.2 and 5.1: the LS02A "can
#: reach 5 m".
PSD_LIMIT_RANGE_M = (4.56, 5.0)
#: The beam intensity noise's upper bound, noise_bound() (tests/test_identification.py
#: recomputes it); its lower bound is 0, the driver's steps of 100 alone.
INTENSITY_NOISE_MAX = 0.215
#: The dither's phase at the start: the robot's sin(w t) ran on the ROS clock, uniform.
PHASE_RANGE = (0.0, 2.0 * math.pi)


@dataclass(frozen=True)
class Interval:
    lo: float
    hi: float

    @property
    def mid(self) -> float:
        return 0.5 * (self.lo + self.hi)

    def __contains__(self, x: float) -> bool:
        return self.lo <= x <= self.hi

    def overlaps(self, other: Interval) -> bool:
        return self.lo <= other.hi and other.lo <= self.hi

    def fmt(self, spec: str = "{:.3f}") -> str:
        return f"[{spec.format(self.lo)}, {spec.format(self.hi)}]"


def printed(value: float, cap: float | None = None) -> Interval:
    """The interval a printed table entry stands for: +/- half its last digit."""
    half = 0.5 if isinstance(value, int) else 0.05  # the tables print integers as int
    lo, hi = value - half, value + half
    return Interval(lo, min(hi, cap) if cap is not None else hi)


@dataclass(frozen=True)
class FinalState:
    """One row's final state at one OD, each entry as the interval it was printed to."""

    cost: Interval
    I: Interval
    PN: Interval
    FOV: Interval

    @property
    def R(self) -> Interval:
        """Eq. 4.1 inverted (3.14 for pi, as prc_pub.cpp): R grows with FOV, falls with PN."""
        def r(fov, pn):
            return math.sqrt(360.0 * fov / (ROBOT_PI * pn))
        return Interval(r(self.FOV.lo, self.PN.hi), r(self.FOV.hi, self.PN.lo))


def final_state(method: str, od: float, tables: dict | None = None) -> FinalState:
    """Tables 5.6 to 5.9's entries of one row at one OD (``tables``: a replacement of
    ``TABLES``, for tests that perturb them)."""
    t = tables or TABLES
    i = tt.TABLE_5_5_ODS.index(od)
    return FinalState(printed(t["cost"][method][i]), printed(t["I"][method][i]),
                      printed(t["PN"][method][i], cap=20.0), printed(t["FOV"][method][i]))


TABLES = {"cost": tt.TABLE_5_6_COST, "I": tt.TABLE_5_7_INTENSITY, "PN": tt.TABLE_5_8_PN,
          "FOV": tt.TABLE_5_9_FOV}


def gain_of(state: FinalState, od: float) -> Interval:
    """I / I_5.1(R) over the state's intervals; Table 5.1's curves fall with R."""
    i51_far = float(tt.table_5_1_intensity(od, state.R.hi))
    i51_near = float(tt.table_5_1_intensity(od, state.R.lo))
    return Interval(state.I.lo / i51_near, state.I.hi / i51_far)


def identified_gain(od: float, tables: dict | None = None) -> Interval:
    """The plant's response gain at this OD, from the ESC-only row alone."""
    return gain_of(final_state(IDENTIFICATION_ROWS, od, tables), od)


@dataclass(frozen=True)
class Validation:
    """The held-out model-guided row against what the identified gain predicts."""

    od: float
    identified: Interval  # gain, from the ESC-only row
    held_out: Interval  # gain the model-guided row itself implies (never used to build)
    predicted_I: Interval  # identified gain x Table 5.1 at the model-guided row's range
    thesis_I: float  # Table 5.7, model-guided

    @property
    def error(self) -> Interval:
        """Relative error of the prediction against the held-out intensity."""
        return Interval(self.predicted_I.lo / self.thesis_I - 1.0,
                        self.predicted_I.hi / self.thesis_I - 1.0)


def validate(od: float) -> Validation:
    g = identified_gain(od)
    mg = final_state(VALIDATION_ROWS, od)
    i51 = Interval(float(tt.table_5_1_intensity(od, mg.R.hi)),
                   float(tt.table_5_1_intensity(od, mg.R.lo)))
    i = tt.TABLE_5_5_ODS.index(od)
    return Validation(od, g, gain_of(mg, od), Interval(g.lo * i51.lo, g.hi * i51.hi),
                      float(tt.TABLE_5_7_INTENSITY[VALIDATION_ROWS][i]))


def session_ratio(od: float, tables: dict | None = None) -> Interval:
    """The model-guided row's gain over the ESC-only row's at one OD (both from their printed
    intervals): how much the plant moved between the two experiments."""
    mg = gain_of(final_state(VALIDATION_ROWS, od, tables), od)
    eo = identified_gain(od, tables)
    return Interval(mg.lo / eo.hi, mg.hi / eo.lo)


def session_spread(ods, tables: dict | None = None) -> float:
    """The largest |r - 1| the rows of these ODs state, each r at its interval's middle (the
    ratio of the two rows' stated values; the rounding of OD 1.9's FOV alone would otherwise
    make the bound 12 %)."""
    return max(abs(session_ratio(od, tables).mid - 1.0) for od in ods)


def model_guided_gain(od: float, pooled: bool = False, tables: dict | None = None
                      ) -> Interval:
    """The gain prior of the model-guided runs at this OD: the identified gain times a session
    ratio within 1 -/+ the spread of the other ODs (leave-one-OD-out; ``pooled``: of all four,
    which then sees this OD's own model-guided row)."""
    others = [o for o in tt.TABLE_5_5_ODS if pooled or o != od]
    s = session_spread(others, tables)
    g = identified_gain(od, tables)
    return Interval(g.lo * (1.0 - s), g.hi * (1.0 + s))


#: Which rows of the thesis each identified number sees (the report prints it).
SEES = {
    "identified gain at OD k": "ESC-only Tables 5.7 to 5.9 at OD k, Table 5.1",
    "noise bound": "ESC-only Tables 5.6 to 5.9 at OD 0.6",
    "model-guided gain prior at OD k (leave-one-OD-out)":
        "ESC-only Tables 5.7 to 5.9 at every OD; model-guided Tables 5.7 to 5.9 at the other "
        "three ODs; never OD k's model-guided row, nor Tables 5.5 and 5.6",
    "the posterior of the unknowns at OD k": "ESC-only Tables 5.5 to 5.9 at OD k",
}


def scatter(method: str, od: float, cost: str = "deployed",
            tables: dict | None = None) -> Interval:
    """E[J] - J(E[features]) a row's entries allow: Table 5.6 minus J of Tables 5.7 to 5.9.

    J of the means is evaluated at the corners of their intervals (J is convex in I and PN
    and linear in FOV, so its extremes over the box lie at corners or, in I or PN, at the
    target I* or PN*)."""
    s = final_state(method, od, tables)
    J = cost_preset(cost)
    Is = [s.I.lo, s.I.hi] + ([J.I_star] if J.I_star in s.I else [])
    PNs = [s.PN.lo, s.PN.hi] + ([J.PN_star] if J.PN_star in s.PN else [])
    values = [float(J(i, pn, fov)) for i in Is for pn in PNs for fov in (s.FOV.lo, s.FOV.hi)]
    return Interval(s.cost.lo - max(values), s.cost.hi - min(values))


def consistent(method: str, od: float, tables: dict | None = None) -> bool:
    """A final state is self-consistent only if its scatter can be >= 0 (Jensen)."""
    return scatter(method, od, tables=tables).hi >= 0.0


def noise_scatter(noise: float, od: float, R: float, gain: float, n: int = 600,
                  seed: int = 0) -> float:
    """E[J_message] - J(E[features]) of the sensor alone, held still at range R: the scatter
    that intensity noise (with the driver's arithmetic) gives without any motion. J_message is
    the robot's cost message, the median of 3 scans (its pred.py)."""
    from dataclasses import replace

    from models.environment import Environment
    from models.features import scan_features
    from models.sensor import LidarSensor, SensorParams

    sensor = LidarSensor(replace(SensorParams(), intensity_noise_frac=noise,
                                 response_gain=gain), seed=seed)
    env = Environment.wall(10.0, od=od)
    D = R / float(np.mean(1.0 / np.cos(sensor.params.beam_angles())))
    feats = [scan_features(sensor.scan(10.0 - D, 0.0, 0.0, env)) for _ in range(3 * n)]
    I = np.array([f.I for f in feats])
    PN = np.array([f.PN for f in feats])
    FOV = np.array([f.FOV for f in feats])
    J = cost_preset("deployed")
    per_scan = J(I, PN, FOV)
    messages = np.median(per_scan.reshape(n, 3), axis=1)
    return float(messages.mean() - J(I.mean(), PN.mean(), FOV.mean()))


def noise_bound(od: float = 0.6, tol: float = 0.005) -> tuple[float, Interval]:
    """The largest intensity noise whose still-sensor scatter stays within the ESC-only row's
    upper scatter bound at this OD (bisection to ``tol``), and that bound. The loop's motion
    and PN's own variance only add scatter, so the true noise can only be lower: an upper
    bound. OD 0.6 is the only ESC-only row whose scatter is small and consistent (OD 0's is
    negative, OD 1.3's and 1.9's are 40 and 11: a loop that had not settled)."""
    bound = scatter(IDENTIFICATION_ROWS, od)
    state = final_state(IDENTIFICATION_ROWS, od)
    gain = identified_gain(od).mid
    lo, hi = 0.0, 0.5
    if noise_scatter(lo, od, state.R.mid, gain) > bound.hi:
        return 0.0, bound
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if noise_scatter(mid, od, state.R.mid, gain) <= bound.hi else (lo, mid)
    return lo, bound
