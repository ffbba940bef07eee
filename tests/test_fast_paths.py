"""The hot path's fast forms equal their plain forms bit for bit (issue 26: results stay
byte-identical, random streams included). Each fast form is held to the plain one it replaces
over random poses, environments and mismatched sensors, out-of-band cases included."""

import math

import numpy as np
import pytest

from models import detector
from models.environment import Environment, Segment
from models.sensor import LidarSensor, Scan, SensorParams

TARGETS = ("wooden_door", "white_paper", "smooth_metal", "wood_wall_mix", "matte_metal*0.3",
           "white_wall*4")


def _plain_scan(s: LidarSensor, x: float, y: float, heading: float, env) -> Scan:
    """``LidarSensor.scan`` as it was before issue 26: ``optics``, then one draw per quantity."""
    p = s.params
    o = s.optics(x, y, heading, env)
    clip = p.range_noise_clip_frac
    range_noise = np.clip(s.rng.standard_normal(p.n_beams) * p.range_noise_frac, -clip, clip)
    b = p.fading_bound_sigma
    fading = s.pattern + (p.fading_temporal_fraction * p.fading_sigma
                          * np.clip(s.rng.standard_normal(p.n_beams), -b, b))
    sn = p.intensity_noise_frac
    noise = np.exp(sn * s.rng.standard_normal(p.n_beams) - 0.5 * sn * sn)
    phase = s.rng.random(p.n_beams)
    measured = np.round(o.ranges * (1.0 + range_noise) / p.range_step_m) * p.range_step_m
    detection = o.observed * np.exp(fading)
    analog = np.minimum(o.observed * noise, detector.MAX_INTENSITY)
    intensity = p.intensity_step * np.floor(analog / p.intensity_step + phase)
    intensity = np.minimum(intensity, detector.MAX_INTENSITY)
    valid = (o.hit & (detection > p.intensity_threshold)
             & (measured <= p.psd_range_limit_m) & (measured >= p.min_range_m))
    return Scan(ranges=np.where(valid, measured, 0.0),
                intensities=np.where(valid, intensity, 0.0), valid=valid)


def _case(rng):
    """A random environment, sensor constants and pose (near, far, tilted, fog, layouts)."""
    target = TARGETS[rng.integers(len(TARGETS))]
    if rng.random() < 0.3:  # Experiment II's kind of layout: segments along y
        segments = (Segment(10.0, "white_wall"),
                    Segment(9.0 + rng.random(), target, y_min=-0.5, y_max=rng.random()))
    else:
        segments = (Segment(10.0, target),)
    env = Environment(od=float(rng.choice([0.0, 0.6, 1.3, 1.9, 2.6, rng.uniform(0, 3)])),
                      visibility_m=float(rng.choice([math.inf, rng.uniform(2.0, 50.0)])),
                      segments=segments, reflectivity=float(rng.choice([1.0, 0.0,
                                                                        rng.uniform(0, 5)])))
    params = SensorParams(response_gain=float(rng.choice([1.0, rng.uniform(0.2, 10.0)])),
                          response_exponent_shift=float(rng.choice([0.0, rng.uniform(-1, 1)])))
    x = 10.0 - float(rng.choice([rng.uniform(0.05, 0.7), rng.uniform(0.5, 6.0), 12.0]))
    heading = float(rng.choice([0.0, rng.normal(0.0, 0.2), rng.uniform(-1.7, 1.7)]))
    return env, params, x, float(rng.uniform(-1.0, 1.0)), heading


@pytest.mark.parametrize("seed", range(4))
def test_a_scan_is_the_plain_scan_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    for _ in range(150):
        env, params, x, y, heading = _case(rng)
        fast, plain = LidarSensor(params, seed=seed), LidarSensor(params, seed=seed)
        for _ in range(3):
            a, b = fast.scan(x, y, heading, env), _plain_scan(plain, x, y, heading, env)
            for name in ("ranges", "intensities", "valid"):
                assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), (
                    name, env, params, x, y, heading)


def test_the_forward_optics_are_the_plain_optics_bit_for_bit():
    rng = np.random.default_rng(11)
    for _ in range(600):
        env, params, x, y, heading = _case(rng)
        s = LidarSensor(params)
        a, b = s._beams(x, y, heading, env), s.optics(x, y, heading, env)
        for name in ("ranges", "hit", "observed"):
            assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name


