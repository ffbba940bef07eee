"""Per-scan features, exactly as the thesis robot computed them (thesis-facts, thesis 4.3.1)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # the EI component imports features and must need nothing but numpy
    from models.sensor import Scan

N_BEAMS = 20
ROBOT_PI = 3.14  # prc_pub.cpp: FOV = R^2 * count * 3.14 / 360


@dataclass(frozen=True)
class ScanFeatures:
    """R and I are means over valid returns; beta = R^2 I (Eq. 2.7); FOV = pi R^2 PN / 360 (4.1)
    with the robot's 3.14 for pi; I is the robot's integer mean (see ``scan_features``).

    A scan with no valid return has every feature 0 and ``valid`` False, never NaN.
    """

    R: float
    I: float
    beta: float
    PN: float
    FOV: float
    valid: bool

    def as_dict(self) -> dict:
        # dataclasses.asdict deep-copies each value (floats and a bool here): 12 us a scan in
        # the plain-Python loop, the baseline cosim_over_direct divides by
        return {"R": self.R, "I": self.I, "beta": self.beta, "PN": self.PN, "FOV": self.FOV,
                "valid": self.valid}


NO_RETURN = ScanFeatures(R=0.0, I=0.0, beta=0.0, PN=0.0, FOV=0.0, valid=False)


def fov(R: float | np.ndarray, PN: float | np.ndarray) -> float | np.ndarray:
    """Sector area in m^2 (thesis Eq. 4.1); PN counts 1-degree beams."""
    return math.pi * R**2 * PN / 360.0


def scan_features(scan: Scan) -> ScanFeatures:  # noqa: F821
    """Features of one scan as the robot's prc_pub.cpp forms them: only beams with non-zero
    range and intensity count (thesis-facts); R is their mean range; I their mean intensity in
    integer arithmetic (``std::accumulate(..., 0) / size()``: the sum of whole intensities,
    divided by the count and truncated); FOV = R^2 PN 3.14 / 360."""
    valid = scan.valid & (scan.ranges > 0.0) & (scan.intensities > 0.0)
    pn = int(np.count_nonzero(valid))
    if pn == 0:
        return NO_RETURN
    R = float(scan.ranges[valid].sum()) / pn  # ndarray.mean's own sum and division
    I = float(int(scan.intensities[valid].sum()) // pn)
    return ScanFeatures(R=R, I=I, beta=R * R * I, PN=float(pn), FOV=R * R * pn * ROBOT_PI / 360.0,
                        valid=True)
