import math

import numpy as np
import pytest

from models import detector
from models.environment import Environment, Segment
from models.features import NO_RETURN, scan_features
from models.link_budget import extinction_from_visibility, log10_signal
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


def test_a_copied_sensor_scans_as_the_original_does():
    """The FMU state is the model object itself: a copy must carry the RNG and pattern."""
    import copy

    env, x = door(3.0, od=1.3)
    s = LidarSensor(seed=2)
    twin = copy.deepcopy(s)
    first = [s.scan(x, 0, 0, env).intensities for _ in range(5)]
    again = [twin.scan(x, 0, 0, env).intensities for _ in range(5)]
    np.testing.assert_array_equal(first, again)


def test_intensity_response_matches_table_5_1_at_tabulated_ods():
    """Where Table 5.1 is monotone in OD the response is Table 5.1 itself."""
    R = np.linspace(0.75, 4.5, 50)
    for od in TABLE_5_1:
        np.testing.assert_allclose(detector.intensity_at_od(R, od),
                                   table_5_1_intensity(od, R), rtol=1e-12)


def test_where_table_5_1_curves_cross_the_response_is_their_isotonic_fit():
    """OD 1.5 and 1.9 cross below 0.72 m: both become their mean, so more OD is never brighter."""
    R = np.array([0.5, 0.6])
    lo, hi = table_5_1_intensity(1.5, R), table_5_1_intensity(1.9, R)
    assert np.all(hi > lo)
    np.testing.assert_allclose(detector.intensity_at_od(R, 1.5), 0.5 * (lo + hi), rtol=1e-12)
    np.testing.assert_allclose(detector.intensity_at_od(R, 1.9), 0.5 * (lo + hi), rtol=1e-12)


def test_interpolated_od_lies_between_its_neighbours_and_beyond_1_9_the_detector_is_linear():
    R = np.linspace(1.0, 4.5, 30)
    mid = detector.intensity_at_od(R, 1.0)
    lo, hi = table_5_1_intensity(0.8, R), table_5_1_intensity(1.3, R)
    assert np.all((mid <= np.maximum(lo, hi)) & (mid >= np.minimum(lo, hi)))
    # One more decade of attenuation below the calibrated band is one decade less intensity.
    np.testing.assert_allclose(detector.intensity_at_od(R, 2.9),
                               table_5_1_intensity(1.9, R) / 10.0, rtol=1e-12)


def test_fog_enters_the_budget_as_two_way_beer_lambert():
    gamma = extinction_from_visibility(50.0)
    assert math.isclose(math.exp(-gamma * 50.0), 0.05)  # MOR definition
    s = LidarSensor()
    env_fog, x = door(3.0, od=0.6, visibility_m=50.0)
    fog = s.optics(x, 0, 0, env_fog)
    r = fog.ranges
    cos = np.cos(SensorParams().beam_angles())
    # thesis Eq. 2.4 with Eq. 2.8: S = rho cos(theta) 10^-OD exp(-2 gamma R) / R^2, rho
    # relative to the door's mean over the scan (what Table 5.1 calibrated)
    rho = cos / cos.mean()
    expected = rho * 10**-0.6 * np.exp(-2 * gamma * r) / r**2
    np.testing.assert_allclose(10 ** log10_signal(rho, 0.6, gamma, r), expected, rtol=1e-12)
    np.testing.assert_allclose(fog.observed,
                               detector.intensity(np.log10(expected), r), rtol=1e-12)
    clear = s.optics(x, 0, 0, door(3.0, od=0.6)[0])
    assert np.all(fog.observed < clear.observed)


def test_heavy_fog_reduces_points():
    s = LidarSensor(seed=1)
    clear, x = door(3.0, od=0.6)
    fog, _ = door(3.0, od=0.6, visibility_m=5.0)
    pn_clear = np.mean([scan_features(s.scan(x, 0, 0, clear)).PN for _ in range(50)])
    pn_fog = np.mean([scan_features(s.scan(x, 0, 0, fog)).PN for _ in range(50)])
    assert pn_fog < pn_clear - 5


def test_reflectivity_table_and_brighter_targets_return_more():
    assert MATERIALS["wooden_door"].diffuse == 1.0
    assert all(m.source for m in MATERIALS.values())  # every entry says where it comes from
    with pytest.raises(ValueError, match="valid targets"):
        material("cardboard")
    s = LidarSensor()
    x = 6.0
    dim = s.optics(x, 0, 0, Environment.wall(10.0, "matte_metal", od=1.3)).observed
    bright = s.optics(x, 0, 0, Environment.wall(10.0, "white_paper", od=1.3)).observed
    assert np.all(bright > dim)