def test_one_sensor_scanning_changing_aims_is_the_plain_scan_bit_for_bit():
    """The aim a scan keeps (heading and environment) is taken again whenever either changes:
    one sensor through a sequence of headings, environments and poses, repeats included."""
    rng = np.random.default_rng(23)
    cases = [_case(rng) for _ in range(40)]
    fast, plain = LidarSensor(seed=4), LidarSensor(seed=4)
    for k in range(400):
        env, params, x, y, heading = cases[int(rng.integers(len(cases)))]
        if rng.random() < 0.5:  # the same aim, another pose (what a run mostly does)
            x -= float(rng.uniform(0.0, 0.3))
        fast.params = plain.params = params
        a, b = fast.scan(x, y, heading, env), _plain_scan(plain, x, y, heading, env)
        for name in ("ranges", "intensities", "valid"):
            assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), (k, name)


def test_the_kept_aim_is_no_model_state_and_a_state_naming_it_is_refused():
    import json

    from fmus.lidar_esc_fmi import decode_state, encode_state

    s = LidarSensor(seed=2)
    env = Environment(od=0.6, segments=(Segment(10.0, "wooden_door"),))
    first = s.scan(7.0, 0.0, 0.0, env)
    doc = json.loads(json.dumps(encode_state(s)))
    assert "_memo" not in doc["fields"] and s._memo is not None
    twin = decode_state(doc, "models")
    assert twin._memo is None
    assert twin.scan(7.1, 0.0, 0.0, env).ranges.tobytes() == s.scan(7.1, 0.0, 0.0,
                                                                     env).ranges.tobytes()
    assert first.valid.any()
    doc["fields"]["_memo"] = None
    with pytest.raises(ValueError, match="bad field name"):
        decode_state(doc, "models")


def test_the_scan_response_is_the_intensity_function_bit_for_bit():
    """Signals inside, above and below the calibrated band, ranges inside and outside it."""
    rng = np.random.default_rng(5)
    for _ in range(400):
        R = rng.uniform(0.1, 7.0, 20) if rng.random() < 0.5 else rng.uniform(0.5, 4.9, 20)
        u = -rng.uniform(-1.0, 3.5, 20) - 2.0 * np.log10(R)
        gain, shift = float(rng.choice([1.0, rng.uniform(0.2, 10)])), float(rng.uniform(-1, 1))
        fast = detector.response(gain, shift).of_beams(u, R, 2.0 * np.log10(R))
        assert fast.tobytes() == detector.intensity(u, R, gain, shift).tobytes()


def _plain_carrier_step(c, vx: float, vy: float, wz: float, dt: float) -> None:
    """``OmniCarrier.step`` as it was before issue 26: numpy 4-vectors and ``_Minv @``."""
    h = c.params.substep_s
    n = max(1, round(dt / h))
    target = c._M @ np.array(c.saturate(vx, vy, wz))
    for _ in range(n):
        c.wheels = c._A * c.wheels + c._B * target
        bx, by, bw = c._Minv @ c.wheels
        cos, sin = math.cos(c.heading), math.sin(c.heading)
        c.x += (bx * cos - by * sin) * (dt / n)
        c.y += (bx * sin + by * cos) * (dt / n)
        c.heading += bw * (dt / n)


def _dgemv_sums_in_pairs(m: np.ndarray) -> bool:
    """Whether this machine's BLAS forms ``m @ w`` (3 x 4) as the carrier does."""
    rng = np.random.default_rng(0)
    for w in rng.normal(0.0, 1.0, (200, 4)):
        pairs = [(r[0] * w[0] + r[2] * w[2]) + (r[1] * w[1] + r[3] * w[3]) for r in m]
        if (m @ w).tolist() != pairs:
            return False
    return True


def test_the_carrier_step_is_the_array_step_bit_for_bit():
    """Bit for bit where the BLAS sums as OpenBLAS's Haswell dgemv does (this machine's);
    elsewhere the array form itself rounds otherwise, and the two agree to rounding."""
    from models.carrier import CarrierParams, OmniCarrier

    rng = np.random.default_rng(3)
    exact = _dgemv_sums_in_pairs(OmniCarrier()._Minv)
    for params in (CarrierParams(), CarrierParams(motor_tau_s=(0.05, 0.1, 0.2, 0.4))):
        fast, plain = OmniCarrier(params, 7.0, 0.3, 0.1), OmniCarrier(params, 7.0, 0.3, 0.1)
        for _ in range(400):
            command = rng.normal(0.0, 1.0, 3) * rng.choice([1e-3, 0.3, 3.0])
            dt = float(rng.choice([0.1, 0.05, 0.3, 0.013, 0.004]))
            fast.step(*command.tolist(), dt)
            _plain_carrier_step(plain, *command.tolist(), dt)
            got, want = (fast.x, fast.y, fast.heading), (plain.x, plain.y, plain.heading)
            if exact:
                assert got == want and fast.wheels.tobytes() == plain.wheels.tobytes()
            else:
                np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("weights", ["thesis", "lidar-esc"])
