import math

import numpy as np

from models.features import scan_features
from models.sensor import Scan


def test_features_follow_thesis_facts():
    ranges = np.r_[np.full(15, 2.0), np.zeros(5)]
    intensity = np.r_[np.full(10, 500.0), np.full(5, 300.0), np.zeros(5)]
    f = scan_features(Scan(ranges, intensity, ranges > 0))
    assert f.valid and f.PN == 15
    # prc_pub.cpp: the integer mean of the intensities, 6500 / 15 = 433 (not 433.3)
    assert math.isclose(f.R, 2.0) and f.I == (10 * 500 + 5 * 300) // 15 == 433
    assert math.isclose(f.beta, f.R**2 * f.I)  # thesis Eq. 2.7
    assert math.isclose(f.FOV, 3.14 * 4.0 * 15 / 360)  # thesis Eq. 4.1 with prc_pub.cpp's 3.14


def test_a_beam_needs_both_range_and_intensity():
    ranges = np.r_[2.0, 2.0, 0.0]
    intensity = np.r_[400.0, 0.0, 400.0]
    f = scan_features(Scan(ranges, intensity, np.ones(3, bool)))
    assert f.PN == 1


def test_empty_scan_is_invalid_and_finite():
    f = scan_features(Scan(np.zeros(20), np.zeros(20), np.zeros(20, bool)))
    assert not f.valid and f.PN == 0
    assert all(math.isfinite(v) for v in (f.R, f.I, f.beta, f.FOV))