def test_specular_return_follows_each_beams_incidence():
    """The smooth metal's lobe: the beams nearest the normal are the brightest, and turning the
    carrier 25 degrees leaves only the diffuse floor."""
    s = LidarSensor(seed=0)
    env = Environment.wall(10.0, "smooth_metal", od=0.0)
    head_on = s.optics(7.0, 0.0, 0.0, env).observed
    order = np.argsort(np.abs(SensorParams().beam_angles()))
    assert np.all(np.diff(head_on[order]) <= 1e-9)  # brightest at the normal, falling outward
    assert head_on[order[0]] > 1.1 * head_on[order[-1]]
    tilted = s.optics(7.0, 0.0, np.deg2rad(25.0), env).observed
    floor = s.optics(7.0, 0.0, np.deg2rad(25.0),
                     Environment.wall(10.0, "matte_metal", od=0.0,
                                      reflectivity=MATERIALS["smooth_metal"].diffuse
                                      / MATERIALS["matte_metal"].diffuse)).observed
    np.testing.assert_allclose(tilted, floor, rtol=1e-6)


def test_a_near_black_target_off_its_lobe_returns_nothing():
    """Diffuse 0.002 of the door at 1 m, 15 degrees off a specular lobe: no beam returns."""
    s = LidarSensor(seed=0)
    env = Environment.wall(10.0, "smooth_metal", od=0.0,
                           reflectivity=0.002 / MATERIALS["smooth_metal"].diffuse)
    p, _ = s.expected_returns(9.0, 0.0, np.deg2rad(15.0), env)
    assert p.max() == 0.0
    assert all(scan_features(s.scan(9.0, 0.0, np.deg2rad(15.0), env)).PN == 0
               for _ in range(50))


def test_mixed_surface_mixes_each_beam_at_its_own_incidence():
    """A footprint half on a specular plate and half on wood: the mix follows the lobe beam by
    beam, so the central beams are brighter than either half's average over the scan."""
    from models.materials import Mixture

    mix = Mixture("plate_wood", (("smooth_metal", 0.5), ("wooden_door", 0.5)))
    theta = SensorParams().beam_angles()
    rho = mix.reflectivity(theta)
    metal, wood = (MATERIALS[m].reflectivity(theta) for m in ("smooth_metal", "wooden_door"))
    np.testing.assert_allclose(rho, 0.5 * metal + 0.5 * wood, rtol=1e-12)
    centre, edge = np.argmin(np.abs(theta)), np.argmax(np.abs(theta))
    assert rho[centre] / rho[edge] > 1.5 * wood[centre] / wood[edge]
    assert math.isclose(sum(dict(MATERIALS["wood_wall_mix"].parts).values()), 1.0)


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


def test_readme_materials_table_matches_the_code():
    """The README's table is typed out; this keeps it equal to models/materials.py."""
    from pathlib import Path

    rows = {}
    for line in (Path(__file__).parents[1] / "README.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) == 4 and cells[0].startswith("`") and cells[0].strip("`") in MATERIALS:
            rows[cells[0].strip("`")] = cells
    assert set(rows) == set(MATERIALS)
    for name, m in MATERIALS.items():
        if hasattr(m, "parts"):
            continue
        assert float(rows[name][1]) == pytest.approx(m.diffuse, abs=0.006), name
        if m.specular:
            peak, slope = rows[name][2].split(", m = ")
            assert float(peak) == pytest.approx(m.specular, abs=0.006), name
            assert float(slope) == pytest.approx(m.slope_rms_rad), name


def test_the_driver_reports_whole_millimetres_and_intensities_in_steps_of_100():
    """n301n_lidar.cpp: ranges[i] = mm / 1000.0, intensities[i] = 100 * one byte."""
    s = LidarSensor(seed=4)
    env, x = door(2.3, od=0.6)
    for _ in range(20):
        scan = s.scan(x, 0.0, 0.0, env)
        assert np.all(np.mod(scan.intensities, 100.0) == 0.0)
        mm = scan.ranges * 1000.0
        assert np.allclose(mm, np.round(mm), atol=1e-6)


def test_the_steps_of_100_keep_the_calibrated_mean():
    """A spot of analog width w covers floor(w) or floor(w) + 1 pixels, with P = frac(w), so the
    reported mean over many scans is the calibrated response, not a multiple of 100."""
    s = LidarSensor(SensorParams(intensity_noise_frac=0.0), seed=5)
    env, x = door(2.0, od=0.6)
    analog = s.optics(x, 0.0, 0.0, env).observed
    scans = [s.scan(x, 0.0, 0.0, env) for _ in range(4000)]
    reported = np.mean([sc.intensities for sc in scans], axis=0)
    assert np.all(np.abs(np.mod(analog, 100.0) - 50.0) < 49.0)  # not on a step already
    np.testing.assert_allclose(reported, analog, rtol=0.01)