def test_one_scans_class_is_the_batch_prediction(weights):
    """``predict_one`` (the FMU's per-scan path) gives ``predict``'s class for scans across
    every OD's range of features, near the class boundaries included (the thesis's and ours)."""
    from models.ei_classifier import feature_vector, load_named_weights
    from models.features import ScanFeatures

    w = load_named_weights(weights)
    rng = np.random.default_rng(31)
    classes = set()
    for _ in range(3000):
        R, pn = float(rng.uniform(0.1, 5.0)), float(rng.integers(1, 21))
        intensity = float(100 * rng.integers(1, 256))
        f = ScanFeatures(R, intensity, R * R * intensity, pn, R * R * pn * 3.14 / 360.0, True)
        one = w.predict_one(f)
        assert one == int(w.predict(feature_vector(f))[0]) and type(one) is int
        classes.add(one)
    assert len(classes) >= 3  # the draws cross the boundaries between classes


@pytest.mark.parametrize("preset", ["deployed", "eq5.1"])
def test_one_scans_cost_is_the_array_cost_bit_for_bit(preset):
    from models.cost import cost_preset

    cost = cost_preset(preset)
    rng = np.random.default_rng(2)
    for _ in range(2000):
        I, PN = float(100 * rng.integers(0, 256)), float(rng.integers(0, 21))
        FOV = float(rng.uniform(0.0, 5.0)) * float(rng.choice([1.0, 1e-3, 0.0]))
        fast, plain = cost.of_scan(I, PN, FOV), float(cost(I, PN, FOV))
        assert np.float64(fast).tobytes() == np.float64(plain).tobytes(), (I, PN, FOV)


def test_the_response_interval_of_every_od_in_the_band_is_the_plain_one():
    """Nodes themselves (where 'right' matters), between them and at the band's ends."""
    ods = detector._ODS
    rng = np.random.default_rng(8)
    x = np.concatenate([ods, np.nextafter(ods, -np.inf)[1:], np.nextafter(ods, np.inf)[:-1],
                        rng.uniform(ods[0], ods[-1], 500)])
    plain = np.minimum(np.searchsorted(ods, x, side="right") - 1, len(ods) - 2)
    assert np.searchsorted(detector._INNER, x, side="right").tobytes() == plain.tobytes()


def _plain_expected_returns(s: LidarSensor, x: float, y: float, heading: float, env):
    """``LidarSensor.expected_returns`` as it was before: ``optics``, np.clip, four ndtr."""
    from models.normal import ndtr

    p = s.params
    o = s.optics(x, y, heading, env)
    bound, sigma = p.max_fading(), p.fading_sigma
    with np.errstate(divide="ignore"):
        margin = np.log(np.maximum(o.observed, 0.0) / p.intensity_threshold)
    lo, span = ndtr(-bound / sigma), ndtr(bound / sigma) - ndtr(-bound / sigma)
    prob = np.where(o.observed > 0.0,
                    (ndtr(np.clip(margin, -bound, bound) / sigma) - lo) / span, 0.0)
    clip, sn = p.range_noise_clip_frac, p.range_noise_frac
    with np.errstate(divide="ignore", invalid="ignore"):
        hi = np.clip((p.psd_range_limit_m / o.ranges - 1.0) / sn, -clip / sn, clip / sn)
        low = np.clip((p.min_range_m / o.ranges - 1.0) / sn, -clip / sn, clip / sn)
    full = ndtr(clip / sn) - ndtr(-clip / sn)
    inside = np.where(o.ranges > 0.0, (ndtr(hi) - ndtr(low)) / full, 0.0)
    return np.where(o.hit, prob * inside, 0.0)


def test_the_expected_returns_are_the_plain_ones_bit_for_bit():
    """What the true optimum searches over (the noiseless sensor), through a sequence of aims."""
    rng = np.random.default_rng(17)
    sensor = LidarSensor()
    for _ in range(600):
        env, params, x, y, heading = _case(rng)
        sensor.params = params
        fast, _ = sensor.expected_returns(x, y, heading, env)
        assert fast.tobytes() == _plain_expected_returns(sensor, x, y, heading, env).tobytes()


