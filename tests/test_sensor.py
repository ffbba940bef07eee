import math

import numpy as np
import pytest

from models.environment import Environment, Segment, attenuation_from_visibility, weather_od
from models.features import NO_RETURN, scan_features
from models.intensity import observed_mean
from models.materials import MATERIALS, material
from models.sensor import LidarSensor, SensorParams
from models.thesis_tables import TABLE_5_1, table_5_1_intensity


def door(D, od=0.0, **kw):
    return Environment.wall(10.0, "wooden_door", od=od, **kw), 10.0 - D


def test_beams_see_flat_target_at_d_over_cos_theta():
    s = LidarSensor()
    env, x = door(2.0)
    o = s.optics(x, 0.0, 0.0, env)
    theta = np.deg2rad(np.arange(20) - 9.5)
    np.testing.assert_allclose(o.ranges, 2.0 / np.cos(theta), rtol=1e-12)
    heading = 0.05
    o = s.optics(x, 0.0, heading, env)
    np.testing.assert_allclose(o.ranges, 2.0 / np.cos(theta + heading), rtol=1e-12)


def test_range_noise_is_below_two_percent_of_distance():
    s = LidarSensor(seed=3)
    env, x = door(3.0)
    truth = s.optics(x, 0.0, 0.0, env).ranges
    errs = []
    for _ in range(500):
        scan = s.scan(x, 0.0, 0.0, env)
        errs.append(np.abs(scan.ranges[scan.valid] / truth[scan.valid] - 1.0))
    errs = np.concatenate(errs)
    assert errs.max() < 0.02
    assert errs.std() > 0.001  # the noise is there


def test_same_seed_same_scans_and_different_seed_differs():
    env, x = door(3.5, od=1.5)
    a, b, c = LidarSensor(seed=7), LidarSensor(seed=7), LidarSensor(seed=8)
    for _ in range(20):
        sa, sb, sc = (s.scan(x, 0.0, 0.0, env) for s in (a, b, c))
        np.testing.assert_array_equal(sa.ranges, sb.ranges)
        np.testing.assert_array_equal(sa.intensities, sb.intensities)
    assert not np.array_equal(sa.ranges, sc.ranges)


def test_state_round_trip_reproduces_scans():
    env, x = door(3.0, od=1.3)
    s = LidarSensor(seed=2)
    state = s.get_state()
    first = [s.scan(x, 0, 0, env).intensities for _ in range(5)]
    s.set_state(state)
    again = [s.scan(x, 0, 0, env).intensities for _ in range(5)]
    np.testing.assert_array_equal(first, again)


def test_intensity_response_matches_table_5_1_at_tabulated_ods():
    R = np.linspace(0.5, 4.5, 50)
    for od in TABLE_5_1:
        np.testing.assert_allclose(observed_mean(R, np.full_like(R, od)),
                                   table_5_1_intensity(od, R), rtol=1e-12)


def test_interpolated_od_lies_between_its_neighbours_and_more_od_is_dimmer():
    R = np.linspace(1.0, 4.5, 30)
    mid = observed_mean(R, np.full_like(R, 1.0))
    lo, hi = table_5_1_intensity(0.8, R), table_5_1_intensity(1.3, R)
    assert np.all((mid <= np.maximum(lo, hi)) & (mid >= np.minimum(lo, hi)))
    deep = observed_mean(R, np.full_like(R, 2.5))
    assert np.all(deep < table_5_1_intensity(1.9, R))


def test_fog_is_an_equivalent_od_added_to_the_filter():
    gamma = attenuation_from_visibility(50.0)
    assert math.isclose(math.exp(-gamma * 50.0), 0.05)  # MOR definition
    s = LidarSensor()
    env_fog, x = door(3.0, od=0.6, visibility_m=50.0)
    fog = s.optics(x, 0, 0, env_fog)
    r = fog.ranges
    lambertian = -np.log10(np.cos(SensorParams().beam_angles()))
    od_eq = 0.6 + weather_od(gamma, r) + lambertian
    assert np.all(od_eq > 0.6)
    np.testing.assert_allclose(fog.observed, observed_mean(r, od_eq), rtol=1e-12)
    # Beer-Lambert two-way: T = exp(-2 gamma R) = 10^-OD_weather (thesis Eq. 2.8)
    np.testing.assert_allclose(10 ** -weather_od(gamma, r), np.exp(-2 * gamma * r))


def test_heavy_fog_reduces_points():
    s = LidarSensor(seed=1)
    clear, x = door(3.0, od=0.6)
    fog, _ = door(3.0, od=0.6, visibility_m=5.0)
    pn_clear = np.mean([scan_features(s.scan(x, 0, 0, clear)).PN for _ in range(50)])
    pn_fog = np.mean([scan_features(s.scan(x, 0, 0, fog)).PN for _ in range(50)])
    assert pn_fog < pn_clear - 5


def test_reflectivity_table_and_brighter_targets_return_more():
    assert MATERIALS["wooden_door"].diffuse == 1.0
    with pytest.raises(ValueError, match="valid targets"):
        material("cardboard")
    s = LidarSensor()
    x = 6.0
    dim = s.optics(x, 0, 0, Environment.wall(10.0, "matte_metal", od=1.3)).observed
    bright = s.optics(x, 0, 0, Environment.wall(10.0, "white_paper", od=1.3)).observed
    assert np.all(bright > dim)


def test_smooth_metal_returns_only_near_normal_incidence():
    s = LidarSensor(seed=0)
    env = Environment.wall(10.0, "smooth_metal", od=0.6)
    p, _ = s.expected_returns(7.0, 0.0, 0.0, env)
    central = p[8:12]
    outer = np.r_[p[:5], p[-5:]]
    assert central.min() > 0.95 and outer.max() < 0.05
    tilted, _ = s.expected_returns(7.0, 0.0, np.deg2rad(15.0), env)
    assert tilted.sum() < 0.5  # no beam near the normal: the specular target vanishes


def test_target_beyond_psd_limit_returns_nothing_without_nan():
    s = LidarSensor(seed=0)
    env, x = door(5.5)
    f = scan_features(s.scan(x, 0, 0, env))
    assert f == NO_RETURN
    assert not any(math.isnan(v) for v in (f.R, f.I, f.beta, f.PN, f.FOV))


def test_segments_along_y_pick_the_nearest_surface():
    env = Environment(od=0.0, segments=(Segment(10.0, "white_wall"),
                                        Segment(9.0, "matte_metal", y_min=0.5, y_max=1.5)))
    s = LidarSensor()
    before = s.optics(7.0, -2.0, 0.0, env).ranges
    at_bin = s.optics(7.0, 1.0, 0.0, env).ranges
    assert np.all(np.abs(before * np.cos(SensorParams().beam_angles()) - 3.0) < 1e-9)
    assert np.all(np.abs(at_bin * np.cos(SensorParams().beam_angles()) - 2.0) < 1e-9)
