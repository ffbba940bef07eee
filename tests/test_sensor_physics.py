"""Physical laws of the sensor, as properties over its whole documented domain.

R in [0.1, 6] m, OD in [0, 6], visibility from 0.5 m to clear air, reflectivity in [0.001, 2],
and a response gain and exponent off their calibration (the model-mismatch domain). "Expected
intensity" is the expected reported intensity of a beam that returns; "expected PN" is the
scan's expected number of returns (the noise-free sensor, ``expected_returns``).
"""

import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from models.collect import collect
from models.environment import Environment
from models.features import scan_features
from models.sensor import LidarSensor, SensorParams

TARGET_X = 10.0
P = SensorParams()
SENSORS = {}

distance = st.floats(0.1, 6.0)
od = st.floats(0.0, 6.0)
visibility = st.one_of(st.just(math.inf), st.floats(0.5, 1e4))
reflectivity = st.floats(0.001, 2.0)
material = st.sampled_from(["wooden_door", "white_paper", "matte_metal", "smooth_metal",
                            "wood_wall_mix"])
heading = st.floats(-0.3, 0.3)
response = st.tuples(st.floats(0.5, 10.0), st.floats(-1.0, 1.0))


def sensor(resp=(1.0, 0.0)) -> LidarSensor:
    if resp not in SENSORS:
        SENSORS[resp] = LidarSensor(SensorParams(response_gain=resp[0],
                                                 response_exponent_shift=resp[1]))
    return SENSORS[resp]


def expected(D, od, vis, rho, target="wooden_door", heading=0.0, resp=(1.0, 0.0)):
    env = Environment.wall(TARGET_X, target, od=od, visibility_m=vis, reflectivity=rho)
    p, o = sensor(resp).expected_returns(TARGET_X - D, 0.0, heading, env)
    return o.observed, p.sum()


def assert_dimmer(a, b):
    """b (more attenuation, or less reflectivity) never brighter, never more points than a."""
    (i_a, pn_a), (i_b, pn_b) = a, b
    assert np.all(i_b <= i_a * (1 + 1e-12))
    assert pn_b <= pn_a + 1e-9


@settings(max_examples=300, deadline=None)
@given(distance, od, st.floats(0.0, 3.0), visibility, reflectivity, material, heading,
       response)
def test_more_optical_density_never_brightens_nor_adds_points(D, od, d_od, vis, rho, m, h, r):
    assert_dimmer(expected(D, od, vis, rho, m, h, r), expected(D, od + d_od, vis, rho, m, h, r))


@settings(max_examples=300, deadline=None)
@given(distance, od, visibility, st.floats(0.5, 1e4), reflectivity, material, heading, response)
def test_thicker_fog_never_brightens_nor_adds_points(D, od, vis, vis2, rho, m, h, r):
    thin, thick = max(vis, vis2), min(vis, vis2)
    assert_dimmer(expected(D, od, thin, rho, m, h, r), expected(D, od, thick, rho, m, h, r))


@settings(max_examples=300, deadline=None)
@given(distance, od, visibility, reflectivity, reflectivity, material, heading, response)
def test_a_more_reflective_target_is_never_dimmer_nor_loses_points(D, od, vis, r1, r2, m, h, r):
    bright, dim = max(r1, r2), min(r1, r2)
    assert_dimmer(expected(D, od, vis, bright, m, h, r), expected(D, od, vis, dim, m, h, r))


def range_where_pn_falls_to_10(od: float) -> float:
    """The door's distance at which the expected PN is 10 (0 if it is below 10 even at 0.1 m)."""
    lo, hi = 0.1, 6.0
    if expected(lo, od, math.inf, 1.0)[1] < 10.0:
        return 0.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if expected(mid, od, math.inf, 1.0)[1] >= 10.0 else (lo, mid)
    return lo


R10_AT_1_9 = range_where_pn_falls_to_10(1.9)


@settings(max_examples=60, deadline=None)
@given(st.floats(1.9, 6.0, exclude_min=True))
def test_beyond_od_1_9_the_half_range_shrinks_at_least_as_fast_as_the_budget(od):
    """S ~ 10^-OD / R^2: R10 would shrink as 10^(-(OD - 1.9) / 2); it may not shrink slower
    (30 % allowed). The shallower range dependence of the detector makes it shrink faster."""
    assert 3.0 < R10_AT_1_9 < 3.8  # Table 5.2: PN = 10 at 3.42 m at OD 1.9
    budget = R10_AT_1_9 * 10 ** (-(od - 1.9) / 2)
    assert range_where_pn_falls_to_10(od) <= 1.3 * budget


def test_the_half_range_shrinks_steadily_beyond_od_1_9_and_is_not_zero_at_once():
    """Not a vacuous bound: the range exists just beyond OD 1.9 and falls with OD."""
    r10 = [range_where_pn_falls_to_10(od) for od in (1.9, 2.0, 2.2, 2.6, 3.0)]
    assert r10[1] > 1.0 and all(a > b for a, b in zip(r10, r10[1:4], strict=False))


@settings(max_examples=40, deadline=None)
@given(st.floats(3.0, 6.0), visibility, reflectivity, st.integers(0, 2**31 - 1))
def test_a_signal_below_threshold_at_every_range_never_returns(od, vis, rho, seed):
    """Weak signals only (OD 3 to 6: the premise needs them); every scan then returns nothing."""
    grid = np.linspace(0.1, 6.0, 120)
    brightest = max(expected(D, od, vis, rho)[0].max() for D in grid)
    assume(brightest * math.exp(P.max_fading()) < P.intensity_threshold)
    sensor = LidarSensor(seed=seed)
    env = Environment.wall(TARGET_X, "wooden_door", od=od, visibility_m=vis, reflectivity=rho)
    for D in grid[::6]:
        for _ in range(5):
            assert scan_features(sensor.scan(TARGET_X - D, 0.0, 0.0, env)).PN == 0


def test_od_4_and_6_give_no_valid_scan_beyond_half_a_metre():
    for od in (4.0, 6.0):
        rows = collect(od, "wooden_door", seed=3)
        assert not any(r["valid"] and r["D"] >= 0.5 for r in rows)


def test_the_brightest_door_returns_up_to_the_psd_limit_and_no_further():
    assert expected(4.8, 0.0, math.inf, 1.0)[1] > 19.0
    assert expected(5.0, 0.0, math.inf, 1.0)[1] == 0.0


def test_expected_returns_agree_with_noisy_scans_at_the_psd_limit():
    """The noise-free sensor cuts at the limit as the noisy one does: on the measured range."""
    env = Environment.wall(TARGET_X, "wooden_door")
    for D in (4.85, 4.9, 4.95):
        s = LidarSensor(seed=5)
        mc = np.mean([scan_features(s.scan(TARGET_X - D, 0.0, 0.0, env)).PN for _ in range(400)])
        assert abs(mc - expected(D, 0.0, math.inf, 1.0)[1]) < 1.0, D