def test_the_features_along_a_grid_are_the_per_distance_ones_bit_for_bit():
    """The true optimum's grid of distances as one array computation: each distance's features
    equal ``expected_features`` at it alone, over plants whose calibration curves cross at
    some distances of the grid (below 0.72 m) and not at others, in fog and off calibration."""
    from models.optimum import expected_features, features_along

    rng = np.random.default_rng(23)
    grid = np.arange(0.5 * 0.98, 4.7 + 0.002, 0.002)
    used = 0
    for _ in range(40):
        env, params, _x, y, heading = _case(rng)
        sensor = LidarSensor(params)
        if sensor.expected_returns_grid(10.0 - grid[:3], y, heading, env) is None:
            continue  # a layout or an aim the grid form leaves to the per-distance form
        used += 1
        Ds = grid if used <= 2 else rng.choice(grid, 300)
        fast = features_along(sensor, Ds, env, y, heading)
        plain = [expected_features(LidarSensor(params), float(D), env, y, heading) for D in Ds]
        assert _bits(fast) == _bits(plain)
    assert used >= 8
    fitted = detector._A * np.array([0.55, 2.0]) ** detector._B + detector._C
    crossed = ~np.all(fitted[1:] <= fitted[:-1], axis=0)
    assert crossed.tolist() == [True, False]  # the grid holds rows with crossed curves and not


def _bits(features) -> bytes:
    import dataclasses

    return np.array([dataclasses.astuple(e) for e in features]).tobytes()  # -0.0 is not 0.0


@pytest.mark.parametrize("env", [
    Environment(od=1.3, segments=(Segment(10.0, "white_wall"),
                                  Segment(9.5, "wooden_door", y_min=-0.5, y_max=0.2))),
    Environment.wall(10.0, od=1e306),  # each signal's log10 finite, their sum not
    Environment.wall(10.0, visibility_m=1e-304)])  # a fog coefficient near the largest float
def test_a_grid_outside_the_grid_form_is_computed_per_distance(env):
    from models.optimum import expected_features, features_along

    sensor = LidarSensor()
    Ds = np.array([1.0, 2.0, 3.0, 4.0, 4.5] * 10)
    assert sensor.expected_returns_grid(10.0 - Ds, 0.0, 0.0, env) is None
    with np.errstate(all="ignore"):
        plain = [expected_features(sensor, D, env) for D in Ds]
        assert _bits(features_along(sensor, Ds, env)) == _bits(plain)


def test_the_response_along_an_od_grid_is_intensity_at_od_bit_for_bit():
    """What the improved method's OD estimate reads every scan (``OptimumMap.od_of``): F at one
    range along the map's OD grid, out of the band on both sides, where the calibration curves
    cross (below 0.72 m) and beyond the calibrated ranges."""
    from models.offline import OptimumMap

    rng = np.random.default_rng(29)
    grid = np.round(np.arange(-0.6, 2.6001, 0.02), 6)
    ranges = np.concatenate([rng.uniform(0.05, 12.0, 400), [0.5, 0.6, 0.72, 4.9, 1e-300, 1e300,
                                                            0.0, math.inf, math.nan]])
    odd = np.concatenate([rng.uniform(-3.0, 6.0, 50), [math.inf, -math.inf, 0.0, 1.9]])
    for R in ranges.tolist():
        for ods in (grid, odd, np.array([])):
            with np.errstate(all="ignore"):  # both forms at R = 0 or inf
                plain = detector.intensity_at_od(np.full(ods.shape, R), ods)
                fast = detector.intensity_at_range(R, ods)
            assert fast.tobytes() == plain.tobytes(), R
    m = OptimumMap(grid, np.linspace(1.0, 4.0, grid.size))
    for R, intensity in zip(rng.uniform(0.3, 6.0, 200).tolist(),
                            rng.uniform(0.0, 30000.0, 200).tolist(), strict=True):
        curve = detector.intensity_at_od(np.full(grid.shape, R), grid)
        assert m.od_of(R, intensity) == float(grid[int(np.argmin(np.abs(curve - intensity)))])


def test_a_scans_features_as_a_dict_are_its_fields():
    import dataclasses

    from models.features import ScanFeatures

    f = ScanFeatures(R=2.5, I=1234.0, beta=7712.5, PN=17.0, FOV=0.92, valid=True)
    assert f.as_dict() == dataclasses.asdict(f)
    assert list(f.as_dict()) == [x.name for x in dataclasses.fields(ScanFeatures)]
